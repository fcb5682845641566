"""The data engine end to end on a tiny preset: outputs, determinism, resume."""

import json

import numpy as np
import pytest

from graspapp.data.acronym import read_acronym
from graspapp.data.generate import DataPreset, generate, h5_path, label_object
from graspapp.data.objects import FAMILIES, make_object
from graspapp.errors import ConfigError

TINY = DataPreset(families=("cube", "cylinder"), objects_per_family=2, candidates_per_object=30)


def test_every_family_makes_a_graspable_watertight_mesh():
    from graspapp.data.objects import HOUSEHOLD, HOUSEHOLD_MAX_EXTENT, MAX_EXTENT

    rng = np.random.default_rng(0)
    for family in FAMILIES:
        o = make_object(family, rng)
        limit = HOUSEHOLD_MAX_EXTENT if family in HOUSEHOLD else MAX_EXTENT
        assert o.category == family and o.mesh.is_watertight, family
        assert 0.01 < o.mesh.extents.max() <= limit and abs(o.mesh.bounds[0, 2]) < 1e-9


@pytest.mark.parametrize("family", sorted(__import__("graspapp.data.household", fromlist=["x"]).FAMILIES))
def test_household_parts_are_convex_and_make_up_the_surface(family):
    """The exact convex decomposition: each part convex, the parts' bounds the surface's,
    and surface points lie in (or within 2 mm of) some part."""
    from graspapp.data.household import MASSES

    o = make_object(family, np.random.default_rng(3), 3)
    assert o.parts and all(p.is_convex for p in o.parts), family
    lo = np.min([p.bounds[0] for p in o.parts], axis=0)
    hi = np.max([p.bounds[1] for p in o.parts], axis=0)
    assert np.allclose(lo, o.mesh.bounds[0], atol=2e-3) and np.allclose(hi, o.mesh.bounds[1], atol=2e-3)
    pts = o.mesh.sample(300, seed=0)
    # outside distance to a convex part: its largest face-plane distance (0 inside)
    gap = np.min([np.maximum(((pts[:, None] - p.triangles[None, :, 0]) * p.face_normals).sum(-1).max(1), 0)
                  for p in o.parts], axis=0)
    assert np.percentile(gap, 99) < 0.002, (family, gap.max())
    assert MASSES[family][0] <= o.mass <= MASSES[family][1]


def test_tiny_dataset(tmp_path):
    m = generate(TINY, tmp_path, workers=1)
    assert len(m["objects"]) == 4 and {o["category"] for o in m["objects"]} == {"cube", "cylinder"}
    rec = read_acronym(tmp_path / m["objects"][0]["file"])
    assert rec.transforms.shape == (30, 4, 4) and rec.mesh_path.exists()
    assert set(np.unique(rec.qualities["object_in_gripper"])) <= {0, 1}
    assert rec.success.any() and not rec.success.all()
    assert rec.extra["grasps/regions"].shape == (30,)
    # splits are by mesh and disjoint
    s = json.loads((tmp_path / "splits.json").read_text())
    assert set(s["train"]).isdisjoint(s["test"]) and len(s["train"]) + len(s["test"]) == 4
    assert (tmp_path / "manifest.json").exists() and not any((tmp_path / "work").glob("*.npz"))


def test_labels_are_deterministic_and_resume_loses_nothing(tmp_path):
    a = read_acronym(label_object(TINY, 0, "cube", tmp_path / "a"))
    # interrupted after the first chunk: the work file holds 10 labels, then the job resumes
    import graspapp.data.generate as gen
    chunk, gen.CHUNK = gen.CHUNK, 10
    try:
        calls = []

        def stop_after_first(_):
            calls.append(1)
            if len(calls) == 1:
                raise KeyboardInterrupt

        with pytest.raises(KeyboardInterrupt):
            label_object(TINY, 0, "cube", tmp_path / "b", on_chunk=stop_after_first)
        assert len(np.load(tmp_path / "b" / "work" / "cube_0000.npz")["labels"]) == 10
        b = read_acronym(label_object(TINY, 0, "cube", tmp_path / "b"))
    finally:
        gen.CHUNK = chunk
    assert np.array_equal(a.transforms, b.transforms)
    assert np.array_equal(a.qualities["object_in_gripper"], b.qualities["object_in_gripper"])
    assert h5_path(tmp_path / "b", "cube", 0).exists()


