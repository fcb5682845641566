"""The one safety layer: what it refuses before anything moves, on the real robot models."""

import numpy as np
import pytest

from graspapp.hardware.safety import SafetyError, SafetyLimits
from graspapp.motion.kinematics import Kinematics
from graspapp.motion.timing import time_parameterize
from graspapp.robots import Box, load_robot
from graspapp.types import JointTrajectory


@pytest.fixture(scope="module")
def fr3():
    robot = load_robot("fr3")
    return robot, Kinematics(robot)


def timed(robot, path, scale=0.3):
    return time_parameterize(np.asarray(path), robot.velocity_limits * scale, robot.acceleration_limits * scale,
                             robot.jerk_limits * 0.01, dt=0.004, joint_names=robot.arm_joints)


def test_a_planned_motion_passes(fr3):
    robot, kin = fr3
    limits = SafetyLimits.for_robot(robot, kin)
    q0 = robot.home
    limits.check(timed(robot, [q0, q0 + [0.4, 0, 0, 0, 0, 0, 0]]), q0)


def test_declared_velocities_are_not_trusted(fr3):
    """A 2.9 rad jump in 4 ms declared at 0 rad/s (joint 1 from -1.45 to 1.45, inside its
    position limits)."""
    robot, kin = fr3
    limits = SafetyLimits.for_robot(robot, kin)
    q = np.tile(robot.home, (10, 1))
    q[:, 0] = -1.45
    q[5:, 0] = 1.45
    traj = JointTrajectory(robot.arm_joints, 0.004, q, np.zeros_like(q), np.zeros_like(q))
    with pytest.raises(SafetyError, match="fr3_joint1 velocity 725.000 .* computed from the positions"):
        limits.check(traj, q[0])


def test_bad_sample_time_and_joint_names(fr3):
    robot, kin = fr3
    limits = SafetyLimits.for_robot(robot, kin)
    q = np.tile(robot.home, (3, 1))
    z = np.zeros_like(q)
    with pytest.raises(SafetyError, match="dt = 0.0"):
        limits.check(JointTrajectory(robot.arm_joints, 0.0, q, z, z), robot.home)
    names = robot.arm_joints[::-1]
    with pytest.raises(SafetyError, match="are not the arm's"):
        limits.check(JointTrajectory(names, 0.004, q, z, z), robot.home)


def test_the_speed_cap(fr3):
    robot, kin = fr3
    q0 = robot.home
    traj = timed(robot, [q0, q0 + [0.6, 0, 0, 0, 0, 0, 0]], scale=0.3)
    SafetyLimits.for_robot(robot, kin, speed=0.3).check(traj, q0)
    with pytest.raises(SafetyError, match=r"exceeds .*\(10% of its limit"):
        SafetyLimits.for_robot(robot, kin, speed=0.1).check(traj, q0)


def test_the_cell_and_keep_out_zones_are_checked(fr3):
    """A small keep-out box on the tool's path, half-way through a motion, is hit by the
    hand's real geometry; the same motion without it passes."""
    robot, kin = fr3
    q0 = robot.home
    traj = timed(robot, [q0, q0 + [1.2, 0, 0, 0, 0, 0, 0]])
    T = kin.fk(traj.positions[len(traj.positions) // 2], robot.tool_frame)
    wall = Box("keep_out:wall", T, (0.02, 0.02, 0.02))
    SafetyLimits.for_robot(robot, kin).check(traj, q0)
    with pytest.raises(SafetyError, match="would hit keep_out:wall"):
        SafetyLimits.for_robot(robot, kin, boxes=[wall]).check(traj, q0)


def test_every_sample_is_checked(fr3):
    """A collision at one sample only, between the samples a 1-in-50 check would see."""
    robot, kin = fr3
    q0 = robot.home
    traj = timed(robot, [q0, q0 + [1.2, 0, 0, 0, 0, 0, 0]])
    k = len(traj.positions) // 50 * 7 + 3
    bad = traj.positions[k]
    limits = SafetyLimits.for_robot(robot, kin)
    one = SafetyLimits(**{**limits.__dict__, "collisions": lambda q: [("hand", "x")] if np.array_equal(q, bad) else []})
    with pytest.raises(SafetyError, match=f"hand would hit x at t = {k * 0.004:.3f} s"):
        one.check(traj, q0)


def test_gripper_limits(fr3):
    robot, kin = fr3
    limits = SafetyLimits.for_robot(robot, kin)
    limits.check_gripper(0.08, 40.0)
    with pytest.raises(SafetyError, match="force 80.0 N outside"):
        limits.check_gripper(0.0, 80.0)
    with pytest.raises(SafetyError, match="width -0.01"):
        limits.check_gripper(-0.01)
