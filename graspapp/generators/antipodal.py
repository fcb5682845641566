"""The analytic baseline: antipodal contact pairs on the observed cloud.

Candidates come from sampled surface points p with normal n, in two families:
  - side grasps: closing axis x = -n (p is the near contact), approach swept about x;
  - face grasps: approach a = -n (towards the surface), closing axis swept about a.
For each candidate the contacts are the two ends, along x, of the cloud inside the finger
slab (the points the pads would face with the grasp centre level with p). On a single view
the far face is often hidden, so the far end is then the edge of the visible surface; for
side grasps the centre then shifts away from p by a fraction of the spare opening so the far
finger clears the unseen side. Each grasp is pushed as deep along its approach as the cloud
allows with the open fingers, palm and their swept approach clear of every point and the
object spanning both halves of the pads. The score rewards antipodal contact normals,
depth and an approach along the line of sight; the returned set is diversified (greedy
suppression of near-duplicate centres with similar approach).

Example::

    gen = AntipodalGenerator(load_gripper("franka_hand"))
    grasps = gen.generate(cloud_cam, 100, seed=0)
"""

from __future__ import annotations

import numpy as np

from graspapp.errors import InputError
from graspapp.generators.base import GraspGenerator, register_generator
from graspapp.geometry.gripper import contact_in_cone, gripper_regions, pads_covered, points_in_grasp_frames
from graspapp.robots import GripperSpec
from graspapp.types import GraspSet, Observation, PointCloud

CHUNK = 256  # candidates per vectorised block: (CHUNK, N, 3) floats


