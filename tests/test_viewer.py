"""The 3D viewer: a trial writes a scene record that agrees with the simulation, and
``graspapp view`` (and ``graspapp trial --view``) serve a page that headless Chromium
renders with the scene in it, not a blank canvas."""

import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from browser import CHROMIUM, free_port, shoot_until
from graspapp.config import from_dict
from graspapp.execution.trial import run_trial
from graspapp.pipeline import Pipeline, PipelineConfig
from graspapp.robots import load_robot
from graspapp.sim.objects import resolve_object
from graspapp.types import GraspSet, SceneRecord

viser = pytest.importorskip("viser")


@pytest.fixture(scope="module")
def trial_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("trial")
    pipe = Pipeline(from_dict(PipelineConfig, {"generator": {"name": "antipodal"}, "ranking": {"name": "analytic"}}))
    record = run_trial(pipe, resolve_object("cylinder_can"), 0, out)
    (out / "trials.jsonl").write_text(__import__("json").dumps(record) + "\n")
    return out, record


def test_scene_record_agrees_with_the_trial(trial_dir):
    out, record = trial_dir
    s = SceneRecord.load(out / "cylinder_can_s0_scene.npz")
    robot = load_robot("fr3")
    assert s.robot == "fr3" and s.frame == "world" and len(s.grasps) > 0 and len(s.cloud) > 100
    assert s.outcome == (record["failure_reason"] or "success")
    assert s.chosen == record["chosen_grasp"]["rank"]
    np.testing.assert_allclose(s.grasps.poses[s.chosen], record["chosen_grasp"]["T_world_grasp"], atol=1e-4)
    assert set(np.unique(s.planned_phase)) == {0, 1, 2, 3}
    D = len(robot.arm_joints)
    assert s.planned.shape[1] == s.executed.shape[1] == D + 1 and s.object_track.shape == (len(s.executed), 7)
    # the executed trace ends where the plan ends (arm joints; the gripper holds the object)
    assert np.abs(s.executed[-1, :D] - s.planned[-1, :D]).max() < 0.05
    # the observed cloud lies on the object's true shape (its box, 1 cm margin) ...
    from graspapp.viewer import shape_mesh
    import trimesh
    mesh = trimesh.util.concatenate([shape_mesh(k, d, f).apply_transform(T) for k, d, f, T in s.object_shapes])
    mesh.apply_transform(s.T_world_object)
    lo, hi = mesh.bounds
    assert np.all(s.cloud > lo - 0.01) and np.all(s.cloud < hi + 0.01)
    # ... and the object ends in the bin when the trial succeeded
    if record["success"]:
        assert np.abs(s.object_track[-1, :2] - np.array(robot.workcell.bin_xy)).max() < 0.2


