"""The one gripper convention of graspapp, converters to others, and the gripper's volume.

Convention (ACRONYM, also Contact-GraspNet and GraspGen): a grasp pose T_frame_grasp
locates the gripper *base*; +z is the approach direction, +x the closing direction (the
line between the finger pads), y = z cross x. The grasp centre, midway between the pads,
is at z = ``GripperSpec.grasp_depth`` (0.1034 m for the Franka hand). A parallel gripper is
symmetric under a rotation of pi about z, so ``T`` and ``T @ Rz(pi)`` are the same grasp.

Other conventions:
  - ``franka_hand_link``: the Franka URDF ``panda_hand`` / ``fr3_hand`` link; its fingers
    move along its y axis: T_hand = T_grasp @ Rz(-pi/2).
  - ``tcp``: the grasp-centre frame (same axes, origin at the grasp centre), as most
    robot controllers take it.

Example::

    T_hand = from_convention(poses, "acronym", "franka_hand_link", gripper)
    centres = grasp_centres(poses, gripper)   # (N, 3)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspapp.errors import UnknownNameError
from graspapp.geometry.se3 import make_pose, rot_z


@dataclass(frozen=True)
class GripperSpec:
    """A parallel-jaw gripper in the graspapp (ACRONYM) frame: origin at the gripper base,
    +z approach, +x closing; all lengths in metres along that frame."""

    name: str
    max_width: float
    grasp_depth: float
    finger_base_z: float
    finger_tip_z: float
    pad_z: tuple[float, float]
    finger_thickness: float
    finger_width: float
    palm_size: tuple[float, float, float]
    grasp_force: float
    pad_friction: float
    max_force: float = 70.0   # N: the most a grasp command may ask for (the hand's continuous rating)

    @property
    def pad_length(self) -> float:
        """m along z over which a pad can touch the object: to where the pad or the finger ends."""
        return min(self.pad_z[1], self.finger_tip_z) - self.pad_z[0]


CONVENTIONS = ("acronym", "contact_graspnet", "franka_hand_link", "tcp")


def _T_grasp_conv(name: str, gripper: GripperSpec) -> np.ndarray:
    """T_grasp_conv: the other convention's frame expressed in the graspapp frame."""
    if name in ("acronym", "contact_graspnet"):
        return np.eye(4)
    if name == "franka_hand_link":
        return make_pose(rot_z(-np.pi / 2))
    if name == "tcp":
        return make_pose(t=[0.0, 0.0, gripper.grasp_depth])
    raise UnknownNameError("grasp convention", name, list(CONVENTIONS))


def from_convention(poses: np.ndarray, src: str, dst: str, gripper: GripperSpec) -> np.ndarray:
    """Re-express (N, 4, 4) grasp poses given in convention ``src`` in convention ``dst``."""
    T = np.linalg.inv(_T_grasp_conv(src, gripper)) @ _T_grasp_conv(dst, gripper)
    return np.asarray(poses) @ T


def change_gripper(poses: np.ndarray, src: GripperSpec, dst: GripperSpec) -> np.ndarray:
    """Poses for gripper ``src`` -> the same grasp centres and axes for gripper ``dst``."""
    return np.asarray(poses) @ make_pose(t=[0.0, 0.0, src.grasp_depth - dst.grasp_depth])


def grasp_centres(poses: np.ndarray, gripper: GripperSpec) -> np.ndarray:
    """(N, 3) grasp centres of (N, 4, 4) poses, in the poses' frame."""
    return poses[:, :3, 3] + poses[:, :3, 2] * gripper.grasp_depth


def gripper_corners(poses: np.ndarray, gripper: GripperSpec) -> np.ndarray:
    """(N, K, 3) the corners of the finger boxes (fully open) and of the palm box of each
    of the (N, 4, 4) grasps, in the poses' frame."""
    w = gripper.max_width
    t, fw = gripper.finger_thickness, gripper.finger_width / 2
    fingers = [[x, y, z] for x in (-w / 2 - t, -w / 2, w / 2, w / 2 + t) for y in (-fw, fw)
               for z in (gripper.finger_base_z, gripper.finger_tip_z)]
    px, py, pz = gripper.palm_size
    palm = [[x, y, z] for x in (-px / 2, px / 2) for y in (-py / 2, py / 2) for z in (0.0, pz)]
    corners = np.array(fingers + palm)                                 # (K, 3) in the grasp frame
    return np.matmul(corners[None], np.swapaxes(poses[:, :3, :3], 1, 2)) + poses[:, None, :3, 3]


