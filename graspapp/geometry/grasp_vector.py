"""GraspLDM's grasp vector: translation + canonical MRP about the cloud centroid, scaled.

v = [(t + d R e_z - c) / 0.05, mrp(R) / 0.5] for a grasp T = (R, t) in the cloud's frame and
the cloud centroid c (the paper's normalisation: points and translations by 0.05 m, MRPs by
0.5). ``origin`` d is the point along the approach axis whose position is encoded: 0, the
paper's, is the gripper base; the grasp depth (0.1034 m) is the grasp centre, where a
rotation error then no longer swings the fingers about a point 10 cm behind them.

``rotation="6d"`` encodes the rotation as its closing (x) and approach (z) axes, / 0.5,
instead of the MRP (Zhou et al. 2019, "On the continuity of rotation representations"):
the MRP jumps at 180 deg (p and its shadow -p / |p|^2 name one rotation), where a fifth of
uniformly rotated grasps lie within 20 deg; the two axes are continuous. Decoding
re-orthonormalises them, the approach axis first.

Example::

    v = encode_grasps(poses, centroid)       # (N, 6)
    poses_back = decode_grasps(v, centroid)  # (N, 4, 4)
"""

from __future__ import annotations

import numpy as np

from graspapp.geometry.mrp import matrix_from_mrp, mrp_from_matrix

TRANSLATION_SCALE = 0.05  # m
MRP_SCALE = 0.5
AXES_SCALE = 0.5
ROTATIONS = {"mrp": 3, "6d": 6}  # representation -> its numbers in the vector


def vector_size(rotation: str = "mrp") -> int:
    if rotation not in ROTATIONS:
        from graspapp.errors import ConfigError
        raise ConfigError(f"model.rotation_rep must be one of {', '.join(ROTATIONS)}, got '{rotation}'")
    return 3 + ROTATIONS[rotation]


def encode_grasps(poses: np.ndarray, centroid: np.ndarray, origin: float = 0.0, rotation: str = "mrp") -> np.ndarray:
    """(N, 4, 4) grasp poses -> (N, 6) normalised vectors ((N, 9) with ``rotation="6d"``)."""
    vector_size(rotation)
    t = (poses[:, :3, 3] + origin * poses[:, :3, 2] - centroid) / TRANSLATION_SCALE
    if rotation == "6d":
        return np.concatenate([t, poses[:, :3, 0] / AXES_SCALE, poses[:, :3, 2] / AXES_SCALE], axis=1)
    return np.concatenate([t, mrp_from_matrix(poses[:, :3, :3]) / MRP_SCALE], axis=1)


def _axes_to_matrix(x: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Gram-Schmidt, approach axis first: (N, 3) closing and approach directions -> (N, 3, 3)."""
    z = z / np.maximum(np.linalg.norm(z, axis=1, keepdims=True), 1e-12)
    x = x - (x * z).sum(1, keepdims=True) * z
    x = x / np.maximum(np.linalg.norm(x, axis=1, keepdims=True), 1e-12)
    return np.stack([x, np.cross(z, x), z], axis=2)


def decode_grasps(v: np.ndarray, centroid: np.ndarray, origin: float = 0.0, rotation: str = "mrp") -> np.ndarray:
    """(N, 6) normalised vectors ((N, 9): ``rotation="6d"``) -> (N, 4, 4) poses; MRPs outside
    the unit ball (a decoder can produce them) are valid rotations too."""
    v = np.asarray(v, dtype=float)
    if v.ndim != 2 or v.shape[1] != vector_size(rotation):
        raise ValueError(f"grasp vectors of shape {v.shape} do not match rotation '{rotation}' "
                         f"(N, {vector_size(rotation)})")
    T = np.tile(np.eye(4), (len(v), 1, 1))
    T[:, :3, :3] = (_axes_to_matrix(v[:, 3:6], v[:, 6:9]) if rotation == "6d"
                    else matrix_from_mrp(v[:, 3:] * MRP_SCALE))
    T[:, :3, 3] = v[:, :3] * TRANSLATION_SCALE + centroid - origin * T[:, :3, 2]
    return T
