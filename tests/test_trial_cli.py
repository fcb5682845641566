"""One short end-to-end trial per robot, reproducibility, and the CLI's handling of bad input."""

import json
import subprocess
import sys

import cv2
import numpy as np
import pytest
import trimesh

from graspapp.config import from_dict
from graspapp.pipeline import Pipeline, PipelineConfig
from graspapp.sim.objects import resolve_object
from graspapp.execution.trial import FAILURE_REASONS, run_trial


def graspapp(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "graspapp.cli.main", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd, timeout=600)


def strip_times(record):
    out = dict(record)
    out.pop("observation_to_plan_s", None)
    out["stages"] = [{k: v for k, v in s.items() if k not in ("seconds",)} for s in record["stages"]]
    return out


@pytest.mark.parametrize("robot", ["fr3", "ur10e"])
def test_short_trial_picks_a_cube(robot, tmp_path):
    pipe = Pipeline(from_dict(PipelineConfig, {"robot": robot}))
    r = run_trial(pipe, resolve_object("cube_5cm"), seed=0, out_dir=tmp_path)
    assert r["success"], r
    names = [s["name"] for s in r["stages"]]
    assert names == ["scene", "observe", "perceive", "generate", "rank", "plan", "open", "pregrasp", "approach",
                     "close", "lift", "transfer", "release", "judge"]
    assert r["chosen_grasp"]["frame"] == "world" and len(r["chosen_grasp"]["T_world_grasp"]) == 4
    assert (tmp_path / "cube_5cm_s0_view.png").exists() and (tmp_path / "cube_5cm_s0_end.png").exists()


def test_same_seed_same_trial():
    pipe = Pipeline(from_dict(PipelineConfig, {"robot": "fr3"}))
    a = run_trial(pipe, resolve_object("box_flat"), seed=4)
    b = run_trial(pipe, resolve_object("box_flat"), seed=4)
    assert strip_times(a) == strip_times(b)
    assert a["failure_reason"] is None or a["failure_reason"] in FAILURE_REASONS


def test_recorded_object_pose_is_the_mesh_frame_of_a_urdf_with_an_inertial_origin(tmp_path):
    """PyBullet reports a URDF body at its <inertial><origin>; the trial record's
    ``object_pose_world`` is the mesh's frame (the visual mesh moved by it lies where the
    body is)."""
    import pybullet as pb
    from graspapp.robots import load_robot
    from graspapp.sim.scene import Workcell

    trimesh.creation.box((0.05, 0.04, 0.03)).export(tmp_path / "box.obj")
    (tmp_path / "model.urdf").write_text("""<robot name="offset_box"><link name="base">
      <inertial><origin xyz="0.01 -0.005 0.008"/><mass value="0.1"/>
        <inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial>
      <visual><geometry><mesh filename="box.obj"/></geometry></visual>
      <collision><geometry><mesh filename="box.obj"/></geometry></collision></link></robot>""")
    cell = Workcell(load_robot("fr3"))
    try:
        T = cell.place_object(resolve_object(str(tmp_path / "model.urdf")), np.random.default_rng(0))
        corners = trimesh.creation.box((0.05, 0.04, 0.03)).vertices @ T[:3, :3].T + T[:3, 3]
        lo, hi = (np.array(v) for v in pb.getAABB(cell.object_body, physicsClientId=cell.client))
        centre = (corners.min(0) + corners.max(0)) / 2                        # PyBullet pads the AABB
        assert np.allclose(centre, (lo + hi) / 2, atol=1e-3), (centre, (lo + hi) / 2)
    finally:
        cell.close()


def test_cli_trial_writes_report_and_resumes(tmp_path):
    out = tmp_path / "run"
    r = graspapp("trial", "--object", "sphere_6cm", "--trials", "2", "--out", out, "--save-observation")
    assert r.returncode == 0, r.stderr
    lines = (out / "trials.jsonl").read_text().splitlines()
    assert len(lines) == 2
    summary = json.loads((out / "summary.json").read_text())
    assert summary["trials"] == 2 and set(summary) >= {"successes", "success_rate", "failures_by_reason",
                                                       "median_stage_seconds"}
    assert (out / "config.toml").exists() and (out / "sphere_6cm_s0_observation.npz").exists()
    obs = np.load(out / "sphere_6cm_s0_observation.npz")
    assert {"depth", "mask", "rgb", "K", "T_world_cam", "cloud_cam", "cloud_world"} <= set(obs.files)
    again = graspapp("trial", "--object", "sphere_6cm", "--trials", "2", "--out", out)
    assert again.returncode == 0 and "already in trials.jsonl" in again.stderr
    assert len((out / "trials.jsonl").read_text().splitlines()) == 2


