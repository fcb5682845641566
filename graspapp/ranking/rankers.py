"""Rankers: ``score(cloud, grasps, hidden=None) -> GraspSet`` with new scores in [0, 1]
(cloud and grasps in the same frame). ``hidden``: (M, 3) points, same frame, where the
object is assumed to be though unseen (``perception.cloud.support_columns``), for the
rankers that check the gripper's volume. Chosen by name like generators.

- ``analytic``: geometry of the cloud between the finger pads: the fingers and palm (and
  the volume they sweep on the approach) must be clear of points, seen or ``hidden``, the
  object must span both halves of the pads, each contact's surface must face its finger
  within the pads' friction cone or be seen edge-on (``friction_cone``, on by default; on
  a part at most ``thin_back_face`` m thick seen from one side, a far contact that shows
  the seen face from behind is taken as the hidden back face, parallel to it),
  each finger's pad must overlap its contact over ``pad_overlap`` of the pad's length, the
  open fingers must clear the object (seen or hidden) by ``min_spare`` in all (a grasp at
  the full stroke jams the object between the fingers or lands a finger on its unseen
  side); surfaces facing the fingers (antipodal) and grasps near the cloud's centroid
  (less torque on lift) score higher. Needs normals.
- ``generator``: keep the generator's own scores (for backends that score themselves).

Example::

    ranked = make_ranker("analytic", gripper=g).score(cloud, grasps).sorted()
"""

from __future__ import annotations

from abc import ABC, abstractmethod
import numpy as np

from graspapp.errors import InputError
from graspapp.geometry.gripper import (PAD_OVERLAP, closing_extent, contact_in_cone, contact_patches, grasp_centres,
                                       gripper_regions, pads_covered, pads_overlap, points_in_grasp_frames)
from graspapp.registry import Registry
from graspapp.robots import GripperSpec
from graspapp.types import GraspSet, PointCloud

REGISTRY: Registry["GraspRanker"] = Registry("ranker", builtins=("graspapp.ranking.classifier",))


class GraspRanker(ABC):
    name = "?"
    default_threshold = 0.0  # scores below are dropped unless ranking.threshold says otherwise

    @abstractmethod
    def score(self, cloud: PointCloud, grasps: GraspSet, hidden: np.ndarray | None = None) -> GraspSet: ...


register_ranker = REGISTRY.register
list_rankers = REGISTRY.names


def make_ranker(name: str, gripper: GripperSpec, **options) -> GraspRanker:
    return REGISTRY.make(name, gripper=gripper, **options)


def default_threshold(name: str) -> float:
    """The threshold ranker ``name`` is meant to be used with (its scores' scale)."""
    return REGISTRY._factory(name).default_threshold


