"""The collision modes and the pick planner's choices, on the FR3 model with its workcell:
APPROACH lets the fingers (not the hand) into the object's hull, CARRY checks the attached
object against the cell, the planner backs a grasp off the support, flips it about its
approach axis when that is nearer, and walks the ranked list until one plans."""

import numpy as np
import pytest

from graspapp.geometry.se3 import make_pose, rot_z
from graspapp.motion.collision import Mode
from graspapp.motion.pick_planner import PlannerConfig
from graspapp.pipeline import Pipeline, PipelineConfig
from graspapp.robots import workcell_boxes
from graspapp.types import GraspSet


@pytest.fixture(scope="module")
def pipe():
    p = Pipeline(PipelineConfig(generator=PipelineConfig().generator.__class__(name="antipodal")))
    p.add_workcell_boxes(workcell_boxes(p.robot.workcell))
    return p


def cube(pipe, size=0.05):
    c = np.r_[pipe.robot.workcell.support_xy, pipe.robot.workcell.support_size[2] + size / 2]
    g = np.stack(np.meshgrid(*[np.linspace(-size / 2, size / 2, 16)] * 3), -1).reshape(-1, 3)
    return c, c + g


def top_grasp(pipe, centre, depth=0.0, yaw=0.0):
    """From above, closing along world x (rotated by yaw), the grasp centre ``depth`` below
    the cube's centre."""
    R = np.diag([1.0, -1.0, -1.0]) @ rot_z(yaw)
    return make_pose(R, centre - [0, 0, depth] + [0, 0, pipe.gripper.grasp_depth])


def test_approach_lets_fingers_not_the_hand_into_the_object(pipe):
    centre, pts = cube(pipe)
    pts = centre + (pts - centre) * [1.8, 1.0, 1.0]   # 9 cm along the closing axis: the open fingers are in its hull
    pipe.world.set_object(pts, pipe.robot.workcell.support_size[2])
    T = top_grasp(pipe, centre)
    assert pipe.world.tool_pose_valid(T, Mode.APPROACH) and not pipe.world.tool_pose_valid(T, Mode.TRANSIT)
    tall = centre + (pts - centre) * [1.0, 1.0, 4.0] + [0, 0, 0.075]   # 20 cm tall
    pipe.world.set_object(tall, pipe.robot.workcell.support_size[2])
    assert not pipe.world.tool_pose_valid(T, Mode.APPROACH)          # now the hand itself is inside it
    pipe.world.clear_object()


def test_carry_checks_the_attached_object_against_the_cell(pipe):
    centre, pts = cube(pipe)
    plan = pipe.planner.plan(pipe.robot.home, GraspSet(top_grasp(pipe, centre)[None], np.array([0.05]), np.ones(1),
                                                        "world", pipe.gripper.name),
                             pts, np.r_[pipe.robot.workcell.bin_xy, 0.3], pipe.robot.workcell.support_size[2],
                             seed=0).plan
    assert plan is not None
    q = plan.lift.positions[-1]
    T_grasp = plan.T_world_grasp
    pipe.world.attach_object(pts, T_grasp)
    assert pipe.world.is_valid(q, Mode.CARRY)
    # carried 2 cm lower, into the support it rests on: exempt (it starts in contact there)
    pipe.world.attach_object(pts - [0, 0, 0.02], T_grasp)
    assert pipe.world.is_valid(plan.lift.positions[0], Mode.CARRY)
    # carried 10 cm lower: through the support into the table, which is checked
    pipe.world.attach_object(pts - [0, 0, 0.10], T_grasp)
    assert not pipe.world.is_valid(plan.lift.positions[0], Mode.CARRY)
    pipe.world.detach_object()
    assert pipe.world.is_valid(plan.lift.positions[0], Mode.CARRY)