def test_grasp_output_and_bad_paths(tmp_path):
    from graspapp.viewer import load_scenes
    from graspapp.errors import InputError

    g = GraspSet(np.tile(np.eye(4), (3, 1, 1)), np.full(3, 0.05), np.array([0.9, 0.5, 0.1]), "camera", "franka_hand")
    g.save(tmp_path / "grasps.npz", cloud=np.random.default_rng(0).normal(size=(50, 3)).astype(np.float32))
    (scene,) = load_scenes(tmp_path / "grasps.npz").values()
    assert scene.frame == "camera" and len(scene.grasps) == 3 and scene.chosen == 0
    with pytest.raises(InputError, match="holds no scene records"):
        load_scenes(tmp_path)
    r = subprocess.run([sys.executable, "-m", "graspapp.cli.main", "view", str(tmp_path / "missing")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "does not exist" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def wait_for(port: int, proc, seconds: float) -> None:
    t_end = time.monotonic() + seconds
    while time.monotonic() < t_end:
        assert proc.poll() is None, proc.communicate()[1][-2000:]
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.3)
    raise AssertionError(f"nothing listens on 127.0.0.1:{port} after {seconds} s")


def assert_scene_shown(img: np.ndarray) -> None:
    """The 3D canvas (left of the panel) holds the grasp markers (green = best scores), the
    cloud (light blue) and many colours: a blank canvas has a handful."""
    canvas = img[:, :900]
    r, g, b = canvas[..., 0], canvas[..., 1], canvas[..., 2]
    green = (g > 120) & (g > r + 40) & (g > b + 60)
    cloud = (r < 60) & (g > 140) & (g < 180) & (b > 210)   # as rendered: about (15, 158, 228)
    colours = len(np.unique(canvas.reshape(-1, 3) // 8, axis=0))
    assert green.sum() > 30 and cloud.sum() > 30 and colours > 300, (green.sum(), cloud.sum(), colours)


def run_and_shoot(cmd: list[str], port: int, tmp_path: Path, ready) -> np.ndarray:
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        wait_for(port, proc, 240)
        t_end = time.monotonic() + 240
        while not ready() and time.monotonic() < t_end:
            time.sleep(0.5)
        assert ready()
        return shoot_until(f"http://127.0.0.1:{port}/", assert_scene_shown, tmp_path / "shot.png")
    finally:
        proc.kill()  # by PID: the viewer it started, nothing else
        proc.wait(timeout=30)


@pytest.mark.skipif(CHROMIUM is None, reason="needs Debian's chromium-headless-shell (the test command installs it)")
def test_view_page_shows_the_trial(trial_dir, tmp_path):
    out, _ = trial_dir
    port = free_port()
    run_and_shoot([sys.executable, "-m", "graspapp.cli.main", "view", str(out), "--bind", f"127.0.0.1:{port}",
                   "--seconds", "300"], port, tmp_path, lambda: True)
    with pytest.raises(AssertionError):  # the check can fail: a page without the scene does
        assert_scene_shown(np.full((800, 1280, 3), 240))


@pytest.mark.skipif(CHROMIUM is None, reason="needs Debian's chromium-headless-shell (the test command installs it)")
def test_trial_view_shows_the_live_run(tmp_path):
    port, out = free_port(), tmp_path / "run"
    run_and_shoot([sys.executable, "-m", "graspapp.cli.main", "trial", "--generator", "antipodal", "--ranker",
                   "analytic", "--trials", "1", "--out", str(out), "--view", "--view-bind",
                   f"127.0.0.1:{port}"], port, tmp_path, lambda: (out / "summary.json").exists())


def test_viewer_animates_the_robot_along_both_trajectories(trial_dir):
    """In process: the robot's hand follows Pinocchio's FK of the shown sample, and the
    object follows the executed trace (it ends in the bin on a success)."""
    from graspapp.motion.kinematics import Kinematics
    from graspapp.viewer import Viewer

    out, record = trial_dir
    s = SceneRecord.load(out / "cylinder_can_s0_scene.npz")
    kin = Kinematics(load_robot("fr3"))
    viewer = Viewer("127.0.0.1", free_port())
    try:
        viewer.add(s, "t")
        meshes = viewer.robots["fr3"]
        for track, rows, dt in (("planned", s.planned, s.planned_dt), ("executed", s.executed, s.executed_dt)):
            viewer.track.value = track
            seen = []
            for k in (0, len(rows) // 2, len(rows) - 1):
                viewer._pose_at(k * dt)
                seen.append(np.array([h.position for h in meshes.handles]))
                hand = kin.fk(rows[k, :-1], kin.robot.tool_frame)[:3, 3]
                assert np.linalg.norm(seen[-1] - hand, axis=1).min() < 0.12  # a hand mesh near the tool frame
            assert np.abs(seen[0] - seen[-1]).max() > 0.1  # the robot moved
        if record["success"]:
            assert np.abs(viewer.object_node.position[:2] - np.array(load_robot("fr3").workcell.bin_xy)).max() < 0.2
    finally:
        viewer.close()