@pytest.mark.parametrize("args, message", [
    (["trial", "--robot", "ur10"], "unknown robot 'ur10'; valid: fr3, ur10e"),
    (["trial", "--generator", "graspnet"], "unknown generator"),
    (["trial", "--object", "no_such_thing"], "unknown object"),
    (["trial", "--set", "ranking.treshold=0.4"], "unknown key"),
])
def test_cli_misuse_is_one_line(args, message, tmp_path):
    r = graspapp(*args, "--out", tmp_path / "x")
    assert r.returncode == 2 and message in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_cli_refuses_bad_meshes(tmp_path):
    txt = tmp_path / "notes.txt"
    txt.write_text("hello")
    r = graspapp("trial", "--object", txt, "--out", tmp_path / "a")
    assert r.returncode == 2 and "not a mesh" in r.stderr
    junk = tmp_path / "junk.obj"
    junk.write_text("this is not an obj\n")
    r = graspapp("trial", "--object", junk, "--out", tmp_path / "b")
    assert r.returncode == 2 and "junk.obj" in r.stderr and "Traceback" not in r.stderr
    mm = tmp_path / "box_mm.stl"
    trimesh.creation.box((50.0, 40.0, 30.0)).export(mm)
    r = graspapp("trial", "--object", mm, "--out", tmp_path / "c")
    assert r.returncode == 2 and "millimetres" in r.stderr


@pytest.fixture
def capture(box_scene, tmp_path):
    obs, _, _ = box_scene
    depth = tmp_path / "depth.png"
    cv2.imwrite(str(depth), np.round(obs.depth * 1000).astype(np.uint16))
    mask = tmp_path / "mask.png"
    cv2.imwrite(str(mask), obs.mask.astype(np.uint8) * 255)
    K = tmp_path / "K.json"
    K.write_text(json.dumps(obs.intrinsics.to_dict()))
    pose = tmp_path / "pose.json"
    pose.write_text(json.dumps({"T_world_cam": obs.T_world_cam.tolist()}))
    return obs, depth, mask, K, pose


def test_cli_grasp_on_a_capture(capture, tmp_path):
    obs, depth, mask, K, pose = capture
    out = tmp_path / "grasps.npz"
    r = graspapp("grasp", "--depth", depth, "--mask", mask, "--intrinsics", K, "--out", out, "--image",
                 tmp_path / "g.png")
    assert r.returncode == 0, r.stderr
    g = np.load(out)
    assert g["poses"].shape[1:] == (4, 4) and len(g["poses"]) > 0 and str(g["frame"]) == "camera"
    assert (tmp_path / "g.png").exists()
    r = graspapp("grasp", "--depth", depth, "--mask", mask, "--intrinsics", K, "--camera-pose", pose, "--out", out)
    assert r.returncode == 0, r.stderr
    g = np.load(out)
    assert str(g["frame"]) == "world"
    tcp = g["poses"][:, :3, 3] + g["poses"][:, :3, 2] * 0.1034
    # world-frame grasp centres on the 6 x 4 x 10 cm box (half extents + 1.5 cm of pad depth)
    assert np.all(np.abs(tcp - [0, 0, 0.05]) <= np.array([0.03, 0.02, 0.05]) + 0.015)


def test_cli_grasp_bad_inputs(capture, tmp_path):
    obs, depth, mask, K, _ = capture
    mm = tmp_path / "mm.npy"
    np.save(mm, obs.depth * 1000.0)
    r = graspapp("grasp", "--depth", mm, "--mask", mask, "--intrinsics", K, "--out", tmp_path / "o.npz")
    assert r.returncode == 2 and "millimetres" in r.stderr
    tiny = tmp_path / "tiny.png"
    m = np.zeros(obs.mask.shape, np.uint8)
    m[240, 320] = 255
    cv2.imwrite(str(tiny), m)
    r = graspapp("grasp", "--depth", depth, "--mask", tiny, "--intrinsics", K, "--out", tmp_path / "o.npz")
    assert r.returncode == 2 and "mask has 1 pixels" in r.stderr
    small = tmp_path / "small.png"
    cv2.imwrite(str(small), np.zeros((100, 100), np.uint8))
    r = graspapp("grasp", "--depth", depth, "--mask", small, "--intrinsics", K, "--out", tmp_path / "o.npz")
    assert r.returncode == 2 and "does not match depth shape" in r.stderr
    assert not (tmp_path / "o.npz").exists()


def test_runs_started_in_the_same_second_get_their_own_folders(tmp_path, monkeypatch):
    """Two commands started together (e.g. one per robot) must not write into one folder."""
    import time

    from graspapp.cli.common import new_run_dir
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(time, "strftime", lambda fmt: fmt.replace("%Y%m%d-%H%M%S", "20261224-214209"))
    made = [new_run_dir("eval-labels-vs-picks") for _ in range(3)]
    assert [p.name for p in made] == ["eval-labels-vs-picks-20261224-214209", "eval-labels-vs-picks-20261224-214209-2",
                                      "eval-labels-vs-picks-20261224-214209-3"]
    assert all((tmp_path / p).is_dir() and p.parent.name == "out" for p in made)
