import numpy as np
import pytest
import trimesh

from graspapp.data.acronym import AcronymRecord, read_acronym, write_acronym
from graspapp.errors import InputError

from conftest import shared_path


def test_reads_the_published_examples():
    folder = shared_path("acronym", "examples", "grasps")
    mug = read_acronym(next(folder.glob("Mug_*.h5")))
    assert mug.transforms.shape == (2000, 4, 4) and mug.gripper_type == "panda"
    assert set(np.unique(mug.qualities["object_in_gripper"])) <= {0, 1}
    assert 0.2 < mug.success.mean() < 0.9
    assert mug.mesh_path.exists() and mug.mesh_id == "10f6e09036350e92b3f21f1137c3c347"
    # successful grasp centres lie on the scaled mesh (within a few cm of its bounding box)
    mesh = trimesh.load(mug.mesh_path, force="mesh")
    lo, hi = mesh.bounds * mug.scale
    T = mug.transforms[mug.success]
    centres = T[:, :3, 3] + T[:, :3, 2] * 0.1034
    assert ((centres > lo - 0.02) & (centres < hi + 0.02)).all(axis=1).mean() > 0.99


def test_reads_the_affordance_subset_extras():
    folder = shared_path("acronym", "affordance_subset", "grasps")
    files = sorted(folder.glob("Mug_*.h5"))
    recs = [read_acronym(f) for f in files[:10]]
    assert all(r.mesh_path.exists() for r in recs)
    assert any(k.startswith("grasps/affordance/") for r in recs for k in r.extra)


def test_write_read_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    T = np.tile(np.eye(4), (5, 1, 1))
    T[:, :3, 3] = rng.normal(size=(5, 3))
    rec = AcronymRecord(T, {"object_in_gripper": np.array([1, 0, 1, 1, 0])}, "meshes/box.obj", 0.01, 0.2, 1.0,
                        density=150.0, com=np.zeros(3), extra={"grasps/regions": np.array([0, 1, 2, 1, 0])})
    write_acronym(tmp_path / "grasps" / "box.h5", rec)
    back = read_acronym(tmp_path / "grasps" / "box.h5")
    assert np.array_equal(back.transforms, T) and back.success.tolist() == [True, False, True, True, False]
    assert back.mesh_file == "meshes/box.obj" and back.scale == 0.01 and back.density == 150.0
    assert back.extra["grasps/regions"].tolist() == [0, 1, 2, 1, 0]
    assert back.mesh_path == tmp_path / "meshes" / "box.obj"


def test_rejects_files_that_are_not_acronym(tmp_path):
    bad = tmp_path / "x.h5"
    bad.write_bytes(b"not an h5 file")
    with pytest.raises(InputError, match="cannot open"):
        read_acronym(bad)


def test_agreement_statistics():
    from graspapp.data.validate import agreement
    r = agreement([1, 1, 0, 0, 1, 0], [1, 0, 0, 0, 1, 1])
    assert r["confusion"] == {"flex1_ours1": 2, "flex1_ours0": 1, "flex0_ours1": 1, "flex0_ours0": 2}
    assert r["accuracy"] == round(4 / 6, 4) and r["kappa"] == round((4 / 6 - 0.5) / 0.5, 4)


def test_simulated_centre_of_mass_comes_from_the_mesh():
    # The published object/com is not in the mesh frame (axes permuted): this knife's lies
    # 19 cm off the blade. The physics test must place the centre of mass inside the mesh.
    from graspapp.labeller import GraspObject

    folder = shared_path("acronym", "affordance_subset", "grasps")
    rec = read_acronym(next(folder.glob("Knife_5aaec976445f88662b994aa4e028ede1_*.h5")))
    lo, hi = rec.load_mesh().bounds
    assert not ((rec.com > lo) & (rec.com < hi)).all()
    com = np.array(GraspObject.from_record(rec).com)
    assert ((com > lo) & (com < hi)).all()


def test_validate_takes_grasp_test_settings(tmp_path):
    import json

    from graspapp.cli.main import main

    folder = shared_path("acronym", "examples", "grasps")
    out = tmp_path / "report.json"
    assert main(["data", "validate", str(folder), "--files", "1", "--per-file", "8",
                 "--set", "friction_anchor=false", "--out", str(out)]) == 0
    report = json.loads(out.read_text())
    assert report["n"] == 8 and report["test"]["friction_anchor"] is False
    assert report["repeatability"] == 1.0
    assert main(["data", "validate", str(folder), "--set", "finger_newtons=3"]) == 2


def test_a_grasp_file_is_a_trial_object_at_its_scale_mass_and_friction(tmp_path):
    import pybullet as pb

    from graspapp.cli.trial import trial_object
    from graspapp.sim.objects import spawn_object

    (tmp_path / "meshes").mkdir()
    trimesh.creation.box((4.0, 6.0, 10.0)).export(tmp_path / "meshes" / "box.obj")    # centimetres
    rec = AcronymRecord(np.tile(np.eye(4), (2, 1, 1)), {"object_in_gripper": np.array([1, 0])}, "meshes/box.obj",
                        0.01, 0.3, 0.7)
    write_acronym(tmp_path / "grasps" / "box.h5", rec)
    spec = trial_object(str(tmp_path / "grasps" / "box.h5"))
    assert (spec.scale, spec.mass, spec.friction) == (0.01, 0.3, 0.7) and np.allclose(spec.com, 0, atol=1e-6)
    client = pb.connect(pb.DIRECT)
    try:
        body = spawn_object(client, spec, np.eye(4))
        lo, hi = pb.getAABB(body, physicsClientId=client)
        assert np.allclose(np.subtract(hi, lo), [0.04, 0.06, 0.10], atol=0.008)   # metres (+ the contact margin)
        assert pb.getDynamicsInfo(body, -1, physicsClientId=client)[0] == pytest.approx(0.3)
    finally:
        pb.disconnect(client)
    (tmp_path / "meshes" / "box.obj").unlink()
    with pytest.raises(InputError, match="does not exist; keep the file's folder layout"):
        trial_object(str(tmp_path / "grasps" / "box.h5"))
    with pytest.raises(InputError, match="object file '.*other.h5' does not exist"):
        trial_object(str(tmp_path / "grasps" / "other.h5"))
