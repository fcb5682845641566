import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from graspapp.errors import InputError
from graspapp.geometry.gripper import (CLEAR, MOVED, STUCK, centred_between_fingers, change_gripper, clear_of_points,
                                       contact_patches,
                                       from_convention, grasp_centres, gripper_regions, pad_overlap, pads_overlap,
                                       points_in_grasp_frames)
from graspapp.geometry.se3 import check_pose, invert, is_rigid, look_at, make_pose, pose_from_pos_quat, pose_to_pos_quat
from graspapp.robots import load_gripper

RNG = np.random.default_rng(0)


def random_poses(n):
    return np.stack([make_pose(Rotation.random(random_state=int(RNG.integers(1e9))).as_matrix(), RNG.normal(size=3))
                     for _ in range(n)])


def test_invert_is_group_inverse():
    T = random_poses(20)
    assert np.allclose(np.einsum("nij,njk->nik", T, invert(T)), np.eye(4), atol=1e-12)
    assert is_rigid(invert(T)).all()


def test_pos_quat_round_trip_uses_scalar_last():
    T = random_poses(1)[0]
    p, q = pose_to_pos_quat(T)
    assert np.allclose(pose_from_pos_quat(p, q), T)
    assert np.allclose(pose_to_pos_quat(np.eye(4))[1], [0, 0, 0, 1])


def test_look_at_points_z_at_target():
    T = look_at([1.0, 0.5, 0.8], [0.0, 0.0, 0.0])
    z = T[:3, 2]
    assert np.allclose(z, -np.array([1.0, 0.5, 0.8]) / np.linalg.norm([1.0, 0.5, 0.8]))
    assert is_rigid(T)
    assert T[2, 1] < 0  # image y (down) points down in the world


def test_check_pose_rejects_bad_transforms():
    with pytest.raises(InputError, match="rigid"):
        check_pose(np.diag([1, 1, 2, 1.0]), "T")
    with pytest.raises(InputError, match="shape"):
        check_pose(np.eye(3), "T")


@pytest.mark.parametrize("conv", ["acronym", "contact_graspnet", "franka_hand_link", "tcp"])
def test_convention_round_trips(conv):
    g = load_gripper("franka_hand")
    T = random_poses(10)
    back = from_convention(from_convention(T, "acronym", conv, g), conv, "acronym", g)
    assert np.allclose(back, T)


def test_franka_hand_link_relation_and_tcp():
    g = load_gripper("franka_hand")
    T = np.eye(4)[None]
    hand = from_convention(T, "acronym", "franka_hand_link", g)[0]
    # the hand link's y axis is the closing direction (+x of the graspapp frame)
    assert np.allclose(hand[:3, 1], [1, 0, 0])
    tcp = from_convention(T, "acronym", "tcp", g)[0]
    assert np.allclose(tcp[:3, 3], [0, 0, 0.1034])


def test_change_gripper_keeps_grasp_centre():
    a, b = load_gripper("franka_hand"), load_gripper("pinch_85")
    T = random_poses(5)
    assert np.allclose(grasp_centres(change_gripper(T, a, b), b), grasp_centres(T, a))


def test_gripper_regions_classify_points():
    g = load_gripper("franka_hand")
    pose = np.eye(4)[None]
    pts = np.array([[0.0, 0.0, g.grasp_depth],          # between the pads
                    [0.045, 0.0, g.grasp_depth],        # inside the +x finger at 8 cm opening
                    [0.0, 0.0, 0.03],                   # inside the palm
                    [0.0, 0.0, 0.2]])                   # in front of the fingertips
    body, closing = gripper_regions(points_in_grasp_frames(pose, pts), g, g.max_width)
    assert closing[0].tolist() == [True, False, False, False]
    assert body[0].tolist() == [False, True, True, False]


def test_clear_of_points_moves_a_grasp_off_the_cloud_by_the_smallest_offset():
    """A 4 cm block between the pads: a centred grasp stays; one 2.5 cm off along the closing
    axis (a finger inside the block) moves back along that axis only as far as the clearance
    needs, keeping its rotation; one that no offset frees (a block wider than the stroke)
    stays where it was."""
    g = load_gripper("franka_hand")
    xs, ys, zs = np.meshgrid(np.linspace(-0.02, 0.02, 9), np.linspace(-0.01, 0.01, 5),
                             np.linspace(g.pad_z[0], g.finger_tip_z + 0.01, 9), indexing="ij")
    block = np.c_[xs.ravel(), ys.ravel(), zs.ravel()]
    R = Rotation.from_euler("xyz", [0.3, -0.2, 1.0]).as_matrix()
    base = make_pose(R, [0.1, 0.2, 0.3])
    pts = block @ R.T + base[:3, 3]                                  # the block in the grasp's frame
    off = base @ make_pose(t=[0.025, 0.0, 0.0])
    poses, state = clear_of_points(np.stack([base, off]), pts, g, 0.003)
    assert state.tolist() == [CLEAR, MOVED] and np.allclose(poses[0], base)
    assert np.allclose(poses[1, :3, :3], R)
    shift = (invert(off) @ poses[1])[:3, 3]                          # in the grasp's own frame
    needed = 0.025 - (g.max_width / 2 - 0.02 - 0.003)                # the finger's inner face 3 mm off the block
    assert abs(shift[1]) < 1e-9 and abs(shift[2]) < 1e-9 and needed <= -shift[0] <= needed + 0.0025
    body, closing = gripper_regions(points_in_grasp_frames(poses[1:], pts), g, g.max_width, margin=0.003)
    assert not body.any() and closing.sum() >= 5
    wide = np.c_[xs.ravel() * 3, ys.ravel(), zs.ravel()] @ R.T + base[:3, 3]   # 12 cm across
    same, state = clear_of_points(base[None], wide, g, 0.003)
    assert state.tolist() == [STUCK] and np.allclose(same[0], base)
    assert clear_of_points(base[None], np.zeros((0, 3)), g, 0.003)[1].tolist() == [STUCK]   # nothing to close on
    assert clear_of_points(np.zeros((0, 4, 4)), pts, g, 0.003)[1].shape == (0,)