def test_resume_refuses_another_preset_but_may_grow(tmp_path):
    from dataclasses import replace

    from graspapp.labeller import GraspTestConfig

    small = replace(TINY, objects_per_family=1, candidates_per_object=10)
    generate(small, tmp_path, workers=1)
    with pytest.raises(ConfigError, match=r"test.finger_force 40.0 -> 20.0.*new --out"):
        generate(replace(small, test=GraspTestConfig(finger_force=20.0)), tmp_path, workers=1)
    with pytest.raises(ConfigError, match="seed 0 -> 1"):
        generate(replace(small, seed=1), tmp_path, workers=1)
    assert len(generate(replace(small, objects_per_family=2), tmp_path, workers=1)["objects"]) == 4


def test_candidate_selection_equals_checking_the_whole_pool(tmp_path):
    # _candidates stops checking the pool once both quotas are full; the result must be the
    # first free and first colliding candidates of the whole pool, in pool order.
    from graspapp.data.generate import _candidates
    from graspapp.data.sampling import sample_candidates
    from graspapp.robots import load_gripper
    from graspapp.labeller import GraspObject, GraspTester

    preset = DataPreset(candidates_per_object=40)
    obj = make_object("cylinder", np.random.default_rng(3))
    obj.mesh.export(tmp_path / "m.obj")
    with GraspTester(load_gripper("franka_hand"), GraspObject.from_mesh(tmp_path / "m.obj", 1.0, 0.1)) as tester:
        checks = []
        check = tester.collides_at_spawn
        tester.collides_at_spawn = lambda x: checks.append(1) or check(x)
        T, colliding = _candidates(preset, obj.mesh, tester, np.random.default_rng(5))
        tester.collides_at_spawn = check
        pool = sample_candidates(obj.mesh, tester.gripper, 120, np.random.default_rng(5), preset.random_fraction,
                                 preset.friction)
        hit = np.array([tester.collides_at_spawn(x) for x in pool])
    free, col = np.flatnonzero(~hit), np.flatnonzero(hit)
    n_hit = min(len(col), 8)
    n_free = min(len(free), 40 - n_hit)
    n_hit = min(len(col), 40 - n_free)
    keep = np.sort(np.concatenate([free[:n_free], col[:n_hit]]))
    assert np.array_equal(T, pool[keep]) and np.array_equal(colliding, hit[keep])
    assert colliding.sum() == 8 and len(checks) < len(pool)  # quotas met before the pool's end


def test_a_local_ray_run_gives_the_same_labels(tmp_path):
    pytest.importorskip("ray")
    preset = DataPreset(families=("cube",), objects_per_family=2, candidates_per_object=20)
    serial = generate(preset, tmp_path / "serial", workers=1)
    on_ray = generate(preset, tmp_path / "ray", workers=2, ray_address="local")
    assert [o["file"] for o in serial["objects"]] == [o["file"] for o in on_ray["objects"]]
    for o in serial["objects"]:
        a, b = read_acronym(tmp_path / "serial" / o["file"]), read_acronym(tmp_path / "ray" / o["file"])
        assert np.array_equal(a.transforms, b.transforms)
        assert np.array_equal(a.qualities["object_in_gripper"], b.qualities["object_in_gripper"])


def test_unknown_family_is_refused():
    with pytest.raises(ConfigError, match="unknown object families"):
        DataPreset(families=("box", "spaceship"))


def test_single_view_renders_lie_on_the_surface_and_mark_visible_grasps(tmp_path):
    import trimesh

    from graspapp.data.render import render_dataset, render_views

    box = trimesh.creation.box((0.05, 0.04, 0.08))
    for T, pts in render_views(box, 4, np.random.default_rng(0)):
        q = np.abs(pts) - [0.025, 0.02, 0.04]
        d = np.abs(np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(1), 0))
        assert len(pts) > 500 and np.percentile(d, 95) < 0.004
        assert 0.3 - 0.06 < np.linalg.norm(T[:3, 3]) < 1.0 + 0.06
    generate(DataPreset(families=("cube",), objects_per_family=1, candidates_per_object=20), tmp_path)
    assert render_dataset(tmp_path, views=3) == 1
    v = np.load(next((tmp_path / "views").glob("*.npz")))
    assert v["visible"].shape == (3, 20) and v["T_obj_cam"].shape == (3, 4, 4)
    assert v["visible"].any()


