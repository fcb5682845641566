"""Which contacts the simulated arm counts as a collision (a real arm's protective stop): on
both robots' real URDFs, with PyBullet's contact list replaced by chosen contacts."""

import pytest

from graspapp.hardware import pybullet_sim
from graspapp.hardware.pybullet_sim import PyBulletHardware
from graspapp.hardware.safety import SafetyLimits
from graspapp.motion.kinematics import Kinematics
from graspapp.robots import load_robot
from graspapp.sim.scene import Workcell

OBJECT = 10_000   # a body id for the object that no real body has


def contact(body_b: int, link_a: int, force: float) -> tuple:
    """A row of pb.getContactPoints: body B at index 2, link of A at 3, normal force at 9."""
    return (0, 0, body_b, link_a, -1, (0, 0, 0), (0, 0, 0), (0, 0, 1), 0.0, force)


@pytest.fixture(params=["fr3", "ur10e"])
def hw(request):
    robot = load_robot(request.param)
    cell = Workcell(robot)
    cell.object_body = OBJECT
    hw = PyBulletHardware(cell, SafetyLimits.for_robot(robot, Kinematics(robot), boxes=cell.boxes))
    yield hw
    cell.close()


def collision(monkeypatch, hw, robot_on_object, object_on_others):
    cell = hw.cell

    def points(bodyA, bodyB=-1, **kw):
        if bodyA == cell.robot_body:
            return robot_on_object if bodyB == OBJECT else []
        if bodyA == OBJECT:                 # the object's own contacts: the robot's and the others'
            return [contact(cell.robot_body, c[3], c[9]) for c in robot_on_object] + object_on_others
        return []

    monkeypatch.setattr(pybullet_sim.pb, "getContactPoints", points)
    return hw.arm._collision()


def test_the_held_object_against_the_hand_is_no_collision_unless_it_touches_the_cell(monkeypatch, hw):
    arm, cell = hw.arm, hw.cell
    palm = cell.link_index[{"fr3": "fr3_hand", "ur10e": "gripper_base"}[cell.robot.name]]
    camera = cell.link_index[cell.robot.camera_frame]    # the camera on the hand
    assert {palm, camera} <= arm._hand_links and not arm._hand_links & {*arm.ids, *arm._finger_links}
    fingers = sorted(arm._finger_links)
    held = [contact(OBJECT, f, 30.0) for f in fingers]
    on_hand = [*held, contact(OBJECT, camera, 40.0)]
    floor = [contact(cell.static_bodies["bin_floor"], -1, 5.0)]
    hw.gripper.closed = True
    assert collision(monkeypatch, hw, on_hand, []) is None                 # carried: inside the payload
    assert collision(monkeypatch, hw, held, []) is None
    assert f"link {camera} hit the object" in collision(monkeypatch, hw, on_hand, floor)   # pressed into the bin
    one_finger = [held[0], contact(OBJECT, camera, 40.0)]
    assert f"link {camera} hit the object" in collision(monkeypatch, hw, one_finger, [])    # not held
    wrist = cell.joint_index[cell.robot.arm_joints[-1]]                     # the last arm link: not the payload
    assert f"link {wrist} hit the object" in collision(monkeypatch, hw, [*held, contact(OBJECT, wrist, 40.0)], [])
    hw.gripper.closed = False                                              # open (the approach): any push counts
    assert f"link {camera} hit the object" in collision(monkeypatch, hw, on_hand, [])
    assert collision(monkeypatch, hw, [*held, contact(OBJECT, camera, 1.0)], []) is None   # under 2 N


@pytest.mark.parametrize("robot", ["fr3", "ur10e"])
def test_objects_are_dropped_with_the_arm_at_home_and_never_touch_it(robot):
    """At the URDF's zero angles the UR10e's arm lies over the support: objects dropped there
    came to rest on it and fell off once the arm moved. The cell starts at home."""
    import numpy as np
    import pybullet as pb

    from graspapp.sim.objects import resolve_object
    spec = load_robot(robot)
    cell = Workcell(spec)
    try:
        arm = [cell.joint_index[n] for n in spec.arm_joints]
        assert np.allclose([s[0] for s in pb.getJointStates(cell.robot_body, arm, **cell.kw)], spec.home, atol=1e-6)
        for seed in range(3):
            cell.place_object(resolve_object("box_long"), np.random.default_rng(seed))
            assert not pb.getContactPoints(cell.object_body, cell.robot_body, **cell.kw)
            assert np.allclose([s[0] for s in pb.getJointStates(cell.robot_body, arm, **cell.kw)], spec.home, atol=2e-3)
    finally:
        cell.close()
