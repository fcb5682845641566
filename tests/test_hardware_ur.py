"""The UR10e adapter (ur_rtde) and the Robotiq 2F-85 client against a fake controller on
127.0.0.x (``fake_ur.py``: honest about RTDE, the dashboard, the script handshake and the
safety fields, not about dynamics nor the real safety system): state read before motion,
a planned trajectory streamed with servoJ, a grasp that holds, a protective stop in the
middle of a motion and its recovery, power-on, and ``graspapp pick`` on the UR10e."""

import json
import subprocess
import sys
import time

import numpy as np
import pytest

from hardware_sims import fake_ur

pytest.importorskip("rtde_control", reason="the ur extra is not installed: pip install -e '.[test]'")

from graspapp.config import from_dict  # noqa: E402
from graspapp.errors import GraspAppError  # noqa: E402
from graspapp.hardware.safety import SafetyLimits  # noqa: E402
from graspapp.hardware.ur import URHardware  # noqa: E402
from graspapp.motion.collision import Mode  # noqa: E402
from graspapp.pipeline import Pipeline, PipelineConfig  # noqa: E402
from graspapp.robots import workcell_boxes  # noqa: E402


@pytest.fixture(scope="module")
def pipe():
    p = Pipeline(from_dict(PipelineConfig, {"robot": "ur10e", "generator": {"name": "antipodal"},
                                            "planner": {"speed": 0.3}}))
    p.add_workcell_boxes(workcell_boxes(p.robot.workcell))
    return p


def hardware(pipe, host, **kw) -> URHardware:
    safety = SafetyLimits.for_robot(pipe.robot, pipe.kin, boxes=workcell_boxes(pipe.robot.workcell), speed=0.3)
    return URHardware(host, safety, None, joint_names=pipe.robot.arm_joints, **kw)


def plan_to(pipe, q0, dq):
    return pipe.planner.move(q0, q0 + np.asarray(dq), Mode.TRANSIT, 0)


def test_trajectory_and_grasp(pipe):
    with fake_ur("127.0.0.2", "--object-pos", "150") as _, hardware(pipe, "127.0.0.2") as hw:
        q0 = hw.arm.read_joints()
        np.testing.assert_allclose(q0, [0.0, -1.57, 1.57, -1.57, -1.57, 0.0])
        traj = plan_to(pipe, q0, [0.3, -0.2, 0.2, 0.0, 0.1, 0.3])
        t0 = time.monotonic()
        r = hw.arm.execute(traj)
        took = time.monotonic() - t0
        assert r.ok, r
        np.testing.assert_allclose(hw.arm.read_joints(), traj.positions[-1], atol=0.01)
        assert 0.9 * traj.duration < took < traj.duration + 1.5          # streamed at the planned pace
        assert r.tracking["max_rad"] < 0.1
        assert not hw.gripper.move(0.085).holding
        s = hw.gripper.grasp(0.0, 40.0)
        assert s.holding and abs(s.width - 0.085 * (1 - 150 / 255)) < 1e-3   # stopped on the object
        assert not hw.gripper.move(0.085).holding


def test_protective_stop_during_a_motion_then_recovery(pipe):
    with fake_ur("127.0.0.3", "--protective-stop-after", "0.3") as _, hardware(pipe, "127.0.0.3") as hw:
        q0 = hw.arm.read_joints()
        r = hw.arm.execute(plan_to(pipe, q0, [0.6, 0, 0, 0, 0, 0]))
        assert r.status == "protective_stop" and "safety mode 3" in r.detail, r
        assert r.duration < 1.0
        q_stop = hw.arm.read_joints()
        assert 0.0 < q_stop[0] - q0[0] < 0.6                             # stopped part way
        t0 = time.monotonic()
        hw.arm.recover()                                                  # waits out the 5 s, unlocks, re-uploads
        assert time.monotonic() - t0 > 4.0
        r = hw.arm.execute(plan_to(pipe, q_stop, [-0.2, 0, 0, 0, 0, 0]))
        assert r.ok, r


def test_lost_connection_is_an_outcome_and_reconnect_works(pipe):
    hw = hardware(pipe, "127.0.0.8")
    with fake_ur("127.0.0.8"):
        hw.connect()
        q0 = hw.arm.read_joints()
    r = hw.arm.execute(plan_to(pipe, q0, [0.2, 0, 0, 0, 0, 0]))   # the controller went away
    assert r.status == "connection_lost", r
    with fake_ur("127.0.0.8"):                                    # back (a restarted controller)
        hw.reconnect()
        assert hw.arm.execute(plan_to(pipe, hw.arm.read_joints(), [0.2, 0, 0, 0, 0, 0])).ok
        hw.disconnect()


def test_power_on_only_when_asked(pipe):
    with fake_ur("127.0.0.4", "--powered-off"):
        with pytest.raises(GraspAppError, match="not running.*--power-on"):
            hardware(pipe, "127.0.0.4").connect()
        with hardware(pipe, "127.0.0.4", power_on=True) as hw:
            assert hw.arm.execute(plan_to(pipe, hw.arm.read_joints(), [0.1, 0, 0, 0, 0, 0])).ok


def test_unreachable_controller_is_one_clear_error(pipe):
    with pytest.raises(GraspAppError, match="cannot reach the UR10e at 127.0.0.5"):
        hardware(pipe, "127.0.0.5").connect()


def test_pick_on_the_ur10e(tmp_path):
    """``graspapp pick --robot ur10e``: a dry run moves nothing; an executed attempt runs
    every stage against the fake (which has no object: the fingers close on nothing)."""
    from test_pick_cli import capture_for

    cap = capture_for("ur10e", tmp_path / "capture")
    base = [sys.executable, "-m", "graspapp.cli.main", "pick", "--robot", "ur10e", "--host", "127.0.0.6",
            "--generator", "antipodal", "--ranker", "analytic", "--speed", "0.3", "--camera", f"folder:{cap}"]
    with fake_ur("127.0.0.6"):
        r = subprocess.run([*base, "--dry-run", "--out", str(tmp_path / "dry")], capture_output=True, text=True,
                           timeout=600)
        assert r.returncode == 0, r.stderr[-3000:]
        rec = json.loads((tmp_path / "dry" / "trials.jsonl").read_text())
        assert rec["dry_run"] and rec["failure_reason"] is None and rec["hardware"] == "URHardware"
        r = subprocess.run([*base, "--yes", "--out", str(tmp_path / "run")], capture_output=True, text=True,
                           timeout=600)
        assert r.returncode == 0, r.stderr[-3000:]
    rec = json.loads((tmp_path / "run" / "trials.jsonl").read_text())
    names = [s["name"] for s in rec["stages"]]
    assert names[:5] == ["observe", "perceive", "generate", "rank", "plan"] and "close" in names, names
    assert rec["failure_reason"] == "missed grasp", rec["failure_reason"]
    assert (tmp_path / "run" / "object_s0_scene.npz").exists()