def test_a_grasp_into_the_support_is_backed_off(pipe):
    centre, pts = cube(pipe)
    pipe.world.set_object(pts, pipe.robot.workcell.support_size[2])
    low = top_grasp(pipe, centre, depth=0.015)       # fingertips at the support top, within its margin
    T = pipe.planner._feasible_grasp_pose(low, pts)
    assert T is not None
    back = np.linalg.norm(T[:3, 3] - low[:3, 3])
    assert 0.005 <= back <= pipe.planner.cfg.max_backoff + 1e-9
    assert np.allclose(T[:3, :3], low[:3, :3])       # along the approach axis only
    assert pipe.planner._feasible_grasp_pose(top_grasp(pipe, centre, depth=0.2), pts) is None
    pipe.world.clear_object()


def test_a_bar_lying_flat_is_grasped_by_the_ends_of_long_pads():
    """The UR10e gripper's pads are 30 mm long: on a bar 18 mm high lying on the support,
    backed off until the fingertips clear it, the object covers only the pads' last 12 mm.
    That is enough (``backoff_overlap``, 10 mm, less than half of those pads); on a bar 12 mm
    high (6 mm) it is not."""
    ur = Pipeline(PipelineConfig(robot="ur10e", generator=PipelineConfig().generator.__class__(name="antipodal")))
    ur.add_workcell_boxes(workcell_boxes(ur.robot.workcell))
    top, g = ur.robot.workcell.support_size[2], ur.gripper
    for height, kept in ((0.018, True), (0.012, False)):
        grid = np.stack(np.meshgrid(np.linspace(-0.009, 0.009, 10), np.linspace(-0.04, 0.04, 30),
                                    np.linspace(0.0, height, 10)), -1).reshape(-1, 3)
        pts = grid + np.r_[ur.robot.workcell.support_xy, top]
        ur.world.set_object(pts, top)
        # from above, closing across the bar, the fingertips 4 mm into the support
        T = make_pose(np.diag([1.0, -1.0, -1.0]), np.r_[ur.robot.workcell.support_xy, top - 0.004 + g.finger_tip_z])
        backed = ur.planner._feasible_grasp_pose(T, pts)
        assert (backed is not None) == kept, height
        if kept:
            assert top + 0.005 < backed[2, 3] - g.finger_tip_z < top + height - ur.planner.cfg.backoff_overlap
        ur.world.clear_object()


def test_a_flat_object_is_grasped_with_the_fingertips_near_the_support():
    """A bar 8.5 mm high (a pair of scissors lying flat) cannot cover the pads once the
    fingertips keep support_margin (5 mm) off the support: refused. With
    ``planner.flat_objects`` (on by default) the grasp is backed off in 1 mm steps to 1-2 mm above the
    support, where the bar covers the pads over ``flat_cover`` (5 mm); a 4.5 mm bar (a
    wrench's shaft) cannot and is refused either way; an 18 mm bar is not flat and keeps
    the 5 mm rule."""
    for flat, expect in ((False, None), (True, (0.001, 0.005))):
        ur = Pipeline(PipelineConfig(robot="ur10e", generator=PipelineConfig().generator.__class__(name="antipodal"),
                                     planner=PlannerConfig(flat_objects=flat)))
        ur.add_workcell_boxes(workcell_boxes(ur.robot.workcell))
        top, g = ur.robot.workcell.support_size[2], ur.gripper
        for height in (0.0085, 0.0045, 0.018):
            grid = np.stack(np.meshgrid(np.linspace(-0.009, 0.009, 10), np.linspace(-0.04, 0.04, 30),
                                        np.linspace(0.0, height, 10)), -1).reshape(-1, 3)
            pts = grid + np.r_[ur.robot.workcell.support_xy, top]
            ur.planner.set_object_height(pts, top)
            assert ur.planner.flat_object(pts, top) == (flat and height < 0.01)
            ur.world.set_object(pts, top)
            # from above, closing across the bar, the fingertips 3.5 mm into the support (backed off in
            # 5 mm steps, on a flat object in 1 mm steps)
            T = make_pose(np.diag([1.0, -1.0, -1.0]), np.r_[ur.robot.workcell.support_xy, top - 0.0035 + g.finger_tip_z])
            backed = ur.planner._feasible_grasp_pose(T, pts)
            tip = None if backed is None else backed[2, 3] - g.finger_tip_z - top
            if height > 0.01:   # as the 5 mm rule has it, either way
                assert tip is not None and 0.005 < tip < height - ur.planner.cfg.backoff_overlap
            elif expect is None or height < 0.005:
                assert tip is None
            else:
                assert expect[0] < tip < expect[1] and tip <= height - ur.planner.cfg.flat_cover
            ur.world.clear_object()