def points_in_grasp_frames(poses: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(G, N, 3): the (N, 3) points in each of the (G, 4, 4) grasp frames."""
    R = poses[:, :3, :3]
    t = poses[:, :3, 3]
    # p_local = R^T (p - t), as one batched matmul: (N, 3) @ (G, 3, 3) -> (G, N, 3)
    return np.matmul(points[None, :, :], R) - np.matmul(t[:, None, :], R)


def gripper_regions(local: np.ndarray, gripper: GripperSpec, open_width: float | np.ndarray,
                    margin: float = 0.0, swept: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Masks (G, N) of points inside the gripper body (fingers at ``open_width`` + palm) and
    inside the closing region between the fingers, for points in grasp frames (G, N, 3).

    ``swept``: the body volume swept by a straight approach along +z from far back, i.e.
    the finger and palm columns extended towards -z without bound."""
    x, y, z = local[..., 0], local[..., 1], local[..., 2]
    half = np.broadcast_to(np.asarray(open_width, dtype=float), local.shape[:1])[:, None] / 2
    t, fw = gripper.finger_thickness, gripper.finger_width / 2 + margin
    below_tip = z < gripper.finger_tip_z + margin
    in_finger_z = (z > gripper.finger_base_z - margin) & below_tip
    ax = np.abs(x)
    fingers = (below_tip if swept else in_finger_z) & (np.abs(y) < fw) & (ax > half - margin) & (ax < half + t + margin)
    px, py, _ = (s / 2 for s in gripper.palm_size)
    palm = (ax < px + margin) & (np.abs(y) < py + margin) & (z < gripper.palm_size[2] + margin)
    if not swept:
        palm &= z > -margin
    closing = in_finger_z & (np.abs(y) < fw) & (ax <= half - margin)
    return fingers | palm, closing


def contact_in_cone(facing: np.ndarray, pad_friction: float, edge_on: float = 0.3) -> np.ndarray:
    """Whether contacts can hold, given ``facing``: each contact normal's component along
    the direction its finger pushes (1: square on). Inside the friction cone (half-angle
    atan(mu)), or the edge of a face seen edge-on (|facing| < ``edge_on``: the face the
    finger will meet is hidden). Oblique contacts, such as corner pinches with normals at
    ~45 deg, and surfaces facing away are not."""
    return (facing >= np.cos(np.arctan(pad_friction))) | (np.abs(facing) < edge_on)


def pads_covered(local: np.ndarray, closing: np.ndarray, gripper: GripperSpec, min_points: int = 5,
                 reach: float = 0.0) -> np.ndarray:
    """(G,) whether the object fills the finger pads: closing-region points at pad height in
    both halves of the pad across it (y), and with ``reach`` also along it (z), on both
    sides of the pad's middle or of the point ``reach`` m short of its end, whichever is
    nearer the end, for points in grasp frames (G, N, 3) and their closing-region mask
    (G, N). A grasp on an object's very end, corner or rim touches only a sliver of the pads
    and slips. ``reach`` needs the object's sides to be visible, so it suits checking a grasp
    that was moved (backed off), not a fresh one on a single view."""
    y, z = local[..., 1], local[..., 2]
    lo, hi = gripper.pad_z
    on_pad = closing & (z > lo) & (z < hi)
    q = gripper.finger_width / 4
    ok = (on_pad.sum(1) >= min_points) & (on_pad & (y > q)).any(1) & (on_pad & (y < -q)).any(1)
    if reach:
        split = max((lo + hi) / 2, hi - reach)
        ok &= (on_pad & (z < split)).any(1) & (on_pad & (z > split)).any(1)
    return ok


def closing_extent(local: np.ndarray, closing: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(G,) lowest and highest x (closing axis) of the points between the fingers; inf and
    -inf for a grasp with none."""
    x = local[..., 0]
    return np.where(closing, x, np.inf).min(1), np.where(closing, x, -np.inf).max(1)


def contact_patches(local: np.ndarray, closing: np.ndarray, band: float = 0.005) -> tuple[np.ndarray, np.ndarray]:
    """Masks (G, N) of the closing-region points within ``band`` of the object's extremes
    along the closing axis: where the -x and the +x finger will touch it."""
    x = local[..., 0]
    xmin, xmax = closing_extent(local, closing)
    return closing & (x < xmin[:, None] + band), closing & (x > xmax[:, None] - band)


def pad_overlap(local: np.ndarray, contact: np.ndarray, gripper: GripperSpec) -> np.ndarray:
    """(G,) how much of one finger's pad the object covers along the approach (m): from the
    shallowest point of that finger's contact patch (the (G, N) mask ``contact``, points in
    grasp frames (G, N, 3)) to the pad's far end; 0 where the patch is empty. A finger
    whose pad meets only the object's top edge with its very tip (a closing axis tilted
    up on that side, or a grasp backed off from the support) pushes the object aside
    instead of squeezing it."""
    lo = gripper.pad_z[0]
    hi = lo + gripper.pad_length
    shallowest = np.where(contact, local[..., 2], np.inf).min(1)
    return np.clip(hi - np.maximum(shallowest, lo), 0.0, hi - lo)


PAD_OVERLAP = 0.4   # share of each pad's length a grasp's contact must cover (``pads_overlap``)


def pads_overlap(local: np.ndarray, closing: np.ndarray, gripper: GripperSpec, fraction: float = PAD_OVERLAP,
                 band: float = 0.005) -> np.ndarray:
    """(G,) whether the object covers at least ``fraction`` of each finger's pad length
    (``pad_overlap`` of both contact patches)."""
    need = fraction * gripper.pad_length
    near_min, near_max = contact_patches(local, closing, band)
    return (pad_overlap(local, near_min, gripper) >= need) & (pad_overlap(local, near_max, gripper) >= need)


CLEAR, MOVED, STUCK = 0, 1, 2   # clear_of_points' states of a grasp


def clear_of_points(poses: np.ndarray, points: np.ndarray, gripper: GripperSpec, clearance: float,
                    max_shift: float = 0.015, max_back: float = 0.03, step: float = 0.0025,
                    min_points: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """Each of the (G, 4, 4) grasps moved to the smallest offset in its own frame, along the
    closing axis by up to +-``max_shift`` and back against the approach by up to ``max_back``
    (m, in ``step``s), at which the open gripper keeps ``clearance`` from every one of the
    (N, 3) ``points`` (same frame) and at least ``min_points`` of them lie between its
    fingers. A grasp that needs no move stays; one that no offset frees stays too.
    -> (poses, state (G,) int: ``CLEAR`` as given, ``MOVED`` or ``STUCK``).

    Every offset at once: a point blocks the offsets (dx, back) that put it in a finger or
    the palm (boxes in that plane, as the gripper's volume is boxes along x and z), and counts
    for those that put it between the fingers; the boxes of all points are summed on the
    grid of offsets (2-d prefix sums), the same tests as ``gripper_regions``."""
    xs = np.arange(-max_shift, max_shift + step / 2, step)
    bs = np.arange(0.0, max_back + step / 2, step)
    m, half, t = clearance, gripper.max_width / 2, gripper.finger_thickness
    fw = gripper.finger_width / 2 + m
    px, py = gripper.palm_size[0] / 2 + m, gripper.palm_size[1] / 2 + m
    local = points_in_grasp_frames(np.asarray(poses, float), np.asarray(points, float))
    G, nx, nb = len(local), len(xs), len(bs)
    lx, ay, lz = local[..., 0], np.abs(local[..., 1]), local[..., 2]
    near = (lz > -m - max_back) & (np.abs(lx) < max(half + t + m, px) + max_shift)
    gf, nf = np.nonzero(near & (ay < fw) & (lz < gripper.finger_tip_z + m))    # can meet a finger or lie between
    gp, np_ = np.nonzero(near & (ay < py) & (lz < gripper.palm_size[2] + m))  # can meet the palm
    uf, wf = (lx[gf, nf] - xs[0]) / step, -lz[gf, nf] / step    # the points' offsets in grid steps
    up, wp = (lx[gp, np_] - xs[0]) / step, -lz[gp, np_] / step

    def span(c, lo, hi, size):   # grid indices [i0, i1) of the offsets strictly inside c + (lo, hi) m
        return (np.clip(np.floor(c + lo / step) + 1, 0, size).astype(np.int64),
                np.clip(np.ceil(c + hi / step), 0, size).astype(np.int64))

    def boxes(gi, xr, br):   # prefix-sum corners (+-1) of each point's box of offsets (dx range, back range)
        (i0, i1), (j0, j1) = xr, br
        ok = (i0 < i1) & (j0 < j1)
        base, i0, i1, j0, j1 = gi[ok] * (nx + 1) * (nb + 1), i0[ok], i1[ok], j0[ok], j1[ok]
        idx = [base + i * (nb + 1) + j for i, j in ((i0, j0), (i1, j0), (i0, j1), (i1, j1))]
        return np.concatenate(idx), np.repeat([1.0, -1.0, -1.0, 1.0], ok.sum())

    def grid(parts):
        idx, w = (np.concatenate(p) for p in zip(*parts))
        c = np.bincount(idx, w, G * (nx + 1) * (nb + 1)).reshape(G, nx + 1, nb + 1)
        return c.cumsum(1).cumsum(2)[:, :nx, :nb]

    fz = span(wf, gripper.finger_base_z - m, gripper.finger_tip_z + m, nb)   # backs that put it at finger height
    blocked = grid([boxes(gf, span(uf, -half - t - m, -half + m, nx), fz),
                    boxes(gf, span(uf, half - m, half + t + m, nx), fz),
                    boxes(gp, span(up, -px, px, nx), span(wp, -m, gripper.palm_size[2] + m, nb))]) > 0.5
    between = grid([boxes(gf, span(uf, -half + m, half - m, nx), fz)])
    valid = (~blocked & (between > min_points - 0.5)).reshape(G, nx * nb)
    norm = np.hypot(xs[:, None], bs[None, :]).ravel()
    rank = np.empty(nx * nb)
    rank[np.argsort(norm, kind="stable")] = np.arange(nx * nb)              # the zero offset first
    best = np.argmin(np.where(valid, rank, np.inf), axis=1)
    state = np.where(valid[:, int(np.argmin(norm))], CLEAR, np.where(valid.any(1), MOVED, STUCK))
    out = np.array(poses, dtype=float, copy=True)
    for k in np.flatnonzero(state == MOVED):
        i, j = divmod(int(best[k]), nb)
        out[k] = out[k] @ make_pose(t=[xs[i], 0.0, -bs[j]])
    return out, state


def centred_between_fingers(poses: np.ndarray, points: np.ndarray, gripper: GripperSpec, max_span: float = 0.02,
                            margin: float = 0.002, max_shift: float = 0.03,
                            min_shift: float = 0.001) -> tuple[np.ndarray, np.ndarray]:
    """Each of the (G, 4, 4) grasps whose open fingers hold a thin part of the (N, 3)
    ``points`` (same frame) between them, at most ``max_span`` m along the closing axis,
    moved along that axis to centre the part, where the open gripper, swept along the
    approach, stays ``margin`` clear of every point; otherwise (or for a shift under
    ``min_shift`` or over ``max_shift``) it stays. A parallel gripper's fingers close
    together, so the first to meet an off-centre part pushes it: a mug's wall or handle, far
    from both fingers, is tipped or rolled away before the second arrives. A single view sees
    a thin part's thickness whole; a wider object's far side is a guess, and centring on the
    guess moves the grasp by its error. -> (poses, moved (G,) bool)."""
    poses, points = np.asarray(poses, float), np.asarray(points, float).reshape(-1, 3)
    if not len(poses) or not len(points):
        return poses.copy(), np.zeros(len(poses), bool)
    local = points_in_grasp_frames(poses, points)
    _, closing = gripper_regions(local, gripper, gripper.max_width)
    xmin, xmax = closing_extent(local, closing)
    thin = closing.any(1) & (xmax - xmin <= max_span)
    shift = np.zeros(len(poses))
    shift[thin] = (xmin[thin] + xmax[thin]) / 2      # grasps with nothing between: +-inf extents
    moved = thin & (np.abs(shift) >= min_shift) & (np.abs(shift) <= max_shift)
    if moved.any():
        shifted = local[moved].copy()
        shifted[..., 0] -= shift[moved, None]
        body, _ = gripper_regions(shifted, gripper, gripper.max_width, margin=margin, swept=True)
        moved[np.flatnonzero(moved)[body.any(1)]] = False
    out = poses.copy()
    out[moved, :3, 3] += out[moved, :3, 0] * shift[moved, None]     # along each grasp's own x
    return out, moved
