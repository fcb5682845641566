"""Render an OpenCV-convention pinhole camera in PyBullet (RGB, metric depth, labels).

Example::

    frame = render(client, T_world_cam, robot.camera, rng=np.random.default_rng(0))
"""

from __future__ import annotations

import numpy as np
import pybullet as pb

from graspapp.types import RGBDFrame
from graspapp.robots import CameraSpec

# OpenCV optical frame (x right, y down, z forward) -> OpenGL camera (x right, y up, z back).
_CV_TO_GL = np.diag([1.0, -1.0, -1.0, 1.0])


def projection_matrix(cam: CameraSpec) -> list[float]:
    """OpenGL projection (column-major, as PyBullet wants it) matching the intrinsics."""
    W, H, n, f = cam.width, cam.height, cam.near, cam.far
    P = np.array([
        [2 * cam.fx / W, 0, 1 - 2 * cam.cx / W, 0],
        [0, 2 * cam.fy / H, 2 * cam.cy / H - 1, 0],
        [0, 0, -(f + n) / (f - n), -2 * f * n / (f - n)],
        [0, 0, -1, 0],
    ])
    return P.T.reshape(-1).tolist()


def view_matrix(T_world_cam: np.ndarray) -> list[float]:
    T_gl_world = np.linalg.inv(T_world_cam @ _CV_TO_GL)
    return T_gl_world.T.reshape(-1).tolist()


def depth_noise(depth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Structured-light-like noise: sigma = 0.5 mm + 1.5 mm * z^2 (z in m), 1 mm quantisation,
    as a RealSense D435 at 0.3-1 m; pixels with no reading stay 0."""
    valid = depth > 0
    noisy = depth + rng.normal(0.0, 1.0, depth.shape) * (0.0005 + 0.0015 * depth**2)
    return np.where(valid, np.round(noisy * 1000.0) / 1000.0, 0.0).astype(np.float32)


def render(client: int, T_world_cam: np.ndarray, cam: CameraSpec, rng: np.random.Generator | None = None) -> RGBDFrame:
    """RGB-D + segmentation (PyBullet body ids, -1 background) from pose T_world_cam."""
    _, _, rgba, zbuf, seg = pb.getCameraImage(
        cam.width, cam.height, viewMatrix=view_matrix(T_world_cam), projectionMatrix=projection_matrix(cam),
        renderer=pb.ER_TINY_RENDERER, physicsClientId=client)
    rgb = np.asarray(rgba, dtype=np.uint8).reshape(cam.height, cam.width, 4)[..., :3].copy()
    zbuf = np.asarray(zbuf, dtype=np.float64).reshape(cam.height, cam.width)
    n, f = cam.near, cam.far
    depth = f * n / (f - (f - n) * zbuf)
    depth[zbuf >= 1.0 - 1e-7] = 0.0  # nothing hit
    depth = depth.astype(np.float32)
    if rng is not None:
        depth = depth_noise(depth, rng)
    labels = np.asarray(seg, dtype=np.int64).reshape(cam.height, cam.width)
    labels = np.where(labels >= 0, labels & ((1 << 24) - 1), -1)
    return RGBDFrame(rgb=rgb, depth=depth, intrinsics=cam.intrinsics, T_world_cam=T_world_cam.copy(), labels=labels)
