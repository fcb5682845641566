"""Cameras for real cells, behind the ``Camera`` interface: a folder of captures (any
camera's depth PNG, mask, intrinsics and optional pose: the format ``graspapp grasp``
reads) and an Intel RealSense (``graspapp.hardware.realsense``).

The camera pose comes from the arm: ``pose_source()`` is the arm's current camera pose
(forward kinematics of the joints read now, through the hand-eye transform), never from
the camera itself; a folder capture may carry its own pose (``pose.json``) instead.

Folder layout (one capture, or numbered ones ``0001/``, ``0002/``, ... taken in turn)::

    depth.png        uint16 millimetres (or depth.npy / .tiff / .exr in float metres)
    rgb.png          optional colour, the same size
    mask.png         optional object mask (nonzero = object); else the segmenter makes one
    intrinsics.json  fx, fy, cx, cy, width, height (or K, width, height)
    pose.json        optional {"T_world_cam": 4x4}, camera in the robot base frame

Example::

    cam = FolderCamera(Path("captures"), pose_source=lambda: T_world_cam)
    frame = cam.capture()
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

from graspapp.errors import InputError
from graspapp.geometry.se3 import check_pose
from graspapp.hardware.base import Camera
from graspapp.types import CameraIntrinsics, RGBDFrame


def read_depth(path: Path) -> np.ndarray:
    """Metric depth (H, W) float32 from a file; uint16 images are millimetres."""
    if not path.exists():
        raise InputError(f"depth file '{path}' does not exist")
    if path.suffix.lower() == ".npy":
        raw = np.load(path, allow_pickle=False)
    else:
        raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if raw is None:
            raise InputError(f"cannot read depth image '{path}' (expected a 16-bit PNG or float TIFF/EXR)")
    if raw.ndim != 2:
        raise InputError(f"depth must be single-channel, got shape {raw.shape}")
    if raw.dtype == np.uint16:
        return raw.astype(np.float32) / 1000.0
    if raw.dtype == np.uint8:
        raise InputError(f"'{path}' is 8-bit: it cannot hold metric depth; save uint16 millimetres or float metres")
    return raw.astype(np.float32)


def read_mask(path: Path) -> np.ndarray:
    if not path.exists():
        raise InputError(f"mask file '{path}' does not exist")
    raw = np.load(path, allow_pickle=False) if path.suffix.lower() == ".npy" else cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if raw is None:
        raise InputError(f"cannot read mask image '{path}'")
    return (raw.reshape(raw.shape[0], raw.shape[1], -1) != 0).any(axis=2)


def read_pose(path: Path) -> np.ndarray:
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise InputError(f"cannot read camera pose JSON '{path}': {e}") from None
    T = np.asarray(data.get("T_world_cam", data) if isinstance(data, dict) else data, dtype=float)
    return check_pose(T, f"camera pose in '{path}'")


def read_rgb(path: Path) -> np.ndarray:
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise InputError(f"cannot read colour image '{path}'")
    return bgr[..., ::-1].copy()


class FolderCamera(Camera):
    """Captures from a folder (see the module doc), in order; ``mask`` of the last capture
    is the folder's mask if it had one."""

    def __init__(self, folder: Path, pose_source: Callable[[], np.ndarray] | None = None):
        folder = Path(folder)
        if not folder.is_dir():
            raise InputError(f"capture folder '{folder}' does not exist")
        numbered = sorted(p for p in folder.iterdir() if p.is_dir() and p.name.isdigit())
        self.captures = numbered or [folder]
        self.pose_source, self.next, self.mask = pose_source, 0, None

    def capture(self) -> RGBDFrame:
        if self.next >= len(self.captures):
            raise InputError(f"no capture left in '{self.captures[0].parent}' ({len(self.captures)} used)")
        d = self.captures[self.next]
        self.next += 1
        depth_file = next((d / f"depth{s}" for s in (".png", ".npy", ".tiff", ".exr") if (d / f"depth{s}").exists()),
                          None)
        if depth_file is None:
            raise InputError(f"'{d}' has no depth.png (uint16 mm) or depth.npy / .tiff / .exr (float m)")
        depth = read_depth(depth_file)
        K = CameraIntrinsics.load(d / "intrinsics.json")
        if depth.shape != (K.height, K.width):
            raise InputError(f"depth in '{d}' is {depth.shape[1]}x{depth.shape[0]}, intrinsics say {K.width}x{K.height}")
        if (d / "pose.json").exists():
            T = read_pose(d / "pose.json")
        elif self.pose_source is not None:
            T = self.pose_source()
        else:
            raise InputError(f"'{d}' has no pose.json and no arm gives the camera pose")
        rgb = read_rgb(d / "rgb.png") if (d / "rgb.png").exists() else np.zeros((*depth.shape, 3), np.uint8)
        self.mask = read_mask(d / "mask.png") if (d / "mask.png").exists() else None
        return RGBDFrame(rgb=rgb, depth=depth, intrinsics=K, T_world_cam=T)