def test_centred_between_fingers_moves_a_thin_wall_to_the_middle_where_the_fingers_stay_clear():
    """A 4 mm wall 2.5 cm off the middle of the open fingers: the grasp moves along its
    closing axis only, until the wall is centred. Where a second wall 1.5 cm beyond the +x
    finger would then be in that finger, it stays; so does one with nothing between its
    fingers, and one holding 3 cm of the object (its far side a guess in a single view)."""
    g = load_gripper("franka_hand")
    ys, zs = np.meshgrid(np.linspace(-0.005, 0.005, 5), np.linspace(g.pad_z[0], g.finger_tip_z - 0.002, 9),
                         indexing="ij")
    wall = lambda x: np.c_[np.full(ys.size, x), ys.ravel(), zs.ravel()]
    thin = np.r_[wall(0.023), wall(0.027)]                           # in the grasp's frame, centre x = 2.5 cm
    R = Rotation.from_euler("xyz", [0.3, -0.2, 1.0]).as_matrix()
    base = make_pose(R, [0.1, 0.2, 0.3])
    world = lambda local: local @ R.T + base[:3, 3]
    poses, moved = centred_between_fingers(base[None], world(thin), g)
    assert moved.tolist() == [True] and np.allclose(poses[0, :3, :3], R)
    assert np.allclose((invert(base) @ poses[0])[:3, 3], [0.025, 0, 0], atol=1e-9)
    _, closing = gripper_regions(points_in_grasp_frames(poses, world(thin)), g, g.max_width)
    assert closing.all()                                             # the whole wall still between the fingers
    blocked = np.r_[thin, wall(g.max_width / 2 + g.finger_thickness + 0.015)]   # clear now, in the finger once moved
    same, moved = centred_between_fingers(base[None], world(blocked), g)
    assert moved.tolist() == [False] and np.allclose(same[0], base)
    assert centred_between_fingers(base[None], np.zeros((0, 3)), g)[1].tolist() == [False]
    assert centred_between_fingers(base[None], world(np.r_[wall(-0.005), wall(0.025)]), g)[1].tolist() == [False]


def test_pads_overlap_needs_both_fingers_on_the_object():
    """A block filling the pads passes. Cut by a slope so that its +x side rises to the
    last 3 mm of that finger's pad (the finger meets only its top edge), it does not,
    though the -x finger is still fully covered."""
    g = load_gripper("franka_hand")
    pose = np.eye(4)[None]
    xs, ys, zs = np.meshgrid(np.linspace(-0.02, 0.02, 21), np.linspace(-0.01, 0.01, 9),
                             np.linspace(g.pad_z[0] - 0.01, g.finger_tip_z + 0.01, 25), indexing="ij")
    block = np.c_[xs.ravel(), ys.ravel(), zs.ravel()]

    def overlap(pts):
        local = points_in_grasp_frames(pose, pts)
        _, closing = gripper_regions(local, g, g.max_width)
        near_min, near_max = contact_patches(local, closing)
        return (pad_overlap(local, near_min, g)[0], pad_overlap(local, near_max, g)[0],
                pads_overlap(local, closing, g)[0])

    far = min(g.pad_z[1], g.finger_tip_z)  # the pad ends where the finger does
    pad = far - g.pad_z[0]
    lo, hi, ok = overlap(block)
    assert np.isclose(lo, pad) and np.isclose(hi, pad) and ok
    # cut the block by a plane: on the +x side only points within 3 mm of the fingertip remain
    top = far - 0.003
    cut = block[block[:, 2] >= g.pad_z[0] + (top - g.pad_z[0]) * (block[:, 0] + 0.02) / 0.04 - 1e-9]
    lo, hi, ok = overlap(cut)
    assert lo > 0.8 * pad and hi < 0.4 * pad and not ok  # 0.4: the default fraction


def test_mrp_round_trip_is_canonical_and_sign_invariant():
    from graspapp.geometry.mrp import matrix_from_mrp, mrp_from_matrix, mrp_from_quat, quat_from_mrp
    R = Rotation.random(500, random_state=3)
    p = mrp_from_matrix(R.as_matrix())
    assert (np.linalg.norm(p, axis=1) <= 1 + 1e-9).all()
    assert np.allclose(matrix_from_mrp(p), R.as_matrix(), atol=1e-9)
    q = R.as_quat()
    assert np.allclose(mrp_from_quat(q), mrp_from_quat(-q))            # q and -q: one MRP
    back = quat_from_mrp(p)
    assert np.allclose(np.abs(np.einsum("ij,ij->i", back, q)), 1.0)    # same rotation
    assert np.allclose(mrp_from_matrix(np.eye(3)), 0.0)