def test_the_nearer_flip_is_used_and_a_bad_grasp_is_skipped(pipe):
    centre, pts = cube(pipe)
    good = top_grasp(pipe, centre, yaw=np.pi / 2)
    flipped = good @ make_pose(rot_z(np.pi))          # the same grasp, the other way round
    unreachable = make_pose(np.eye(3), [2.5, 0.0, 0.3])
    gs = GraspSet(np.stack([unreachable, flipped]), np.full(2, 0.05), np.array([0.9, 0.8]), "world",
                  pipe.gripper.name)
    out = pipe.planner.plan(pipe.robot.home, gs, pts, np.r_[pipe.robot.workcell.bin_xy, 0.3],
                            pipe.robot.workcell.support_size[2], seed=0)
    assert out.plan is not None and out.plan.grasp_index == 1 and out.tried == 2
    assert sum(out.failures.values()) == 1
    a = pipe.planner.plan(pipe.robot.home, GraspSet(good[None], np.array([0.05]), np.ones(1), "world",
                                                     pipe.gripper.name), pts, np.r_[pipe.robot.workcell.bin_xy, 0.3],
                          pipe.robot.workcell.support_size[2], seed=0).plan
    # both forms of the grasp lead to the same gripper pose up to the symmetry: the planner
    # picks the one nearer the start, whichever was given
    Ra, Rb = a.T_world_grasp[:3, :3], out.plan.T_world_grasp[:3, :3]
    assert np.allclose(Ra, Rb, atol=1e-6)


def test_a_lift_retimed_from_a_joint_pushed_past_its_limit_starts_at_the_limit(pipe):
    """The closing fingers may push a simulated joint 1e-4 rad past its limit; the re-timed
    lift must still pass the safety layer's limit check."""
    kin = pipe.kin
    q0 = np.clip(pipe.robot.home, kin.lower, kin.upper)
    q0[4] = kin.upper[4]
    traj = pipe.planner.time(np.stack([q0, q0 - 0.1]))
    pushed = q0.copy()
    pushed[4] += 1e-4
    out = pipe.planner.retime_from(pushed, traj)
    assert np.all(out.positions <= kin.upper + 1e-9) and np.abs(out.positions[0] - pushed).max() <= 1e-4 + 1e-12


