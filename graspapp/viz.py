"""Pictures: grasps drawn as gripper outlines on a camera image, and a scene snapshot.

Example::

    img = draw_grasps(rgb, K, T_cam_world, grasps_world, gripper, chosen=0)
    cv2.imwrite("view.png", img[..., ::-1])
"""

from __future__ import annotations

import cv2
import numpy as np

from graspapp.robots import GripperSpec
from graspapp.types import GraspSet


def gripper_outline(gripper: GripperSpec, width: float) -> np.ndarray:
    """(7, 3) polyline of a parallel gripper in its own frame: one fingertip to its base, the
    palm bar to the centre, the stem down to the origin and back, the other finger to its tip."""
    w = min(width + 0.01, gripper.max_width) / 2
    zb, zt = gripper.finger_base_z, gripper.finger_tip_z
    return np.array([[w, 0, zt], [w, 0, zb], [0, 0, zb], [0, 0, 0], [0, 0, zb], [-w, 0, zb], [-w, 0, zt]])


def draw_grasps(rgb: np.ndarray, K: np.ndarray, T_cam_world: np.ndarray, grasps: GraspSet, gripper: GripperSpec,
                chosen: int | None = None, top: int = 15) -> np.ndarray:
    """RGB image with the first ``top`` grasps (world frame) drawn; ``chosen`` in green."""
    img = np.ascontiguousarray(rgb.copy())
    order = list(range(min(top, len(grasps))))
    if chosen is not None and chosen not in order:
        order.append(chosen)
    for i in reversed(order):  # best drawn last (on top)
        P = gripper_outline(gripper, float(grasps.widths[i]))
        T = T_cam_world @ grasps.poses[i]
        pc = P @ T[:3, :3].T + T[:3, 3]
        if (pc[:, 2] <= 0.01).any():
            continue
        uv = (pc @ K.T)[:, :2] / pc[:, 2:3]
        color = (0, 220, 0) if i == chosen else (255, int(255 * (1 - i / max(1, top))), 0)
        cv2.polylines(img, [np.round(uv).astype(np.int32)], False, color, 3 if i == chosen else 1, cv2.LINE_AA)
    return img


def save_rgb(path, rgb: np.ndarray) -> None:
    cv2.imwrite(str(path), np.ascontiguousarray(rgb[..., ::-1]))
