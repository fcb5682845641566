import numpy as np
import pybullet as pb
import pytest

from graspapp.geometry.se3 import make_pose, pose_from_pos_quat
from graspapp.hardware.safety import SafetyError, SafetyLimits
from graspapp.motion.collision import CollisionWorld, Mode
from graspapp.motion.kinematics import Kinematics
from graspapp.motion.planning import path_valid, plan_rrt_connect
from graspapp.motion.timing import time_parameterize
from graspapp.robots import load_robot

ROBOTS = ["fr3", "ur10e"]


@pytest.fixture(scope="module", params=ROBOTS)
def kin(request):
    return Kinematics(load_robot(request.param))


def test_fk_agrees_with_pybullet(kin):
    r = kin.robot
    c = pb.connect(pb.DIRECT)
    body = pb.loadURDF(str(r.resolved_urdf()), useFixedBase=True, physicsClientId=c)
    names = {pb.getJointInfo(body, j, physicsClientId=c)[1].decode(): j for j in range(pb.getNumJoints(body, physicsClientId=c))}
    links = {pb.getJointInfo(body, j, physicsClientId=c)[12].decode(): j for j in range(pb.getNumJoints(body, physicsClientId=c))}
    rng = np.random.default_rng(0)
    for _ in range(10):
        q = rng.uniform(kin.sample_lower, kin.sample_upper)
        for n, v in zip(r.arm_joints, q):
            pb.resetJointState(body, names[n], v, physicsClientId=c)
        for n in r.finger_joints:
            pb.resetJointState(body, names[n], r.gripper.max_width / 2, physicsClientId=c)
        for frame in (r.tool_frame, r.camera_frame):
            s = pb.getLinkState(body, links[frame], computeForwardKinematics=True, physicsClientId=c)
            assert np.allclose(pose_from_pos_quat(s[4], s[5]), kin.fk(q, frame), atol=1e-6)
    pb.disconnect(c)


def test_ik_round_trip(kin):
    rng = np.random.default_rng(1)
    solved = 0
    for _ in range(30):
        T = kin.fk(rng.uniform(kin.sample_lower, kin.sample_upper), kin.robot.tool_frame)
        q = kin.ik(T, kin.robot.tool_frame, kin.robot.home, rng=rng)
        if q is not None:
            solved += 1
            assert np.allclose(kin.fk(q, kin.robot.tool_frame), T, atol=1e-3)
            assert kin.within_limits(q)
    assert solved >= 27


@pytest.fixture(scope="module", params=ROBOTS)
def walled(request):
    """A robot with a table and a wall between two configurations on either side."""
    kin = Kinematics(load_robot(request.param))
    world = CollisionWorld(kin)
    world.add_box("table", make_pose(t=[0.4, 0, -0.02]), (2.0, 2.0, 0.04))
    reach = kin.robot.max_reach
    world.add_box("wall", make_pose(t=[0.55 * reach, 0.0, 0.25]), (0.3, 0.04, 0.5))
    rng = np.random.default_rng(2)
    down = np.diag([1.0, -1.0, -1.0])
    qa = kin.ik(make_pose(down, [0.55 * reach, 0.25, 0.3]), kin.robot.tool_frame, kin.robot.home, rng=rng,
                accept=world.is_valid)
    qb = kin.ik(make_pose(down, [0.55 * reach, -0.25, 0.3]), kin.robot.tool_frame, qa, rng=rng,
                accept=world.is_valid)
    assert qa is not None and qb is not None
    return kin, world, qa, qb


def test_rrt_path_is_collision_free_when_densely_rechecked(walled):
    kin, world, qa, qb = walled
    path = plan_rrt_connect(qa, qb, world.is_valid, kin.sample_lower, kin.sample_upper, seed=0, timeout=5.0)
    assert path is not None
    assert np.allclose(path[0], qa) and np.allclose(path[-1], qb)
    assert path_valid(path, world.is_valid, resolution=0.002)
    # the straight line is blocked, so the planner did real work
    assert not path_valid(np.stack([qa, qb]), world.is_valid, resolution=0.002)


