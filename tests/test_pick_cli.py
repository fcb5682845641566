"""``graspapp pick`` end to end against franky-sim (the libfranka protocol on 127.0.0.1):
a capture of the simulated cell in a folder camera, the tabletop segmenter for the mask,
a dry run that sends no motion command, and an executed attempt. franky-sim has no
objects, so an executed grasp closes on nothing: its honest outcome is "missed grasp"."""

import json
import subprocess
import sys

import cv2
import numpy as np
import pytest

from hardware_sims import franky_sim


READ = ("import franky, json; r = franky.Robot('127.0.0.1', realtime_config=franky.RealtimeConfig.Ignore); "
        "g = franky.Gripper('127.0.0.1'); print(json.dumps([list(r.current_joint_positions), g.width]))")


def state():
    """Joints and gripper width, read by a client of its own (libfranka allows one at a time)."""
    r = subprocess.run([sys.executable, "-c", READ], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    q, w = json.loads(r.stdout.strip().splitlines()[-1])
    return np.array(q), w


@pytest.fixture(scope="module")
def capture(tmp_path_factory):
    """depth, rgb, intrinsics and pose of the FR3's camera on a box in the PyBullet cell."""
    return capture_for("fr3", tmp_path_factory.mktemp("capture"))


def capture_for(robot: str, d):
    """Two folder-camera captures of a box in the robot's simulated cell, from its
    observation pose."""
    from graspapp.config import from_dict
    from graspapp.execution.trial import observation_capture
    from graspapp.pipeline import Pipeline, PipelineConfig
    from graspapp.sim.objects import resolve_object

    d.mkdir(parents=True, exist_ok=True)
    pipe = Pipeline(from_dict(PipelineConfig, {"robot": robot, "generator": {"name": "antipodal"}}))
    f, _ = observation_capture(pipe, resolve_object("box_small"))
    for k in (1, 2):   # two captures, taken in turn by the folder camera
        c = d / f"{k:04d}"
        c.mkdir()
        cv2.imwrite(str(c / "depth.png"), np.round(f.depth * 1000).astype(np.uint16))
        cv2.imwrite(str(c / "rgb.png"), f.rgb[..., ::-1])
        (c / "intrinsics.json").write_text(json.dumps(f.intrinsics.to_dict()))
        (c / "pose.json").write_text(json.dumps({"T_world_cam": f.T_world_cam.tolist()}))
    return d


def pick(*args):
    return subprocess.run([sys.executable, "-m", "graspapp.cli.main", "pick", "--host", "127.0.0.1", "--no-realtime",
                           "--generator", "antipodal", "--ranker", "analytic", "--speed", "0.3", *map(str, args)],
                          capture_output=True, text=True, timeout=600)


def test_dry_run_plans_and_sends_nothing(capture, tmp_path):
    pytest.importorskip("franky", reason="the franka extra is not installed: pip install -e '.[test]'")
    with franky_sim():
        q0, w0 = state()
        r = pick("--camera", f"folder:{capture}", "--dry-run", "--out", tmp_path)
        assert r.returncode == 0, r.stderr[-3000:]
        q1, w1 = state()
    assert np.abs(q1 - q0).max() < 1e-4 and abs(w1 - w0) < 1e-4      # no motion reached the robot
    rec = json.loads((tmp_path / "trials.jsonl").read_text())
    assert rec["dry_run"] and rec["failure_reason"] is None and rec["chosen_grasp"] is not None
    assert [s["name"] for s in rec["stages"]] == ["observe", "perceive", "generate", "rank", "plan"]
    assert (tmp_path / "object_s0_view.png").exists() and (tmp_path / "object_s0_plan.png").exists()


def test_executed_attempts_report_one_outcome_each(capture, tmp_path):
    """Two attempts: each closes on nothing (no objects in franky-sim), backs out, and the
    next plans again from there."""
    pytest.importorskip("franky", reason="the franka extra is not installed: pip install -e '.[test]'")
    with franky_sim():
        q0, _ = state()
        r = pick("--camera", f"folder:{capture}", "--yes", "--trials", "2", "--out", tmp_path)
        assert r.returncode == 0, r.stderr[-3000:]
        q1, _ = state()
    recs = [json.loads(line) for line in (tmp_path / "trials.jsonl").read_text().splitlines()]
    for rec in recs:
        names = [s["name"] for s in rec["stages"]]
        assert names == ["observe", "perceive", "generate", "rank", "plan", "open", "pregrasp", "approach", "close",
                         "retreat"], names
        assert rec["failure_reason"] == "missed grasp" and rec["first_motion_s"] < 5.0
    assert np.abs(q1 - q0).max() > 0.1                                  # it did move
    assert json.loads((tmp_path / "summary.json").read_text())["failures_by_reason"] == {"missed grasp": 2}


def test_the_speed_cap_is_checked(capture, tmp_path):
    r = pick("--camera", f"folder:{capture}", "--speed", "1.5", "--out", tmp_path)
    assert r.returncode == 2 and "--speed must be in (0, 1]" in r.stderr