def test_a_long_bar_is_turned_and_lowered_into_the_bin(pipe):
    """A 22 cm bar lying across the FR3's 26 x 20 cm bin (inside) fits only along its length:
    the planned transfer ends with the bar, as grasped, turned to fit inside the walls and
    lowered to ``place_clearance`` above the floor (the gripper pointing down over the bin's
    centre, as before, left it overhanging a wall or dropped it from above the walls). One
    that fits at no turn is dropped so, turned to overhang the walls least."""
    top, cfg = pipe.robot.workcell.support_size[2], pipe.planner.cfg
    grid = np.stack(np.meshgrid(np.linspace(-0.015, 0.015, 6), np.linspace(-0.11, 0.11, 40),
                                np.linspace(0.0, 0.03, 6)), -1).reshape(-1, 3)
    pts = grid + np.r_[pipe.robot.workcell.support_xy, top]
    centre = np.r_[pipe.robot.workcell.support_xy, top + 0.015]
    grasp = GraspSet(top_grasp(pipe, centre)[None], np.array([0.03]), np.ones(1), "world", pipe.gripper.name)
    plan = pipe.planner.plan(pipe.robot.home, grasp, pts, pipe.robot.workcell.place_position, top, seed=0).plan
    assert plan is not None
    T_end = pipe.kin.fk(plan.transfer.positions[-1], pipe.robot.tool_frame)
    placed = (T_end @ np.linalg.inv(plan.T_world_grasp) @ np.c_[pts, np.ones(len(pts))].T).T[:, :3]
    lo, hi, floor, _ = pipe.robot.workcell.bin_inside
    assert np.all(placed[:, :2] >= lo + cfg.place_margin - 1e-3) and np.all(placed[:, :2] <= hi - cfg.place_margin + 1e-3)
    assert abs(placed[:, 2].min() - (floor + cfg.place_clearance)) < 2e-3
    assert np.ptp(placed[:, 0]) > 0.2                      # along the bin's 28 cm side
    # 30 cm long, it fits at no turn: dropped as before, the gripper pointing down over the
    # bin, turned so that the bar overhangs the walls least (along a diagonal: 3.3 cm; along
    # the bin's 26 cm side 4 cm, across its 20 cm side 10 cm)
    long = centre + (pts - centre) * [1, 30 / 22, 1]
    local = (np.linalg.inv(plan.T_world_grasp) @ np.c_[long, np.ones(len(long))].T).T[:, :3]
    assert pipe.planner.place_poses(plan.T_world_grasp, local) == []
    wrist = pipe.robot.home + np.r_[np.zeros(len(pipe.robot.home) - 1), np.pi / 4]   # nearest: the bar across
    for carried in (None, local):
        q = pipe.planner.place_configuration(pipe.robot.workcell.place_position, wrist, np.random.default_rng(0),
                                             carried)
        R = pipe.kin.fk(q, pipe.robot.tool_frame)[:3, :3]
        overhang = np.max(np.ptp((local @ R.T)[:, :2], 0) - (hi - lo))
        assert overhang > 0.09 if carried is None else overhang < 0.035


@pytest.mark.parametrize("robot", ["fr3", "ur10e"])
def test_a_finger_that_would_close_into_the_support_is_refused(robot):
    """A plate lying on the support, overhanging its edge, pinched at the edge with the
    closing axis 45 deg from level: the lower finger, open, is clear of the support beside
    it, but closing (inwards and up) drives it into the support's side, so the fingers
    would stall there on nothing. The planner refuses the grasp. The same fingers placed at
    an opening agree with a robot model whose fingers are locked at that opening."""
    from graspapp.motion.collision import CollisionWorld
    from graspapp.motion.kinematics import Kinematics

    p = Pipeline(PipelineConfig(robot=robot, generator=PipelineConfig().generator.__class__(name="antipodal")))
    p.add_workcell_boxes(workcell_boxes(p.robot.workcell))
    wc = p.robot.workcell
    top, edge = wc.support_size[2], wc.support_xy[0] + wc.support_size[0] / 2
    plate = np.stack(np.meshgrid(np.linspace(-0.06, 0.02, 33), np.linspace(-0.05, 0.05, 21),
                                 np.linspace(0.0, 0.01, 5)), -1).reshape(-1, 3) + [edge, wc.support_xy[1], top]
    p.world.set_object(plate, top)
    s = np.sqrt(0.5)
    R = np.array([[-s, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, -s]])    # closing axis inwards and up
    T = make_pose(R, np.array([edge, wc.support_xy[1], top + 0.005]) - R[:, 2] * p.gripper.grasp_depth)
    assert p.world.tool_pose_valid(T, Mode.APPROACH)                  # open: clear
    assert not p.world.tool_pose_valid(T, Mode.APPROACH, width=0.015)
    assert p.planner._feasible_grasp_pose(T, plate) is None
    p.world.clear_object()
    locked = CollisionWorld(Kinematics(p.robot, finger_position=0.0075), support_margin=p.world.support_margin)
    for box in workcell_boxes(wc):
        locked.add_box(box.name, box.T_world_box, box.size, support=box.name == "support")
    seen = set()
    for dz in np.linspace(-0.04, 0.04, 17):
        Tz = make_pose(R, T[:3, 3] + [0.0, 0.0, dz])
        valid = locked.tool_pose_valid(Tz, Mode.APPROACH)
        assert valid == p.world.tool_pose_valid(Tz, Mode.APPROACH, width=0.015), dz
        seen.add(valid)
    assert seen == {True, False}                                      # poses on both sides of the support's top
