"""A mask for a real camera, which has no ground-truth segmentation: the object on the
surface it rests on, by plane removal and Euclidean clustering (open3d).

1. Back-project every depth pixel to the world frame (the robot base: T_world_cam from
   the arm's pose and the hand-eye transform).
2. Keep the workspace: points within ``radius`` of the workspace centre (the support's
   top centre, from the robot file) horizontally and up to ``height`` above it.
3. Fit the resting surface with RANSAC among the points near the expected surface height,
   and drop it and everything below it (``above`` m over the plane).
4. Cluster what is left (DBSCAN, ``eps``); the object is the cluster containing the given
   pixel, else the cluster nearest the workspace centre.

Example::

    mask = tabletop_mask(depth, K, T_world_cam, centre=np.array([0.5, 0.0, 0.08]))
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d

from graspapp.errors import InputError
from graspapp.perception.cloud import backproject, check_depth_units


@dataclass(frozen=True)
class SegmentConfig:
    radius: float = 0.3         # m, horizontal reach of the workspace around its centre
    height: float = 0.4         # m above the surface
    surface_band: float = 0.03  # m, where the resting surface is searched around the expected height
    above: float = 0.006        # m over the fitted plane still counted as the surface (noise)
    eps: float = 0.012          # m, DBSCAN neighbourhood
    min_points: int = 30        # per cluster
    voxel: float = 0.003        # m, downsampling before clustering


def tabletop_mask(depth: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray, centre: np.ndarray,
                  pixel: tuple[int, int] | None = None, cfg: SegmentConfig = SegmentConfig()) -> np.ndarray:
    """(H, W) bool mask of the object at the workspace ``centre`` (world, metres: the centre
    of the surface it rests on) or at ``pixel`` (row, col)."""
    depth = np.where(np.isfinite(depth), depth, 0.0)
    check_depth_units(depth)
    pix = np.argwhere(depth > 0.05)
    if len(pix) < cfg.min_points:
        raise InputError("the depth image has almost no readings; check the camera")
    pts = backproject(depth, pix, K) @ T_world_cam[:3, :3].T + T_world_cam[:3, 3]
    rel = pts - centre
    keep = (np.linalg.norm(rel[:, :2], axis=1) < cfg.radius) & (rel[:, 2] > -cfg.surface_band) & \
           (rel[:, 2] < cfg.height)
    pix, pts, rel = pix[keep], pts[keep], rel[keep]
    near = np.abs(rel[:, 2]) < cfg.surface_band
    if near.sum() < 3 * cfg.min_points:
        raise InputError(f"no surface near {np.round(centre, 3).tolist()} m in view; check the camera pose "
                         "(hand-eye calibration) and the robot file's support position")
    surf = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts[near]))
    (a, b, c, d), _ = surf.segment_plane(distance_threshold=0.004, ransac_n=3, num_iterations=200,
                                          probability=0.9999)
    n = np.array([a, b, c])
    if n[2] < 0:
        n, d = -n, -d
    if n[2] < np.cos(np.radians(20)):
        raise InputError(f"the resting surface found is tilted {np.degrees(np.arccos(n[2])):.0f} deg from "
                         "horizontal; check the camera pose (hand-eye calibration)")
    up = pts @ n + d
    obj = up > cfg.above
    if obj.sum() < cfg.min_points:
        raise InputError("nothing stands on the surface at the workspace centre")
    pix, pts = pix[obj], pts[obj]
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    down, _, members = cloud.voxel_down_sample_and_trace(cfg.voxel, pts.min(0) - 1, pts.max(0) + 1)
    labels = np.asarray(down.cluster_dbscan(cfg.eps, cfg.min_points // 4 + 1))
    point_label = np.full(len(pts), -1)
    for k, idx in enumerate(members):
        point_label[np.asarray(idx)] = labels[k]
    ids = [k for k in np.unique(point_label) if k >= 0 and (point_label == k).sum() >= cfg.min_points]
    if not ids:
        raise InputError("no object cluster on the surface (too few points); move the camera closer")
    if pixel is not None:
        hit = point_label[(pix[:, 0] == pixel[0]) & (pix[:, 1] == pixel[1])]
        if not len(hit) or hit[0] < 0:
            raise InputError(f"pixel {pixel} is on no object above the surface")
        chosen = int(hit[0])
    else:
        dist = [np.linalg.norm(pts[point_label == k][:, :2].mean(0) - centre[:2]) for k in ids]
        chosen = ids[int(np.argmin(dist))]
    mask = np.zeros(depth.shape, bool)
    sel = pix[point_label == chosen]
    mask[sel[:, 0], sel[:, 1]] = True
    return mask


def iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.logical_or(a, b).sum()
    return float(np.logical_and(a, b).sum() / union) if union else 1.0
