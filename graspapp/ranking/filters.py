"""Grasp filters before planning: score threshold, gripper width, workspace, the support
under the object, cloud clearance; and the order the planner tries them in (level closing
axes first).

Everything is in the world (robot base) frame. Each filter's count is reported so an empty
result says why.

Example::

    kept, report = filter_grasps(grasps_world, cloud_world, gripper, threshold=0.3,
                                 max_reach=0.85, min_height=0.005)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspapp.geometry.gripper import grasp_centres, gripper_corners, gripper_regions, points_in_grasp_frames
from graspapp.robots import GripperSpec
from graspapp.types import GraspSet, PointCloud


@dataclass(frozen=True)
class FilterReport:
    total: int
    below_threshold: int
    too_wide: int
    outside_workspace: int
    from_below: int
    into_support: int
    in_collision_with_cloud: int
    kept: int


def filter_grasps(grasps: GraspSet, cloud: PointCloud, gripper: GripperSpec, *, threshold: float,
                  max_reach: float, min_height: float, max_approach_up: float = 0.2,
                  support: tuple[np.ndarray, np.ndarray, float] | None = None,
                  backoff: float = 0.0) -> tuple[GraspSet, FilterReport]:
    """Keep grasps with score >= threshold, width within the gripper, grasp centre within
    ``max_reach`` of the base and above ``min_height`` (m), approach not pointing upwards by
    more than ``max_approach_up`` (z component), the open gripper clear of the ``support``
    under the object (its (2,) xy lower and upper corners and its top z: no gripper corner
    over it below its top, after backing the grasp off by up to ``backoff`` m along its
    approach as the planner may), and no cloud point inside the open gripper or the volume
    it sweeps on its straight approach."""
    n = len(grasps)
    if n == 0:
        return grasps, FilterReport(0, 0, 0, 0, 0, 0, 0, 0)
    keep = np.ones(n, bool)
    above = grasps.scores >= threshold
    wide = grasps.widths > gripper.max_width
    c = grasp_centres(grasps.poses, gripper)
    outside = (np.linalg.norm(c, axis=1) > max_reach) | (c[:, 2] < min_height)
    below = grasps.poses[:, 2, 2] > max_approach_up
    into_support = np.zeros(n, bool)
    if support is not None:
        lo, hi, top = support
        corners = gripper_corners(grasps.poses, gripper)
        over = ((corners[..., :2] > lo) & (corners[..., :2] < hi)).all(-1)
        lift = backoff * np.clip(-grasps.poses[:, 2, 2], 0, 1)          # what backing off raises the gripper
        into_support = (over & (corners[..., 2] + lift[:, None] < top)).any(1)
    collide = np.zeros(n, bool)
    todo = np.flatnonzero(above & ~wide & ~outside & ~below & ~into_support)
    for chunk in np.array_split(todo, max(1, len(todo) // 128)):
        if len(chunk):
            body, _ = gripper_regions(points_in_grasp_frames(grasps.poses[chunk], cloud.points), gripper,
                                      gripper.max_width, swept=True)
            collide[chunk] = body.sum(1) > 0
    counts = []
    for m in (~above, wide, outside, below, into_support, collide):
        counts.append(int((keep & m).sum()))
        keep &= ~m
    return grasps.select(np.flatnonzero(keep)), FilterReport(n, *counts, int(keep.sum()))


def level_first(grasps: GraspSet, tiers) -> GraspSet:
    """The grasps in groups by how level their closing axis is (|z component|, world frame):
    within the first of the ascending ``tiers`` (a number or a sequence) first, then within
    the next, ..., then the rest; each group highest score first. On a support, a finger
    that meets the object first slides it along the support to the other finger when the
    closing axis is level; when it is tilted, it pushes the object into the support (or off
    it), and with the pads' friction the object jams (the fingers stall with one of them on
    the object). Tiers rather than one cut: the most level grasps first, without letting the
    best-scored steep ones jump the ones barely over the cut."""
    return grasps.select(np.lexsort((-grasps.scores, level_groups(grasps.poses, tiers))))


def level_groups(poses: np.ndarray, tiers) -> np.ndarray:
    """(N,) the group of each (N, 4, 4) world-frame grasp pose by ``level_first``'s
    ``tiers``: 0 within the first cut of level (|z component| of the closing axis), ...,
    len(tiers) beyond the last."""
    return np.searchsorted(np.atleast_1d(np.asarray(tiers, float)), np.abs(poses[:, 2, 0]))