def test_pybullet_random_urdfs_join_the_dataset(tmp_path):
    m = generate(DataPreset(families=("cube",), objects_per_family=1, random_urdfs=1, candidates_per_object=20),
                 tmp_path)
    cats = {o["category"]: o for o in m["objects"]}
    assert set(cats) == {"cube", "random_urdf"} and cats["random_urdf"]["source"] == "pybullet_data random_urdfs"


def test_user_meshes_join_the_dataset_with_units_and_checks(tmp_path):
    import trimesh

    from graspapp.errors import InputError
    folder = tmp_path / "mine" / "boxes"
    folder.mkdir(parents=True)
    trimesh.creation.box((50.0, 40.0, 80.0)).export(folder / "box_mm.stl")        # millimetres
    preset = DataPreset(families=("cube",), objects_per_family=1, candidates_per_object=20,
                        meshes=(str(tmp_path / "mine"),), mesh_units="mm")
    m = generate(preset, tmp_path / "ds", workers=1)
    user = [o for o in m["objects"] if o["source"] == "user mesh"]
    assert len(user) == 1 and user[0]["category"] == "boxes" and user[0]["grasps"] == 20
    rec = read_acronym(tmp_path / "ds" / user[0]["file"])
    assert abs(rec.mass - 150.0 * 0.05 * 0.04 * 0.08) < 1e-6 and rec.success.any()
    with pytest.raises(InputError, match="mesh_units"):                         # read as metres: 80 m
        generate(DataPreset(families=("cube",), objects_per_family=1, meshes=(str(folder),)), tmp_path / "x")
    empty = tmp_path / "empty.obj"
    empty.write_text("# nothing\n")
    with pytest.raises(InputError, match="no faces|cannot read"):
        generate(DataPreset(families=("cube",), objects_per_family=1, meshes=(str(empty),)), tmp_path / "y")
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()   # refused before any work


def _obj(path, meshes):
    """An OBJ with one object per mesh (as a convex decomposition ships)."""
    from graspapp.sim.objects import write_convex_parts
    return write_convex_parts(meshes, path)


