"""Bad input to trial, grasp and data generate: each kind a one-line `graspapp: error: ...`
naming the problem, exit code 2, no traceback and no partial output. A fuzz test draws random
corruptions of a valid capture: every run either succeeds or is such an error."""

import json
import shutil

import cv2
import numpy as np
import pytest
import trimesh

from graspapp.cli.main import main


@pytest.fixture(scope="module")
def cap(tmp_path_factory):
    """A valid capture of a box (depth PNG in mm and .npy in m, mask, intrinsics, pose)."""
    from conftest import write_box_capture

    d = tmp_path_factory.mktemp("cap")
    write_box_capture(d)
    return d


def write_png(path, img):
    cv2.imwrite(str(path), img)
    return path


def grasp_args(cap, tmp, depth=None, mask=None, K=None, pose=None, extra=()):
    args = ["grasp", "--depth", depth or cap / "depth.png", "--mask", mask or cap / "mask.png",
            "--intrinsics", K or cap / "K.json", "--out", tmp / "out.npz", "--generator", "antipodal",
            "--ranker", "analytic"]
    if pose:
        args += ["--camera-pose", pose]
    return [str(a) for a in args] + list(extra)


def run_cli(argv, capsys):
    code = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    return code, err


def case_depth(cap, tmp, kind):
    d = np.load(cap / "depth.npy")
    m = cv2.imread(str(cap / "mask.png"), 0) > 0
    if kind == "nan":
        d = np.where(m, np.nan, d)
    elif kind == "zero":
        d = np.where(m, 0.0, d)
    elif kind == "negative":
        d = np.where(m, -d, d)
    elif kind == "mm_float":
        d = d * 1000.0
    np.save(tmp / "bad.npy", d.astype(np.float32))
    return grasp_args(cap, tmp, depth=tmp / "bad.npy")


def case_mask(cap, tmp, kind):
    m = cv2.imread(str(cap / "mask.png"), 0)
    if kind == "empty":
        m = np.zeros_like(m)
    elif kind == "one_pixel":
        m = np.zeros_like(m)
        m[240, 320] = 255
    elif kind == "all":
        m = np.full_like(m, 255)
    elif kind == "other_size":
        m = cv2.resize(m, (320, 240))
    return grasp_args(cap, tmp, mask=write_png(tmp / "m.png", m))


def case_K(cap, tmp, kind):
    K = json.loads((cap / "K.json").read_text())
    if kind == "missing":
        return grasp_args(cap, tmp, K=tmp / "nope.json")
    if kind == "zero":
        K["fx"] = 0.0
    elif kind == "negative":
        K["fy"] = -615.0
    elif kind == "no_keys":
        K = {"width": 640}
    (tmp / "K.json").write_text(json.dumps(K))
    return grasp_args(cap, tmp, K=tmp / "K.json")


