"""SE(3) helpers on plain numpy arrays.

Example::

    T_world_cam = look_at(eye=[0.5, 0, 0.5], target=[0, 0, 0])
    p_world = transform_points(T_world_cam, p_cam)
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from graspapp.errors import InputError


def make_pose(R: np.ndarray | None = None, t: np.ndarray | None = None) -> np.ndarray:
    """(4, 4) transform from a (3, 3) rotation and a (3,) translation in metres."""
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if t is not None:
        T[:3, 3] = t
    return T


def _axis_rot(axis: int, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    R = np.eye(3)
    R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
    return R


def rot_x(angle: float) -> np.ndarray:
    """(3, 3) rotation about x by ``angle`` radians."""
    return _axis_rot(0, angle)


def rot_y(angle: float) -> np.ndarray:
    """(3, 3) rotation about y by ``angle`` radians."""
    return _axis_rot(1, angle)


def rot_z(angle: float) -> np.ndarray:
    """(3, 3) rotation about z by ``angle`` radians."""
    return _axis_rot(2, angle)


def invert(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid transform, or a stack (..., 4, 4) of them."""
    R = T[..., :3, :3]
    t = T[..., :3, 3]
    out = np.zeros_like(T)
    Rt = np.swapaxes(R, -1, -2)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, t)
    out[..., 3, 3] = 1.0
    return out


def transform_points(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply a (4, 4) transform to (N, 3) points."""
    return points @ T[:3, :3].T + T[:3, 3]


def is_rigid(T: np.ndarray, tol: float = 1e-5) -> np.ndarray:
    """True where ``T`` (..., 4, 4) is a finite proper rigid transform."""
    T = np.asarray(T, dtype=float)
    if T.shape[-2:] != (4, 4):
        return np.zeros(T.shape[:-2], dtype=bool)
    R = T[..., :3, :3]
    finite = np.isfinite(T).all(axis=(-1, -2))
    RtR = np.einsum("...ji,...jk->...ik", R, R)
    ortho = np.abs(RtR - np.eye(3)).max(axis=(-1, -2)) < tol
    det = np.abs(np.linalg.det(R) - 1.0) < tol
    bottom = np.abs(T[..., 3, :] - np.array([0, 0, 0, 1.0])).max(axis=-1) < tol
    return finite & ortho & det & bottom


def check_pose(T: np.ndarray, name: str) -> np.ndarray:
    """Validate a single (4, 4) rigid transform, raising InputError naming it."""
    T = np.asarray(T, dtype=float)
    if T.shape != (4, 4):
        raise InputError(f"{name} must be a (4, 4) transform, got shape {T.shape}")
    if not is_rigid(T):
        raise InputError(f"{name} is not a finite rigid transform (orthonormal rotation, last row 0 0 0 1)")
    return T


def pose_from_pos_quat(pos, quat_xyzw) -> np.ndarray:
    """(4, 4) transform from a position and a scalar-last quaternion."""
    return make_pose(Rotation.from_quat(quat_xyzw).as_matrix(), np.asarray(pos, dtype=float))


def pose_to_pos_quat(T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(position (3,), quaternion (x, y, z, w)) of a (4, 4) transform."""
    return T[:3, 3].copy(), Rotation.from_matrix(T[:3, :3]).as_quat()


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """T_world_cam of an OpenCV camera (x right, y down, z forward) at ``eye`` looking at ``target``."""
    eye, target, up = (np.asarray(v, dtype=float) for v in (eye, target, up))
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-6:
        x = np.cross(z, [1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return make_pose(np.stack([x, y, z], axis=1), eye)


def rotation_angle(R_a: np.ndarray, R_b: np.ndarray) -> np.ndarray:
    """Geodesic angle (radians) between rotations (..., 3, 3)."""
    R = np.einsum("...ji,...jk->...ik", R_a, R_b)
    tr = np.trace(R, axis1=-2, axis2=-1)
    return np.arccos(np.clip((tr - 1.0) / 2.0, -1.0, 1.0))