@register_ranker("analytic")
class AnalyticRanker(GraspRanker):
    name = "analytic"
    default_threshold = 0.3

    def __init__(self, gripper: GripperSpec, fill_points: int = 30, contact_band: float = 0.005,
                 friction_cone: bool = True, pad_overlap: float = PAD_OVERLAP, min_spare: float = 0.006,
                 thin_back_face: float = 0.02):
        self.gripper, self.fill_points, self.contact_band = gripper, fill_points, contact_band
        self.thin_back_face = thin_back_face  # m: seen span under which a far contact facing away is the back face (0: off)
        self.friction_cone, self.pad_overlap = friction_cone, pad_overlap
        self.min_spare = min_spare  # m: the antipodal generator's own rule (2 mm each side, 2 mm under the stroke)

    def score(self, cloud: PointCloud, grasps: GraspSet, hidden: np.ndarray | None = None) -> GraspSet:
        if cloud.frame != grasps.frame:
            raise InputError(f"cloud frame '{cloud.frame}' and grasp frame '{grasps.frame}' differ")
        if cloud.normals is None:
            raise InputError("the analytic ranker needs a cloud with normals")
        if len(grasps) == 0:
            return grasps
        g = self.gripper
        scores = np.zeros(len(grasps))
        centroid = cloud.centroid
        radius = max(float(np.linalg.norm(cloud.points - centroid, axis=1).max()), 1e-3)
        tcp = grasp_centres(grasps.poses, g)
        seen = len(cloud)
        points = cloud.points if hidden is None else np.r_[cloud.points, np.asarray(hidden, float).reshape(-1, 3)]
        for chunk in np.array_split(np.arange(len(grasps)), max(1, len(grasps) // 128)):
            every = points_in_grasp_frames(grasps.poses[chunk], points)     # seen, then hidden points
            body, closing_every = gripper_regions(every, g, g.max_width, swept=True)
            local, closing = every[:, :seen], closing_every[:, :seen]
            n_local = np.matmul(cloud.normals[None], grasps.poses[chunk, :3, :3])
            nx = n_local[..., 0]
            near_min, near_max = contact_patches(local, closing, self.contact_band)
            n_near_min, n_near_max = np.maximum(near_min.sum(1), 1), np.maximum(near_max.sum(1), 1)
            # Surface facing the finger: its normal inside the friction cone about -x / +x.
            face_min = np.where(near_min, np.clip(-nx, 0, 1), 0).sum(1) / n_near_min
            face_max = np.where(near_max, np.clip(nx, 0, 1), 0).sum(1) / n_near_max
            facing_min = -np.where(near_min, nx, 0).sum(1) / n_near_min     # each contact's mean normal
            facing_max = np.where(near_max, nx, 0).sum(1) / n_near_max
            if self.thin_back_face:
                # A thin part seen from one side (a bowl's or a mug's wall, a rim, a blade):
                # both contacts show its one seen face, and the far finger meets its hidden
                # back face, parallel to the seen one. Take that as the far contact.
                cos = np.cos(np.arctan(g.pad_friction))
                lo, hi = closing_extent(local, closing)
                thin = hi - lo <= self.thin_back_face
                back_max = thin & (facing_min >= cos) & (facing_max <= -cos)
                back_min = thin & (facing_max >= cos) & (facing_min <= -cos)
                facing_max, face_max = np.where(back_max, -facing_max, facing_max), np.where(back_max, face_min, face_max)
                facing_min, face_min = np.where(back_min, -facing_min, facing_min), np.where(back_min, face_max, face_min)
            antipodal = np.maximum(face_min, face_max) * 0.6 + np.minimum(face_min, face_max) * 0.4
            fill = np.clip(closing.sum(1) / self.fill_points, 0, 1)
            xmin, xmax = closing_extent(every, closing_every)
            mid = (np.where(np.isfinite(xmin), xmin, 0) + np.where(np.isfinite(xmax), xmax, 0)) / 2
            centred = 1 - np.clip(np.abs(mid) / (g.max_width / 2), 0, 1)
            # Near the centroid (a proxy for the centre of mass): less torque on the pads.
            near = 1 - np.clip(np.linalg.norm(tcp[chunk] - centroid, axis=1) / radius, 0, 1)
            usable = (body.sum(1) == 0) & pads_covered(local, closing, g)
            if self.friction_cone:  # each contact's mean normal, as the antipodal generator tests its own
                usable &= contact_in_cone(facing_min, g.pad_friction) & contact_in_cone(facing_max, g.pad_friction)
            usable &= pads_overlap(every, closing_every, g, self.pad_overlap, self.contact_band)
            usable &= g.max_width - (xmax - xmin) >= self.min_spare
            scores[chunk] = np.where(usable, 0.45 * antipodal + 0.2 * fill + 0.15 * centred + 0.2 * near, 0.0)
        return grasps.with_scores(scores)


@register_ranker("generator")
class GeneratorScoreRanker(GraspRanker):
    name = "generator"

    def __init__(self, gripper: GripperSpec):
        self.gripper = gripper

    def score(self, cloud: PointCloud, grasps: GraspSet, hidden: np.ndarray | None = None) -> GraspSet:
        return grasps

