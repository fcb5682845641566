"""Rankers: ``score(cloud, grasps) -> GraspSet`` with new scores in [0, 1] (cloud and
grasps in the same frame). Chosen by name like generators.

- ``analytic``: geometry of the cloud between the fingers: the fingers and palm must be
  clear of points, points must fill the closing region, and the surfaces at the two
  contacts should face the fingers (antipodal). Needs normals.
- ``generator``: keep the generator's own scores (for backends that score themselves).

Example::

    ranked = make_ranker("analytic", gripper=g).score(cloud, grasps).sorted()
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable

import numpy as np

from graspapp.errors import InputError, UnknownNameError
from graspapp.geometry.gripper import gripper_regions, points_in_grasp_frames
from graspapp.robots import GripperSpec
from graspapp.types import GraspSet, PointCloud

_REGISTRY: dict[str, Callable[..., "GraspRanker"]] = {}


class GraspRanker(ABC):
    name = "?"

    @abstractmethod
    def score(self, cloud: PointCloud, grasps: GraspSet) -> GraspSet: ...


def register_ranker(name: str):
    def deco(factory):
        _REGISTRY[name] = factory
        return factory
    return deco


def list_rankers() -> list[str]:
    return sorted(_REGISTRY)


def make_ranker(name: str, gripper: GripperSpec, **options) -> GraspRanker:
    if name not in _REGISTRY:
        raise UnknownNameError("ranker", name, list_rankers())
    return _REGISTRY[name](gripper=gripper, **options)


class AnalyticRanker(GraspRanker):
    name = "analytic"

    def __init__(self, gripper: GripperSpec, fill_points: int = 40, contact_band: float = 0.006):
        self.gripper, self.fill_points, self.contact_band = gripper, fill_points, contact_band

    def score(self, cloud: PointCloud, grasps: GraspSet) -> GraspSet:
        if cloud.frame != grasps.frame:
            raise InputError(f"cloud frame '{cloud.frame}' and grasp frame '{grasps.frame}' differ")
        if cloud.normals is None:
            raise InputError("the analytic ranker needs a cloud with normals")
        if len(grasps) == 0:
            return grasps
        scores = np.zeros(len(grasps))
        for chunk in np.array_split(np.arange(len(grasps)), max(1, len(grasps) // 128)):
            local = points_in_grasp_frames(grasps.poses[chunk], cloud.points)
            body, closing = gripper_regions(local, self.gripper, self.gripper.max_width)
            n_local = np.einsum("gji,nj->gni", grasps.poses[chunk, :3, :3], cloud.normals)
            x = local[..., 0]
            fill = np.clip(closing.sum(1) / self.fill_points, 0, 1)
            # Contact faces: points of the closing region near its extremes along x.
            xmin = np.where(closing, x, np.inf).min(1, keepdims=True)
            xmax = np.where(closing, x, -np.inf).max(1, keepdims=True)
            near_min = closing & (x < xmin + self.contact_band)
            near_max = closing & (x > xmax - self.contact_band)
            nx = n_local[..., 0]
            face_min = np.where(near_min, np.clip(-nx, 0, 1), 0).sum(1) / np.maximum(near_min.sum(1), 1)
            face_max = np.where(near_max, np.clip(nx, 0, 1), 0).sum(1) / np.maximum(near_max.sum(1), 1)
            antipodal = np.maximum(face_min, face_max) * 0.6 + np.minimum(face_min, face_max) * 0.4
            centred = 1 - np.clip(np.abs((np.nan_to_num(xmin[:, 0]) + np.nan_to_num(xmax[:, 0])) / 2)
                                  / (self.gripper.max_width / 2), 0, 1)
            clear = body.sum(1) == 0
            scores[chunk] = np.where(clear & (closing.sum(1) > 0), 0.5 * antipodal + 0.3 * fill + 0.2 * centred, 0.0)
        return grasps.with_scores(scores)


class GeneratorScoreRanker(GraspRanker):
    name = "generator"

    def __init__(self, gripper: GripperSpec):
        self.gripper = gripper

    def score(self, cloud: PointCloud, grasps: GraspSet) -> GraspSet:
        return grasps


register_ranker("analytic")(lambda gripper, **o: AnalyticRanker(gripper, **o))
register_ranker("generator")(lambda gripper, **o: GeneratorScoreRanker(gripper, **o))