def case_file(cap, tmp, kind):
    if kind == "corrupt_png":
        (tmp / "d.png").write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(range(256)) * 20)
    elif kind == "truncated_png":
        data = (cap / "depth.png").read_bytes()
        (tmp / "d.png").write_bytes(data[: len(data) // 3])
    elif kind == "8bit_depth":
        write_png(tmp / "d.png", np.full((480, 640), 100, np.uint8))
    elif kind == "colour_depth":
        write_png(tmp / "d.png", np.zeros((480, 640, 3), np.uint16))
    return grasp_args(cap, tmp, depth=tmp / "d.png")


def case_weights(cap, tmp, kind):
    from graspapp.models.checkpoint import WEIGHTS_DIR

    run = tmp / "run"
    run.mkdir()
    shutil.copy(WEIGHTS_DIR / "graspldm_single" / "vae.json", run / "vae.json")
    if kind == "corrupt":
        (run / "vae.safetensors").write_bytes(b"garbage" * 100)
    else:  # another model's weights under the VAE's card
        shutil.copy(WEIGHTS_DIR / "graspldm_single" / "classifier.safetensors", run / "vae.safetensors")
    args = grasp_args(cap, tmp)
    args[args.index("antipodal")] = "graspvae"
    return args + ["--set", f"generator.options.graspvae.weights={run}"]


def mesh_file(tmp, kind):
    if kind == "millimetres":
        trimesh.creation.box((50.0, 40.0, 30.0)).export(tmp / "box_mm.stl")
        return tmp / "box_mm.stl"
    if kind == "empty":
        (tmp / "empty.obj").write_text("# no faces\n")
        return tmp / "empty.obj"
    (tmp / "notes.txt").write_text("hello")
    return tmp / "notes.txt"


CASES = [
    # (id, builder(cap, tmp) -> argv, expected phrase)
    ("depth NaN", lambda c, t: case_depth(c, t, "nan"), "have depth in"),
    ("depth zero", lambda c, t: case_depth(c, t, "zero"), "have depth in"),
    ("depth negative", lambda c, t: case_depth(c, t, "negative"), "have depth in"),
    ("depth mm as float", lambda c, t: case_depth(c, t, "mm_float"), "millimetres"),
    ("mask empty", lambda c, t: case_mask(c, t, "empty"), "mask has 0 pixels"),
    ("mask one pixel", lambda c, t: case_mask(c, t, "one_pixel"), "mask has 1 pixels"),
    ("mask all image", lambda c, t: case_mask(c, t, "all"), "covers 100% of the image"),
    ("mask other size", lambda c, t: case_mask(c, t, "other_size"), "does not match depth shape"),
    ("intrinsics missing", lambda c, t: case_K(c, t, "missing"), "nope.json"),
    ("intrinsics zero", lambda c, t: case_K(c, t, "zero"), "fx=0.0 is invalid"),
    ("intrinsics negative", lambda c, t: case_K(c, t, "negative"), "fy=-615.0 is invalid"),
    ("intrinsics no keys", lambda c, t: case_K(c, t, "no_keys"), "intrinsics"),
    ("corrupt png", lambda c, t: case_file(c, t, "corrupt_png"), "cannot read depth image"),
    ("truncated png", lambda c, t: case_file(c, t, "truncated_png"), "cannot read depth image"),
    ("8-bit depth", lambda c, t: case_file(c, t, "8bit_depth"), "8-bit"),
    ("colour depth", lambda c, t: case_file(c, t, "colour_depth"), "single-channel"),
    ("corrupt checkpoint", lambda c, t: case_weights(c, t, "corrupt"), "cannot load"),
    ("mismatched checkpoint", lambda c, t: case_weights(c, t, "mismatched"), "cannot load"),
    ("config typo", lambda c, t: grasp_args(c, t, extra=["--set", "ranking.treshold=0.3"]), "unknown key"),
    ("config out of range", lambda c, t: grasp_args(c, t, extra=["--set", "generator.num_grasps=-5"]),
     "num_grasps must be 1-10000"),
    ("config wrong type", lambda c, t: grasp_args(c, t, extra=["--set", "perception.voxel_size=fine"]),
     "must be a number"),
    ("unknown robot", lambda c, t: grasp_args(c, t, extra=["--robot", "ur5"]), "unknown robot 'ur5'"),
    ("unknown backend", lambda c, t: grasp_args(c, t, extra=["--generator", "graspnet"]), "unknown generator"),
    ("unknown ranker", lambda c, t: grasp_args(c, t, extra=["--ranker", "oracle"]), "unknown ranker"),
    ("non-rigid camera pose", lambda c, t: grasp_args(c, t, pose=write_json(t / "p.json", np.eye(4) * 2)), "pose"),
    ("trial unknown object", lambda c, t: ["trial", "--object", "no_such_thing", "--out", str(t / "o")],
     "unknown object"),
    ("trial mesh in millimetres", lambda c, t: ["trial", "--object", str(mesh_file(t, "millimetres")),
                                                "--out", str(t / "o")], "millimetres"),
    ("trial empty mesh", lambda c, t: ["trial", "--object", str(mesh_file(t, "empty")), "--out", str(t / "o")],
     "empty.obj"),
    ("trial not a mesh", lambda c, t: ["trial", "--object", str(mesh_file(t, "text")), "--out", str(t / "o")],
     "not a mesh"),
    ("trial zero trials", lambda c, t: ["trial", "--trials", "0", "--out", str(t / "o")], "--trials must be"),
    ("trial support margin in mm", lambda c, t: ["trial", "--set", "planner.support_margin=5", "--out", str(t / "o")],
     "planner.support_margin is metres"),
    ("data unknown gripper", lambda c, t: ["data", "generate", "--out", str(t / "o"), "--set", "gripper=robotiq"],
     "unknown gripper"),
    ("data unknown family", lambda c, t: ["data", "generate", "--out", str(t / "o"), "--set", "families=['boxx']"],
     "unknown object families"),
    ("data candidates out of range", lambda c, t: ["data", "generate", "--out", str(t / "o"), "--set",
                                                   "candidates_per_object=-1"], "candidates_per_object must be"),
    ("data mesh in millimetres", lambda c, t: ["data", "generate", "--out", str(t / "o"), "--set",
                                               f"meshes=['{mesh_file(t, 'millimetres')}']"], "mesh_units"),
    ("data empty mesh", lambda c, t: ["data", "generate", "--out", str(t / "o"), "--set",
                                      f"meshes=['{mesh_file(t, 'empty')}']"], "empty.obj"),
    ("data bad units", lambda c, t: ["data", "generate", "--out", str(t / "o"), "--set", "mesh_units='inch'", "--set",
                                     f"meshes=['{mesh_file(t, 'millimetres')}']"], "mesh_units must be one of"),
]


def write_json(path, T):
    path.write_text(json.dumps({"T_world_cam": np.asarray(T).tolist()}))
    return path


@pytest.mark.parametrize("name, build, phrase", CASES, ids=[c[0] for c in CASES])
def test_bad_input_is_one_line(name, build, phrase, cap, tmp_path, capsys):
    argv = build(cap, tmp_path)
    code, err = run_cli(argv, capsys)
    assert code == 2, (name, err)
    assert len(err) == 1 and err[0].startswith("graspapp: error: ") and phrase in err[0], (name, err)
    assert not (tmp_path / "out.npz").exists() and not (tmp_path / "o").exists()   # nothing half written


def test_fuzzed_captures_succeed_or_fail_in_one_line(cap, tmp_path, capsys):
    """40 random corruptions of a valid capture (NaN and zero patches, scaled depth, shifted,
    cropped or inverted masks, perturbed intrinsics): each run writes grasps (exit 0) or says
    why not in one line (exit 2); nothing crashes."""
    rng = np.random.default_rng(0)
    depth0 = np.load(cap / "depth.npy")
    mask0 = cv2.imread(str(cap / "mask.png"), 0)
    K0 = json.loads((cap / "K.json").read_text())
    codes = []
    for k in range(40):
        d, m, K = depth0.copy(), mask0.copy(), dict(K0)
        for op in rng.choice(8, size=int(rng.integers(1, 4)), replace=False):
            if op == 0:
                r, c = rng.integers(0, 400), rng.integers(0, 560)
                d[r:r + rng.integers(5, 200), c:c + rng.integers(5, 200)] = rng.choice([np.nan, 0.0, np.inf])
            elif op == 1:
                d = d * rng.choice([0.001, 0.5, 2.0, 1000.0])
            elif op == 2:
                m = np.roll(m, int(rng.integers(-200, 200)), axis=int(rng.integers(0, 2)))
            elif op == 3:
                m = 255 - m
            elif op == 4:
                m = m[: int(rng.integers(100, 480))]
            elif op == 5:
                K[str(rng.choice(["fx", "fy", "cx", "cy"]))] = float(rng.choice([0.0, -1.0, 1e9, 3.0]))
            elif op == 6:
                d = d + rng.normal(0, float(rng.choice([0.001, 0.05, 1.0])), d.shape).astype(np.float32)
            else:
                m[rng.random(m.shape) < 0.5] = 0
        np.save(tmp_path / "d.npy", d.astype(np.float32))
        write_png(tmp_path / "m.png", m)
        (tmp_path / "K.json").write_text(json.dumps(K))
        (tmp_path / "out.npz").unlink(missing_ok=True)
        code, err = run_cli(grasp_args(cap, tmp_path, depth=tmp_path / "d.npy", mask=tmp_path / "m.png",
                                       K=tmp_path / "K.json"), capsys)
        assert code in (0, 2), (k, err)
        if code == 2:
            assert len(err) == 1 and err[0].startswith("graspapp: error: "), (k, err)
            assert not (tmp_path / "out.npz").exists()
        else:
            assert len(np.load(tmp_path / "out.npz")["poses"]) >= 0
        codes.append(code)
    assert 0 in codes and 2 in codes        # the corruptions span both outcomes
