"""GraspClassifier: object points + gripper points placed at the grasp -> success logit.

For every grasp the object cloud is moved into the grasp's gripper frame (ACRONYM
convention, metres) and the ``crop`` points nearest the middle of the fingers are kept; a
fixed set of gripper points (palm, finger lines at full opening) is appended with a flag
feature of 1 (object points 0), as the authors' classifier does. A shared point MLP with max
pooling (PointNet) maps the set to a logit. Working in the gripper frame makes the score
independent of the cloud's frame, and the local crop keeps the cost per grasp fixed
(~100 points) however large the cloud is.

Example::

    clf = GraspClassifier(gripper_points(load_gripper("franka_hand")))
    logits = clf(points, poses)   # points (B, N, 3), poses (B, G, 4, 4) -> (B, G)
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

SCALE = 0.05  # m, as the grasp vector's translation scale


def gripper_points(gripper, per_segment: int = 6) -> np.ndarray:
    """(M, 3) points on the gripper at full opening: palm line and both finger lines."""
    h = gripper.max_width / 2 + gripper.finger_thickness / 2
    zs = np.linspace(gripper.finger_base_z, gripper.finger_tip_z, per_segment)
    xs = np.linspace(-h, h, per_segment)
    fingers = [np.stack([np.full_like(zs, sx * h), np.zeros_like(zs), zs], 1) for sx in (-1, 1)]
    palm = np.stack([xs, np.zeros_like(xs), np.full_like(xs, gripper.finger_base_z)], 1)
    stem = np.stack([np.zeros(3), np.zeros(3), np.linspace(0.0, gripper.finger_base_z, 4)[:3]], 1)
    return np.concatenate(fingers + [palm, stem]).astype(np.float32)


class GraspClassifier(nn.Module):
    def __init__(self, gripper_pts: np.ndarray, centre_z: float = 0.085, crop: int = 96,
                 channels: tuple[int, ...] = (64, 128, 256)):
        super().__init__()
        self.crop, self.centre_z = crop, centre_z
        self.register_buffer("gripper_pts", torch.as_tensor(gripper_pts, dtype=torch.float32))
        layers, c = [], 4
        for c_out in channels:
            layers += [nn.Conv1d(c, c_out, 1), nn.GroupNorm(8, c_out), nn.SiLU()]
            c = c_out
        self.point_mlp = nn.Sequential(*layers)
        self.head = nn.Sequential(nn.Linear(c, 128), nn.SiLU(), nn.Linear(128, 1))

    def local_sets(self, points: torch.Tensor, poses: torch.Tensor) -> torch.Tensor:
        """points (B, N, 3), poses (B, G, 4, 4) -> (B * G, 4, crop + M) scaled point sets."""
        B, G = poses.shape[:2]
        R, t = poses[..., :3, :3], poses[..., :3, 3]
        local = torch.einsum("bgji,bgnj->bgni", R, points[:, None] - t[:, :, None])     # R^T (p - t)
        centre = local.new_tensor([0.0, 0.0, self.centre_z])
        k = min(self.crop, points.shape[1])
        idx = (local - centre).norm(dim=-1).topk(k, dim=-1, largest=False).indices
        obj = torch.gather(local, 2, idx[..., None].expand(B, G, k, 3)).reshape(B * G, k, 3)
        grip = self.gripper_pts[None].expand(B * G, -1, -1)
        xyz = torch.cat([obj, grip], dim=1) / SCALE
        flag = torch.cat([obj.new_zeros(B * G, k, 1), obj.new_ones(B * G, grip.shape[1], 1)], dim=1)
        return torch.cat([xyz, flag], dim=2).transpose(1, 2)

    def forward(self, points: torch.Tensor, poses: torch.Tensor) -> torch.Tensor:
        """Success logits (B, G) for grasps ``poses`` on clouds ``points`` (same frame, metres)."""
        B, G = poses.shape[:2]
        feats = self.point_mlp(self.local_sets(points, poses)).amax(dim=2)
        return self.head(feats)[:, 0].view(B, G)