def _perpendicular_basis(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    helper = np.where(np.abs(axis[:, :1]) < 0.9, np.array([[1.0, 0, 0]]), np.array([[0, 1.0, 0]]))
    u = np.cross(axis, helper)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    return u, np.cross(axis, u)


def _chunks(idx: np.ndarray):
    return (c for c in np.array_split(idx, max(1, len(idx) // CHUNK)) if len(c))


@register_generator("antipodal")
class AntipodalGenerator(GraspGenerator):
    name = "antipodal"
    deterministic = True

    def __init__(self, gripper: GripperSpec, num_contacts: int = 120, num_rolls: int = 12,
                 depths: tuple[float, ...] = (0.0, 0.008, 0.016, 0.024), clearance: float = 0.002,
                 margin: float = 0.002, hidden_shift: float = 0.5):
        self.gripper = gripper
        self.num_contacts = num_contacts      # sampled surface points per family
        self.num_rolls = num_rolls            # swept angles per point
        self.depths = depths                  # m pushed along the approach beyond the contact level
        self.clearance = clearance            # m added to each side of the measured width
        self.margin = margin                  # m kept between the open gripper and any point
        self.hidden_shift = hidden_shift      # 0 = centre on the visible extent, 1 = half the spare opening

    def generate(self, cloud: PointCloud, num_grasps: int, *, seed: int,
                 observation: Observation | None = None) -> GraspSet:
        if cloud.normals is None:
            raise InputError("the antipodal generator needs a cloud with normals (perception estimates them)")
        g = self.gripper
        pts, nrm = cloud.points, cloud.normals
        rng = np.random.default_rng(seed)
        R = self.num_rolls
        theta = np.arange(R) * (2 * np.pi / R) + rng.uniform(0, 2 * np.pi / R)
        c, s_ = np.cos(theta)[None, :, None], np.sin(theta)[None, :, None]
        frames = []  # (anchor p, x, a, side-family flag) per candidate
        for side in (True, False):
            idx = rng.choice(len(pts), size=min(self.num_contacts, len(pts)), replace=False)
            p, n = pts[idx], nrm[idx]
            fixed = -n                                   # x for side grasps, a for face grasps
            u, v = _perpendicular_basis(fixed)
            swept = (c * u[:, None] + s_ * v[:, None]).reshape(-1, 3)
            fixed = np.repeat(fixed, R, axis=0)
            x, a = (fixed, swept) if side else (swept, fixed)
            frames.append((np.repeat(p, R, axis=0), x, a, np.full(len(x), side)))
        p, x, a, side = (np.concatenate(f) for f in zip(*frames))
        y = np.cross(a, x)
        if cloud.frame == "camera":  # approach from the sensor's side
            along_view = np.einsum("kj,kj->k", a, p / np.linalg.norm(p, axis=1, keepdims=True))
        else:
            along_view = np.ones(len(a))
        keep = along_view > 0.0

        # Contacts: the two ends along x of the cloud in the finger slab, centre level with p.
        z_lo, z_hi = g.finger_base_z - g.grasp_depth, g.finger_tip_z - g.grasp_depth
        s_min = np.full(len(a), np.inf)
        s_max = np.full(len(a), -np.inf)
        i_min = np.zeros(len(a), int)
        i_max = np.zeros(len(a), int)
        basis = np.stack([x, y, a], axis=2)                              # columns x, y, z
        for ch in _chunks(np.flatnonzero(keep)):
            local = np.matmul(pts[None] - p[ch, None], basis[ch])           # (K, N, 3) about p
            s = local[..., 0]
            slab = ((np.abs(local[..., 1]) < g.finger_width / 2)
                    & (np.abs(local[..., 2] - (z_lo + z_hi) / 2) < (z_hi - z_lo) / 2))
            slab &= np.where(side[ch, None], s > -0.003, True)  # side grasps: p is the near contact
            lo, hi = np.where(slab, s, np.inf), np.where(slab, s, -np.inf)
            s_min[ch], i_min[ch] = lo.min(1), lo.argmin(1)
            s_max[ch], i_max[ch] = hi.max(1), hi.argmax(1)
        width = s_max - s_min + 2 * self.clearance
        keep &= np.isfinite(width) & (s_max - s_min > 0.004) & (width < g.max_width - 0.002)
        n_min = np.clip(-np.einsum("kj,kj->k", nrm[i_min], x), -1, 1)   # faces the -x finger
        n_max = np.clip(np.einsum("kj,kj->k", nrm[i_max], x), -1, 1)    # faces the +x finger
        antipodal = 0.5 * (n_min + n_max)
        keep &= contact_in_cone(n_min, g.pad_friction) & contact_in_cone(n_max, g.pad_friction)
        # Side grasps whose far face is hidden: shift the centre away from p so the far
        # finger clears the unseen side (the coupled fingers re-centre the object).
        spare = np.clip(np.nan_to_num(g.max_width - width), 0, None)
        shift = np.where(side & (n_max < 0.7), 0.5 * spare * self.hidden_shift, 0.0)
        with np.errstate(invalid="ignore"):  # inf - inf where no slab points (not kept)
            mid = np.nan_to_num(0.5 * (s_min + s_max) + shift, posinf=0.0, neginf=0.0)
        centre = p + x * mid[:, None]

        best_depth = np.full(len(a), np.nan)
        for d in self.depths:                                            # deepest clear one wins
            for ch in _chunks(np.flatnonzero(keep)):
                T = np.zeros((len(ch), 4, 4))
                T[:, :3, :3] = basis[ch]
                T[:, :3, 3] = centre[ch] + a[ch] * (d - g.grasp_depth)
                T[:, 3, 3] = 1
                local = points_in_grasp_frames(T, pts)
                body, closing = gripper_regions(local, g, g.max_width, margin=self.margin, swept=True)
                free = (body.sum(axis=1) == 0) & pads_covered(local, closing, g)
                best_depth[ch[free]] = d
        sel = np.flatnonzero(np.isfinite(best_depth))
        if len(sel) == 0:
            return GraspSet.empty(cloud.frame, g.name)
        score = (0.45 * (0.5 + 0.5 * antipodal[sel]) + 0.3 * best_depth[sel] / max(self.depths)
                 + 0.25 * np.clip(along_view[sel], 0, 1))
        T = np.zeros((len(sel), 4, 4))
        T[:, :3, :3] = basis[sel]
        T[:, :3, 3] = centre[sel] + a[sel] * (best_depth[sel] - g.grasp_depth)[:, None]
        T[:, 3, 3] = 1
        pick = _diverse(T, score, num_grasps, g.grasp_depth)
        return GraspSet(T[pick], width[sel][pick], score[pick], cloud.frame, g.name)


def _diverse(T: np.ndarray, score: np.ndarray, k: int, depth: float, dist: float = 0.012,
             angle_deg: float = 30.0) -> np.ndarray:
    """Greedy non-maximum suppression: best first, skipping grasps whose centre is within
    ``dist`` of, and whose approach is within ``angle_deg`` of, an accepted one; fills up
    with the best skipped ones if fewer than ``k`` remain."""
    order = np.argsort(-score, kind="stable")
    centre = T[:, :3, 3] + T[:, :3, 2] * depth
    approach = T[:, :3, 2]
    cos_max = np.cos(np.radians(angle_deg))
    kept: list[int] = []
    skipped: list[int] = []
    for i in order:
        if len(kept) == k:
            break
        if kept:
            near = np.linalg.norm(centre[kept] - centre[i], axis=1) < dist
            similar = approach[kept] @ approach[i] > cos_max
            if (near & similar).any():
                skipped.append(i)
                continue
        kept.append(i)
    return np.array(kept + skipped[: k - len(kept)], dtype=int)
