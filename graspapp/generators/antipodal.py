"""The analytic baseline: antipodal contact pairs on the observed cloud.

For a sampled surface point p1 with normal n1 the closing axis is x = -n1 (into the
object). The second contact p2 is the farthest cloud point along x inside the finger
column through p1; on a single view the true far surface is often hidden, so p2 is then the
far edge of the visible surface (the object's extent along x). The grasp centre is midway,
the width is |p2 - p1|, the approach axis is swept about x (from the sensor's side), and the
grasp is pushed as deep along the approach as the cloud allows without the fingers or
palm touching any point. The score rewards antipodality (n2 against n1), depth and an
approach along the line of sight.

Example::

    gen = AntipodalGenerator(load_gripper("franka_hand"))
    grasps = gen.generate(cloud_cam, 100, seed=0)
"""

from __future__ import annotations

import numpy as np

from graspapp.errors import InputError
from graspapp.generators.base import GraspGenerator, register_generator
from graspapp.geometry.gripper import gripper_regions, pads_covered, points_in_grasp_frames
from graspapp.robots import GripperSpec
from graspapp.types import GraspSet, Observation, PointCloud


class AntipodalGenerator(GraspGenerator):
    name = "antipodal"
    deterministic = True

    def __init__(self, gripper: GripperSpec, num_contacts: int = 160, num_rolls: int = 12,
                 depths: tuple[float, ...] = (0.0, 0.008, 0.016, 0.024), clearance: float = 0.004,
                 margin: float = 0.003, hidden_shift: float = 0.5):
        self.gripper = gripper
        self.num_contacts = num_contacts
        self.num_rolls = num_rolls
        self.depths = depths
        self.clearance = clearance
        self.margin = margin  # m of clearance kept between the open gripper and any point
        self.hidden_shift = hidden_shift  # 0 = centre on the visible extent, 1 = half the spare opening

    def generate(self, cloud: PointCloud, num_grasps: int, *, seed: int,
                 observation: Observation | None = None) -> GraspSet:
        if cloud.normals is None:
            raise InputError("the antipodal generator needs a cloud with normals (perception estimates them)")
        g = self.gripper
        pts, nrm = cloud.points, cloud.normals
        rng = np.random.default_rng(seed)
        idx = rng.choice(len(pts), size=min(self.num_contacts, len(pts)), replace=False)
        p1, x = pts[idx], -nrm[idx]
        # Approach directions: rolls about the closing axis x.
        helper = np.where(np.abs(x[:, :1]) < 0.9, np.array([[1.0, 0, 0]]), np.array([[0, 1.0, 0]]))
        u = np.cross(x, helper)
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        v = np.cross(x, u)
        theta = np.arange(self.num_rolls) * (2 * np.pi / self.num_rolls) + rng.uniform(0, 2 * np.pi / self.num_rolls)
        K, R = len(p1), self.num_rolls
        a = (np.cos(theta)[None, :, None] * u[:, None, :] + np.sin(theta)[None, :, None] * v[:, None, :]).reshape(-1, 3)
        contact = np.repeat(np.arange(K), R)
        xx, pp = x[contact], p1[contact]
        y = np.cross(a, xx)
        if cloud.frame == "camera":  # approach from the sensor's side
            along_view = np.einsum("kj,kj->k", a, pp / np.linalg.norm(pp, axis=1, keepdims=True))
        else:
            along_view = np.ones(len(a))
        keep = along_view > 0.0
        # Second contact: the far end, along x, of the cloud the fingers would face with
        # the grasp centre level with p1 (finger z range about the grasp centre).
        z_lo, z_hi = g.finger_base_z - g.grasp_depth, g.finger_tip_z - g.grasp_depth
        s_far = np.full(len(a), -np.inf)
        far_idx = np.zeros(len(a), int)
        for chunk in np.array_split(np.flatnonzero(keep), max(1, keep.sum() // 256)):
            if len(chunk) == 0:
                continue
            rel = pts[None] - pp[chunk, None]
            s = np.einsum("knj,kj->kn", rel, xx[chunk])
            in_slab = ((np.abs(np.einsum("knj,kj->kn", rel, y[chunk])) < g.finger_width / 2)
                       & (np.abs(np.einsum("knj,kj->kn", rel, a[chunk]) - (z_lo + z_hi) / 2) < (z_hi - z_lo) / 2)
                       & (s > -0.003))
            masked = np.where(in_slab, s, -np.inf)
            s_far[chunk], far_idx[chunk] = masked.max(axis=1), masked.argmax(axis=1)
        width = s_far + 2 * self.clearance
        keep &= np.isfinite(s_far) & (s_far > 0.004) & (width < g.max_width - 0.004)  # object must end in the hand
        antipodal = np.clip(np.einsum("kj,kj->k", nrm[far_idx], xx), -1, 1)  # n2 . x: 1 = opposed faces
        # Where the far face is hidden (n2 not opposed), the object likely extends past the
        # visible s_far: shift the centre away from p1 by half the spare opening, so the far
        # finger clears the unseen side (the coupled fingers re-centre the object on closing).
        spare = np.clip(np.nan_to_num(g.max_width - 2 * self.clearance - s_far), 0, None)
        shift = np.where(antipodal > 0.7, 0.0, 0.5 * spare) * self.hidden_shift
        cc = pp + xx * (s_far / 2 + shift)[:, None]
        Rm = np.stack([xx, y, a], axis=2)                           # columns x, y, z
        best_depth = np.full(len(a), np.nan)
        for d in self.depths:                                       # deepest collision-free wins
            cand = np.flatnonzero(keep)
            for chunk in np.array_split(cand, max(1, len(cand) // 256)):
                if len(chunk) == 0:
                    continue
                T = np.zeros((len(chunk), 4, 4))
                T[:, :3, :3] = Rm[chunk]
                T[:, :3, 3] = cc[chunk] + a[chunk] * (d - g.grasp_depth)
                T[:, 3, 3] = 1
                local = points_in_grasp_frames(T, pts)
                body, closing = gripper_regions(local, g, g.max_width, margin=self.margin, swept=True)
                free = (body.sum(axis=1) == 0) & pads_covered(local, closing, g)
                best_depth[chunk[free]] = d
        valid = np.isfinite(best_depth)
        if not valid.any():
            return GraspSet.empty(cloud.frame, g.name)
        sel = np.flatnonzero(valid)
        score = (0.45 * (0.5 + 0.5 * antipodal[sel]) + 0.3 * best_depth[sel] / max(self.depths)
                 + 0.25 * np.clip(along_view[sel], 0, 1))
        contact = contact[sel]
        T = np.zeros((len(sel), 4, 4))
        T[:, :3, :3] = Rm[sel]
        T[:, :3, 3] = cc[sel] + a[sel] * (best_depth[sel] - g.grasp_depth)[:, None]
        T[:, 3, 3] = 1
        # Best first: one grasp per contact point, then the remaining rolls.
        order = np.argsort(-score, kind="stable")
        first = order[np.unique(contact[order], return_index=True)[1]]
        rest = np.setdiff1d(order, first, assume_unique=True)
        pick = np.concatenate([first[np.argsort(-score[first], kind="stable")],
                               rest[np.argsort(-score[rest], kind="stable")]])[:num_grasps]
        return GraspSet(T[pick], width[sel][pick], score[pick], cloud.frame, g.name)


@register_generator("antipodal")
def _factory(gripper: GripperSpec, **options) -> AntipodalGenerator:
    return AntipodalGenerator(gripper, **options)
