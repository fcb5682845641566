"""Point-voxel CNN encoder in pure PyTorch (CPU and GPU, no compiled ops).

Each PVConv block sums a point branch (shared MLP) and a voxel branch: features are
scatter-mean voxelised into an R^3 grid, convolved in 3D and devoxelised back to the
points by trilinear interpolation (``grid_sample``). Deliberate changes from the authors'
PVCNN (Liu et al. 2019, as GraspLDM uses it): voxel coordinates are normalised per cloud so the grid covers
the whole cloud (theirs spanned about +-5 cm of the centroid), and the head pools over
points (max + mean) instead of a linear layer over the point axis, so the encoder is
permutation invariant and takes any number of points.

Example::

    enc = PVCNNEncoder(latent_dim=192)
    z = enc(points)   # points (B, N, 3) -> (B, 192)
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


def normalised_voxel_coords(points: torch.Tensor) -> torch.Tensor:
    """(B, N, 3) -> coordinates in [0, 1]^3 covering each cloud (centred, isotropic)."""
    centre = points.mean(dim=1, keepdim=True)
    rel = points - centre
    radius = rel.norm(dim=-1).amax(dim=1, keepdim=True).clamp_min(1e-6)[..., None]
    return (rel / (2 * radius) + 0.5).clamp(0.0, 1.0)


def voxelize(features: torch.Tensor, coords: torch.Tensor, res: int) -> torch.Tensor:
    """Scatter-mean (B, C, N) point features at (B, N, 3) coords in [0, 1] into (B, C, R, R, R)."""
    B, C, N = features.shape
    idx = (coords * (res - 1)).round().long().clamp(0, res - 1)
    flat = (idx[..., 0] * res + idx[..., 1]) * res + idx[..., 2]                  # (B, N)
    out = features.new_zeros(B, C, res ** 3)
    out.scatter_add_(2, flat[:, None, :].expand(B, C, N), features)
    count = features.new_zeros(B, 1, res ** 3)
    count.scatter_add_(2, flat[:, None, :], torch.ones_like(features[:, :1]))
    return (out / count.clamp_min(1.0)).view(B, C, res, res, res)


def devoxelize(grid: torch.Tensor, coords: torch.Tensor) -> torch.Tensor:
    """Trilinear interpolation of (B, C, R, R, R) at (B, N, 3) coords in [0, 1] -> (B, C, N)."""
    # grid_sample's last dim is (x, y, z) indexing (W, H, D); our grid is indexed [i, j, k]
    g = coords.flip(-1) * 2 - 1
    out = F.grid_sample(grid, g[:, :, None, None, :], mode="bilinear", align_corners=True)
    return out[:, :, :, 0, 0]


class PVConv(nn.Module):
    def __init__(self, c_in: int, c_out: int, res: int, groups: int = 8):
        super().__init__()
        self.res = res
        self.voxel = nn.Sequential(
            nn.Conv3d(c_in, c_out, 3, padding=1), nn.GroupNorm(min(groups, c_out), c_out), nn.LeakyReLU(0.1),
            nn.Conv3d(c_out, c_out, 3, padding=1), nn.GroupNorm(min(groups, c_out), c_out), nn.LeakyReLU(0.1))
        self.point = nn.Sequential(nn.Conv1d(c_in, c_out, 1), nn.GroupNorm(min(groups, c_out), c_out), nn.LeakyReLU(0.1))

    def forward(self, features: torch.Tensor, coords: torch.Tensor) -> torch.Tensor:
        grid = self.voxel(voxelize(features, coords, self.res))
        return devoxelize(grid, coords) + self.point(features)


class PVCNNEncoder(nn.Module):
    """(B, N, 3) normalised points -> (B, latent_dim) shape latent."""

    def __init__(self, latent_dim: int = 192, channels=(48, 96), resolutions=(16, 8), hidden: int = 512):
        super().__init__()
        blocks, c = [], 3
        for c_out, r in zip(channels, resolutions, strict=True):
            blocks.append(PVConv(c, c_out, r))
            c = c_out
        self.blocks = nn.ModuleList(blocks)
        self.mlp = nn.Sequential(nn.Conv1d(c, hidden, 1), nn.GroupNorm(8, hidden), nn.LeakyReLU(0.1))
        self.head = nn.Sequential(nn.Linear(2 * hidden, hidden), nn.LeakyReLU(0.1), nn.Linear(hidden, latent_dim))

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        coords = normalised_voxel_coords(points)
        x = points.transpose(1, 2)
        for block in self.blocks:
            x = block(x, coords)
        x = self.mlp(x)
        return self.head(torch.cat([x.amax(dim=2), x.mean(dim=2)], dim=1))