def test_rrt_is_reproducible_for_a_seed(walled):
    kin, world, qa, qb = walled
    a = plan_rrt_connect(qa, qb, world.is_valid, kin.sample_lower, kin.sample_upper, seed=5, timeout=5.0)
    b = plan_rrt_connect(qa, qb, world.is_valid, kin.sample_lower, kin.sample_upper, seed=5, timeout=5.0)
    assert np.array_equal(a, b)


def test_ruckig_trajectory_respects_limits_and_path(walled):
    kin, world, qa, qb = walled
    r = kin.robot
    path = plan_rrt_connect(qa, qb, world.is_valid, kin.sample_lower, kin.sample_upper, seed=0, timeout=5.0)
    vmax, amax, jmax = r.velocity_limits * 0.5, r.acceleration_limits * 0.3, r.jerk_limits * 0.05
    traj = time_parameterize(path, vmax, amax, jmax, dt=0.002, joint_names=r.arm_joints)
    assert np.allclose(traj.positions[0], path[0]) and np.allclose(traj.positions[-1], path[-1])
    assert (np.abs(traj.velocities) <= vmax * 1.001).all()
    assert (np.abs(traj.accelerations) <= amax * 1.001).all()
    fd = np.diff(traj.positions, axis=0) / traj.dt
    assert (np.abs(fd) <= vmax * 1.01).all()
    assert np.abs(traj.velocities[[0, -1]]).max() == 0.0
    assert path_valid(traj.positions, world.is_valid, resolution=0.01)


def test_collision_world_modes(walled):
    kin, world, qa, _ = walled
    T = kin.fk(qa, kin.robot.tool_frame)
    assert world.is_valid(qa, Mode.TRANSIT)
    assert world.tool_pose_valid(T)
    assert not world.tool_pose_valid(T @ make_pose(t=[0, 0, 0.35]))  # pushed through the table


def test_safety_limits_refuse_bad_trajectories(walled):
    kin, _, qa, qb = walled
    r = kin.robot
    limits = SafetyLimits.for_robot(r, kin)
    traj = time_parameterize(np.stack([qa, qb]), r.velocity_limits * 0.5, r.acceleration_limits * 0.3,
                             r.jerk_limits * 0.05, dt=0.004, joint_names=r.arm_joints)
    limits.check(traj, qa)
    with pytest.raises(SafetyError, match="starts"):
        limits.check(traj, qb)
    fast = time_parameterize(np.stack([qa, qb]), r.velocity_limits * 3, r.acceleration_limits * 3,
                             r.jerk_limits, dt=0.004, joint_names=r.arm_joints)
    with pytest.raises(SafetyError, match="exceeds"):
        limits.check(fast, qa)


@pytest.mark.parametrize("robot", ROBOTS)
def test_fingers_may_come_closer_to_the_support_with_support_margin(robot):
    """A top-down tool pose whose fingertips end 3 mm above a support: refused at the
    collision world's 5 mm margin; with a 1 mm support_margin allowed on the approach (and
    the lift, CARRY), not in TRANSIT; and the same pose 3 mm above a box that is not the
    support is refused still."""
    r = load_robot(robot)
    kin = Kinematics(r)
    tip = r.gripper.finger_tip_z                   # the fingertips' depth along the tool's z
    T = make_pose(np.diag([1.0, -1.0, -1.0]), [0.5, 0.0, 0.1 + tip + 0.003])
    for support, margin, expect in ((True, None, (False, False, False)), (True, 0.001, (True, True, False)),
                                    (False, 0.001, (False, False, False))):
        world = CollisionWorld(kin, support_margin=margin)
        world.add_box("support", make_pose(t=[0.5, 0.0, 0.05]), (0.2, 0.2, 0.1), support=support)
        got = tuple(world.tool_pose_valid(T, m) for m in (Mode.APPROACH, Mode.CARRY, Mode.TRANSIT))
        assert got == expect, (support, margin, got)
