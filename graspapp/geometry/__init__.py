"""Rigid transforms, rotations and the gripper convention.

Every homogeneous transform is a (4, 4) float64 array named by the frames it maps:
``T_world_cam`` maps points in the camera frame into the world frame
(``p_world = T_world_cam @ p_cam``). Quaternions are scalar-last ``(x, y, z, w)``
everywhere, as in SciPy and PyBullet. Units are metres and radians.
"""

from graspapp.geometry.se3 import (
    invert,
    is_rigid,
    look_at,
    make_pose,
    pose_from_pos_quat,
    pose_to_pos_quat,
    rot_x,
    rot_y,
    rot_z,
    transform_points,
)

__all__ = [
    "invert", "is_rigid", "look_at", "make_pose", "pose_from_pos_quat", "pose_to_pos_quat",
    "rot_x", "rot_y", "rot_z", "transform_points",
]
