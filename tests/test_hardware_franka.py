"""The FR3 adapter (franky-control) against franky-sim, a simulator that speaks the
libfranka protocol on 127.0.0.1:1337/1338, started and stopped by the fixture: a whole
pick's trajectories executed and tracked, the gripper, dry run and safety refusals.
These are protocol tests: franky-sim simulates no contact and no reflexes (the reflex test
runs on franka-sim: test_hardware_franka_reflex.py)."""

import numpy as np
import pytest

from hardware_sims import franky_sim
from graspapp.hardware.franka import FrankaHardware
from graspapp.hardware.safety import SafetyError, SafetyLimits
from graspapp.pipeline import Pipeline, PipelineConfig
from graspapp.motion.pick_planner import PlannerConfig
from graspapp.robots import workcell_boxes
from graspapp.types import GraspSet

pytest.importorskip("franky", reason="the franka extra is not installed: pip install -e '.[test]'")

SPEED = 0.3
TRACK_MAX = 0.05   # rad: the largest deviation from the plan while moving (franky-sim lags a little)
SETTLE = 0.04      # rad: HARDWARE.md measured up to 36 mrad right after a motion returns


@pytest.fixture(scope="module")
def fr3():
    """One connected FrankaHardware for the module: libfranka allows one client per robot."""
    pipe = Pipeline(PipelineConfig(robot="fr3", generator=PipelineConfig().generator.__class__(name="antipodal"),
                                   planner=PlannerConfig(speed=SPEED)))
    boxes = workcell_boxes(pipe.robot.workcell)
    pipe.add_workcell_boxes(boxes)
    safety = SafetyLimits.for_robot(pipe.robot, pipe.kin, boxes=boxes, speed=SPEED)
    with franky_sim():
        hw = FrankaHardware("127.0.0.1", safety, camera=None, realtime=False,
                            joint_names=pipe.robot.arm_joints)
        with hw:
            yield pipe, hw


def top_grasp(pipe) -> GraspSet:
    """One grasp from above on a 5 cm cube standing on the support."""
    c = np.r_[pipe.robot.workcell.support_xy, pipe.robot.workcell.support_size[2] + 0.025]
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])   # +z (approach) down, +x closing along world x
    T[:3, 3] = c + [0, 0, pipe.gripper.grasp_depth]
    return GraspSet(T[None], np.array([0.05]), np.ones(1), "world", pipe.gripper.name)


def cube_points(pipe) -> np.ndarray:
    c = np.r_[pipe.robot.workcell.support_xy, pipe.robot.workcell.support_size[2] + 0.025]
    g = np.stack(np.meshgrid(*[np.linspace(-0.025, 0.025, 6)] * 3), -1).reshape(-1, 3)
    return c + g


def test_a_whole_pick_is_executed_and_tracked(fr3):
    pipe, hw = fr3
    q = hw.arm.read_joints()
    to_home = pipe.planner.time(np.stack([q, pipe.robot.home]))
    assert hw.arm.execute(to_home).ok
    out = pipe.planner.plan(hw.arm.read_joints(), top_grasp(pipe), cube_points(pipe),
                            np.r_[pipe.robot.workcell.bin_xy, 0.3], pipe.robot.workcell.support_size[2], seed=0)
    plan = out.plan
    assert plan is not None, out.failures
    for name in ("to_pregrasp", "approach", "lift", "transfer"):
        traj = getattr(plan, name)
        if name == "lift":  # re-timed from where the arm is, as execute_pick does
            traj = pipe.planner.retime_from(hw.arm.read_joints(), traj)
        res = hw.arm.execute(traj)
        assert res.ok, (name, res)
        track = hw.arm.last_tracking
        assert track["samples"] > 3 and track["max_rad"] < TRACK_MAX, (name, track)
        assert np.abs(hw.arm.read_joints() - traj.positions[-1]).max() < SETTLE


def test_gripper_open_and_grasp(fr3):
    _, hw = fr3
    assert abs(hw.gripper.move(0.08).width - 0.08) < 0.005
    s = hw.gripper.grasp(0.0, force=20.0)
    assert s.width < 0.003 and not s.holding          # closed on nothing: not a grasp
    assert hw.gripper.move(0.06).width == pytest.approx(0.06, abs=0.005)


def test_safety_refuses_before_anything_moves(fr3):
    pipe, hw = fr3
    q0 = hw.arm.read_joints()
    fast = pipe.planner.time(np.stack([q0, q0 + [0.5, 0, 0, 0, 0, 0, 0]]))
    fast = fast.__class__(fast.joint_names, fast.dt / 4, fast.positions, fast.velocities, fast.accelerations)
    with pytest.raises(SafetyError, match="exceeds"):
        hw.arm.execute(fast)                               # 4x faster than the speed cap allows
    with pytest.raises(SafetyError, match="force 500"):
        hw.gripper.grasp(0.0, force=500.0)
    assert np.abs(hw.arm.read_joints() - q0).max() < 1e-3  # nothing moved