def test_scans_with_holes_and_multi_piece_urdfs_are_accepted(tmp_path):
    """An open scan is labelled as it is (mass from a robust volume); a URDF with several
    <collision> meshes is simulated with all of them (a U-shaped piece: the middle of the U
    is free, which its first piece alone would not show), with its own <inertial> mass."""
    import trimesh

    tube = trimesh.creation.cylinder(0.03, 0.1, sections=32)
    tube.update_faces(np.abs(tube.face_normals[:, 2]) < 0.5)                    # open at both ends
    tube.remove_unreferenced_vertices()
    (tmp_path / "scan").mkdir()
    tube.export(tmp_path / "scan" / "tube.obj")
    u = tmp_path / "u_part"
    u.mkdir()
    pieces = [trimesh.creation.box((0.02, 0.05, 0.1)), trimesh.creation.box((0.02, 0.05, 0.1)),
              trimesh.creation.box((0.1, 0.05, 0.02))]
    for m, t in zip(pieces, ([-0.04, 0, 0.05], [0.04, 0, 0.05], [0, 0, 0.01])):
        m.apply_translation(t)
    _obj(u / "collision_a.obj", pieces[:2])                                     # two objects in one file
    _obj(u / "collision_b.obj", pieces[2:])
    trimesh.util.concatenate(pieces).export(u / "visual.obj")
    (u / "model.urdf").write_text("""<robot name="u"><link name="base">
      <inertial><mass value="0.321"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial>
      <visual><geometry><mesh filename="visual.obj"/></geometry></visual>
      <collision><geometry><mesh filename="collision_a.obj"/></geometry></collision>
      <collision><origin xyz="0 0 0"/><geometry><mesh filename="collision_b.obj"/></geometry></collision>
    </link></robot>""")
    preset = DataPreset(families=("cube",), objects_per_family=1, candidates_per_object=60,
                        meshes=(str(tmp_path / "scan"), str(u)))
    m = generate(preset, tmp_path / "ds", workers=1)
    user = {o["category"]: o for o in m["objects"] if o["source"] == "user mesh"}
    assert set(user) == {"scan", "u_part"}
    tube_rec = read_acronym(tmp_path / "ds" / user["scan"]["file"])
    solid = 150.0 * np.pi * 0.03 ** 2 * 0.1
    assert 0.3 * solid * 0.99 <= tube_rec.mass <= solid * 1.01 and tube_rec.success.any()
    u_rec = read_acronym(tmp_path / "ds" / user["u_part"]["file"])
    assert abs(u_rec.mass - 0.321) < 1e-9 and u_rec.success.any()
    parts = (tmp_path / "ds" / u_rec.mesh_file).with_suffix(".parts.obj").read_text()
    assert parts.count("\no ") + parts.startswith("o ") == 3                      # every collision piece
    # evaluation tests grasps on the same parts (not a V-HACD of the mesh), centre of mass of the parts
    from graspapp.labeller import GraspObject
    obj = GraspObject.from_record(u_rec)
    assert obj.collision_path == (tmp_path / "ds" / u_rec.mesh_file).with_suffix(".parts.obj")
    vol = np.array([abs(p.volume) for p in pieces])
    assert np.allclose(obj.com, (np.array([p.center_mass for p in pieces]) * vol[:, None]).sum(0) / vol.sum())
    # grasps on the U's base bar hold: the base is the second collision element, which
    # reading only the first would leave out of the physics
    T = u_rec.transforms
    c = T[:, :3, 3] + T[:, :3, 2] * 0.1034
    base = (np.abs(c[:, 0]) < 0.025) & (c[:, 2] < 0.025)
    assert base.sum() >= 3 and u_rec.success[base].any(), base.sum()


def test_user_meshes_are_named_by_content(tmp_path):
    """Adding a file to the folder renames no other object, and a resume reuses the labels."""
    import trimesh

    folder = tmp_path / "mine"
    folder.mkdir()
    trimesh.creation.box((0.05, 0.04, 0.06)).export(folder / "b.stl")
    preset = DataPreset(families=("cube",), objects_per_family=1, candidates_per_object=20, meshes=(str(folder),))
    first = {o["file"] for o in generate(preset, tmp_path / "ds", workers=1)["objects"]}
    stamp = {f: (tmp_path / "ds" / f).stat().st_mtime_ns for f in first}
    trimesh.creation.box((0.03, 0.04, 0.07)).export(folder / "a.stl")           # sorts before b.stl
    second = {o["file"] for o in generate(preset, tmp_path / "ds", workers=1)["objects"]}
    assert first < second and len(second) == 3
    assert all((tmp_path / "ds" / f).stat().st_mtime_ns == t for f, t in stamp.items())


def test_shared_ycb_urdfs_are_accepted(tmp_path):
    from conftest import shared_path
    from graspapp.data.user_meshes import find_meshes, load_user_object

    files = find_meshes([shared_path("objects")])
    assert len(files) == 5 and all(f.name == "model.urdf" for f in files)
    mug = load_user_object(next(f for f in files if f.parent.name == "mug"))
    assert len(mug.parts) == 15 and abs(mug.mass - 0.118) < 1e-9
    assert 0.09 < mug.mesh.extents.max() < 0.13


def test_bench_data_times_a_test_setting(tmp_path):
    from graspapp.cli.main import main

    assert main(["bench", "data", "--families", "cube", "--candidates", "10", "--workers", "1",
                 "--set", "spinning_friction=0.001", "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["test"]["spinning_friction"] == 0.001 and summary["grasps_per_s"] > 0
    assert main(["bench", "data", "--families", "cube", "--set", "finger_newtons=3"]) == 2
