"""Modified Rodrigues parameters (MRP), the rotation part of GraspLDM's grasp vector.

p = q_xyz / (1 + q_w) for a unit quaternion (x, y, z, w). q and -q are the same rotation
but give different MRPs (one inside, one outside the unit ball); canonicalising to q_w >= 0
keeps |p| <= 1 and makes the map continuous except at 180 deg rotations (the authors' code
skips this and its MRPs jump to |p| ~ 2.4).

Example::

    p = mrp_from_matrix(R)        # (N, 3), |p| <= 1
    R_back = matrix_from_mrp(p)
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def mrp_from_quat(q_xyzw: np.ndarray) -> np.ndarray:
    """(..., 4) scalar-last quaternions -> (..., 3) canonical MRPs (|p| <= 1)."""
    q = np.asarray(q_xyzw, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    q = np.where(q[..., 3:4] < 0, -q, q)
    return q[..., :3] / (1.0 + q[..., 3:4])


def quat_from_mrp(p: np.ndarray) -> np.ndarray:
    """(..., 3) MRPs -> (..., 4) unit quaternions (x, y, z, w)."""
    p = np.asarray(p, dtype=float)
    n2 = np.sum(p * p, axis=-1, keepdims=True)
    return np.concatenate([2 * p, 1 - n2], axis=-1) / (1 + n2)


def mrp_from_matrix(R: np.ndarray) -> np.ndarray:
    R = np.asarray(R, dtype=float)
    return mrp_from_quat(Rotation.from_matrix(R.reshape(-1, 3, 3)).as_quat()).reshape(R.shape[:-2] + (3,))


def matrix_from_mrp(p: np.ndarray) -> np.ndarray:
    p = np.asarray(p, dtype=float)
    return Rotation.from_quat(quat_from_mrp(p.reshape(-1, 3))).as_matrix().reshape(p.shape[:-1] + (3, 3))
