"""Masked metric depth + intrinsics + camera pose -> object point cloud.

Steps: erode the mask (depth edges mix object and background), drop pixels with no
reading (0 or NaN) or out of range, back-project with the intrinsics, remove statistical
outliers, voxel-downsample, estimate normals (oriented towards the camera), and
farthest-point-sample to the generator's input size. The cloud is returned in the camera
frame and the world frame; its centroid is the model's reference frame.

Example::

    result = observation_to_cloud(obs, PerceptionConfig(num_points=1024))
    result.cloud_cam.points  # (1024, 3) metres, camera frame
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import open3d as o3d

from graspapp.errors import ConfigError, InputError
from graspapp.types import Observation, PointCloud


MAX_MASK_SHARE = 0.9          # a mask over more of the image than this is not one object's
MAX_MASK_PIXELS = 4_000_000   # object pixels; beyond, the cloud is an input error, not a slow run


@dataclass(frozen=True)
class PerceptionConfig:
    num_points: int = 1024       # farthest-point sample size (the generator's input size)
    min_points: int = 64         # fewer object points than this is an error
    erode_px: int = 2            # mask erosion (pixels) against mixed depth at edges
    min_depth: float = 0.1       # m
    max_depth: float = 2.5       # m
    voxel_size: float = 0.002    # m
    outlier_neighbors: int = 20
    outlier_std: float = 2.0
    normal_radius: float = 0.012  # m

    def __post_init__(self):
        if not 32 <= self.num_points <= 100_000 or not 1 <= self.min_points <= self.num_points:
            raise ConfigError(f"perception.num_points must be 32-100000 and min_points 1..num_points, got "
                             f"{self.num_points} and {self.min_points}")
        if not 0 < self.min_depth < self.max_depth or not self.voxel_size > 0 or self.erode_px < 0:
            raise ConfigError("perception: need 0 < min_depth < max_depth, voxel_size > 0 and erode_px >= 0")


@dataclass(frozen=True)
class PerceptionResult:
    cloud_cam: PointCloud      # (N, 3) camera (OpenCV optical) frame, with normals
    cloud_world: PointCloud    # the same points in the world / robot base frame
    T_world_cam: np.ndarray
    mask_pixels: int           # pixels in the mask
    valid_pixels: int          # mask pixels with a usable depth reading after erosion


def check_depth_units(depth: np.ndarray) -> None:
    """Metres expected; a median above 20 means millimetres were passed."""
    vals = depth[np.isfinite(depth) & (depth > 0)]
    if vals.size and np.median(vals) > 20.0:
        raise InputError(f"depth looks like millimetres (median {np.median(vals):.0f}); pass metres "
                         "(divide by 1000) or a uint16 PNG in millimetres")


def backproject(depth: np.ndarray, pixels: np.ndarray, K: np.ndarray) -> np.ndarray:
    """(M, 2) integer (row, col) pixels with z-depth -> (M, 3) camera-frame points."""
    v, u = pixels[:, 0].astype(float), pixels[:, 1].astype(float)
    z = depth[pixels[:, 0], pixels[:, 1]].astype(float)
    x = (u - K[0, 2]) * z / K[0, 0]
    y = (v - K[1, 2]) * z / K[1, 1]
    return np.stack([x, y, z], axis=1)


def observation_to_cloud(obs: Observation, cfg: PerceptionConfig = PerceptionConfig()) -> PerceptionResult:
    depth = np.where(np.isfinite(obs.depth), obs.depth, 0.0)
    check_depth_units(depth)
    mask = obs.mask
    n_mask = int(mask.sum())
    if n_mask < cfg.min_points:
        raise InputError(f"mask has {n_mask} pixels; at least {cfg.min_points} are needed "
                         "(is the object in view, and is the mask for this image?)")
    if n_mask > MAX_MASK_SHARE * mask.size:
        raise InputError(f"mask covers {n_mask / mask.size:.0%} of the image; it must mask one object, not the "
                         "scene (check the segmenter's output, or its inversion)")
    if n_mask > MAX_MASK_PIXELS:
        raise InputError(f"mask has {n_mask} pixels (over {MAX_MASK_PIXELS}); downsample the depth image or crop "
                         "the mask to the object")
    if cfg.erode_px > 0:
        kernel = np.ones((2 * cfg.erode_px + 1,) * 2, np.uint8)
        eroded = cv2.erode(mask.astype(np.uint8), kernel).astype(bool)
        if eroded.sum() >= cfg.min_points:
            mask = eroded
    valid = mask & (depth > cfg.min_depth) & (depth < cfg.max_depth)
    n_valid = int(valid.sum())
    if n_valid < cfg.min_points:
        raise InputError(f"only {n_valid} of {n_mask} mask pixels have depth in [{cfg.min_depth}, {cfg.max_depth}] m "
                         "(the rest are 0/NaN or out of range); check depth units and alignment")
    pts = backproject(depth, np.argwhere(valid), obs.intrinsics.K)
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    pcd, _ = pcd.remove_statistical_outlier(cfg.outlier_neighbors, cfg.outlier_std)
    pcd = pcd.voxel_down_sample(cfg.voxel_size)
    if len(pcd.points) < cfg.min_points:
        raise InputError(f"only {len(pcd.points)} object points remain after outlier removal; "
                         f"need {cfg.min_points} (mask or depth too sparse)")
    pcd.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=cfg.normal_radius, max_nn=30))
    pcd.orient_normals_towards_camera_location(np.zeros(3))
    if len(pcd.points) > cfg.num_points:
        pcd = pcd.farthest_point_down_sample(cfg.num_points)
    cloud_cam = PointCloud(np.asarray(pcd.points), "camera", np.asarray(pcd.normals), viewpoint=np.zeros(3))
    return PerceptionResult(cloud_cam=cloud_cam, cloud_world=cloud_cam.transformed(obs.T_world_cam, "world"),
                            T_world_cam=obs.T_world_cam, mask_pixels=n_mask, valid_pixels=n_valid)


def support_columns(points: np.ndarray, support_z: float, cell: float = 0.005, clearance: float = 0.004) -> np.ndarray:
    """(M, 3) points standing for the object's unseen part, for an object resting on a
    support whose top is at ``support_z``: under the lowest observed point of each
    ``cell``-sized xy cell, a column every ``cell`` metres down to ``clearance`` above the
    support (world frame, z up; metres). The height-map assumption: what lies under the
    visible surface of a resting object is object. It fills the hidden far side of a box
    or a can, which a single view never sees, and cannot know overhangs (under a mug's
    handle is filled too)."""
    pts = np.asarray(points, float)
    if len(pts) == 0:
        return np.zeros((0, 3))
    keys = np.floor(pts[:, :2] / cell).astype(np.int64)
    order = np.lexsort((pts[:, 2], keys[:, 1], keys[:, 0]))
    k = keys[order]
    lowest = pts[order][np.r_[True, (k[1:] != k[:-1]).any(1)]]         # the lowest point of each cell
    start = lowest[:, 2] - cell
    n = np.clip(np.floor((start - support_z - clearance) / cell).astype(int) + 1, 0, None)
    src = np.repeat(np.arange(len(lowest)), n)
    out = lowest[src].copy()
    out[:, 2] = start[src] - (np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)) * cell
    return out


def mirrored_far_side(points: np.ndarray, viewpoint: np.ndarray, radius: float = 0.004,
                      quantile: float = 0.98) -> np.ndarray:
    """(M, 3) points standing for the far side of an object seen from ``viewpoint`` alone: the
    seen ``points`` reflected through a centre, the symmetry prior of "Mind the gap" (Bohg et
    al. 2011) taken as central symmetry (boxes, cylinders, balls, ellipsoids). The centre lies
    on the line of sight through the seen points' centroid, at the mean depth of the points on
    the silhouette (the convex hull of the view), which is a symmetric body's centre, or
    farther where the view demands: its reflections (all but ``1 - quantile`` of them) must
    lie behind the seen surface along their rays. Reflections off the silhouette (no seen ray
    within ``radius`` of theirs at the object's distance) are dropped. Same frame and units
    (metres) as the inputs."""
    from scipy.spatial import ConvexHull, QhullError, cKDTree
    pts, v = np.asarray(points, float), np.asarray(viewpoint, float)
    if len(pts) < 2:
        return np.zeros((0, 3))
    sight = pts.mean(axis=0) - v
    dist = np.linalg.norm(sight)
    if not dist > 0:
        raise InputError("the viewpoint lies at the cloud's centroid; give the sensor origin of the view")
    axis = sight / dist
    e1 = np.cross(axis, [1.0, 0, 0] if abs(axis[0]) < 0.9 else [0, 1.0, 0])
    e1 /= np.linalg.norm(e1)
    basis = np.stack([e1, np.cross(axis, e1), axis])

    def rays(q):   # (N, 3) points -> image-plane coordinates at unit depth (N, 2), range (N,)
        local = (q - v) @ basis.T
        return local[:, :2] / local[:, 2:], np.linalg.norm(local, axis=1)

    seen_ray, seen_range = rays(pts)
    tree = cKDTree(seen_ray)

    def reflect(t):   # the reflections through the centre at distance t, and which fall behind the seen surface
        out = 2 * (v + t * axis) - pts
        ray, rng = rays(out)
        gap, nn = tree.query(ray, distance_upper_bound=radius / dist)
        on = np.isfinite(gap)
        return out[on], rng[on] >= seen_range[nn[on]]

    try:
        rim = np.unique(ConvexHull(seen_ray).simplices)
    except QhullError:                                      # a view of collinear points: no silhouette to read
        return np.zeros((0, 3))
    lo, hi = dist, dist + 0.3                               # the centre is behind the seen surface's centroid
    for _ in range(13):                                    # to 0.04 mm
        mid = (lo + hi) / 2
        behind = reflect(mid)[1]
        lo, hi = (lo, mid) if not len(behind) or behind.mean() >= quantile else (mid, hi)
    return reflect(max(hi, float(np.mean((pts[rim] - v) @ axis))))[0]


def model_input_points(cloud: PointCloud, n: int, seed: int) -> np.ndarray:
    """``n`` points of ``cloud`` drawn at random (seeded; with repeats when it has fewer):
    the fixed-size input of the learned models. (n, 3) metres, the cloud's frame."""
    if len(cloud) < 32:
        raise InputError(f"the cloud has {len(cloud)} points; the learned models need at least 32")
    if not np.isfinite(cloud.points).all():
        raise InputError("the cloud has NaN or infinite points; mask them out before generation")
    rng = np.random.default_rng(seed)
    return cloud.points[rng.choice(len(cloud), n, replace=len(cloud) < n)]
