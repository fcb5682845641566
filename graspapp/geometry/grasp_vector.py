"""GraspLDM's grasp vector: translation + canonical MRP about the cloud centroid, scaled.

v = [(t + d R e_z - c) / 0.05, mrp(R) / 0.5] for a grasp T = (R, t) in the cloud's frame and
the cloud centroid c (the paper's normalisation: points and translations by 0.05 m, MRPs by
0.5). ``origin`` d is the point along the approach axis whose position is encoded: 0, the
paper's, is the gripper base; the grasp depth (0.1034 m) is the grasp centre, where a
rotation error then no longer swings the fingers about a point 10 cm behind them.

Example::

    v = encode_grasps(poses, centroid)       # (N, 6)
    poses_back = decode_grasps(v, centroid)  # (N, 4, 4)
"""

from __future__ import annotations

import numpy as np

from graspapp.geometry.mrp import matrix_from_mrp, mrp_from_matrix

TRANSLATION_SCALE = 0.05  # m
MRP_SCALE = 0.5


def encode_grasps(poses: np.ndarray, centroid: np.ndarray, origin: float = 0.0) -> np.ndarray:
    """(N, 4, 4) grasp poses -> (N, 6) normalised vectors."""
    t = (poses[:, :3, 3] + origin * poses[:, :3, 2] - centroid) / TRANSLATION_SCALE
    return np.concatenate([t, mrp_from_matrix(poses[:, :3, :3]) / MRP_SCALE], axis=1)


def decode_grasps(v: np.ndarray, centroid: np.ndarray, origin: float = 0.0) -> np.ndarray:
    """(N, 6) normalised vectors -> (N, 4, 4) poses; MRPs outside the unit ball (a decoder
    can produce them) are valid rotations too."""
    v = np.asarray(v, dtype=float)
    T = np.tile(np.eye(4), (len(v), 1, 1))
    T[:, :3, :3] = matrix_from_mrp(v[:, 3:] * MRP_SCALE)
    T[:, :3, 3] = v[:, :3] * TRANSLATION_SCALE + centroid - origin * T[:, :3, 2]
    return T
