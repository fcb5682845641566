"""ResNet1D with FiLM conditioning: the grasp encoder, decoder and denoiser backbone.

A vector input is lifted to a short sequence (``length`` x ``channels[0]``), passed through
residual stages (two blocks each, GroupNorm, FiLM scale and shift from the condition in the
first conv of every block), pooled, and mapped to the output.

Example::

    net = FiLMResNet1D(in_dim=6, out_dim=8, cond_dim=192)
    y = net(x, cond)     # x (B, 6), cond (B, 192) -> (B, 8)
"""

from __future__ import annotations

import torch
from torch import nn


def per_row(film: torch.Tensor, n: int) -> torch.Tensor:
    """FiLM parameters for n rows from k conditions (k = 1 or n, or k groups of n / k
    consecutive rows: the two branches of classifier-free guidance on one cloud)."""
    return film if len(film) in (1, n) else film.repeat_interleave(n // len(film), dim=0)


class FiLMBlock(nn.Module):
    def __init__(self, c_in: int, c_out: int, cond_dim: int, groups: int = 8):
        super().__init__()
        self.conv1 = nn.Conv1d(c_in, c_out, 3, padding=1)
        self.norm1 = nn.GroupNorm(min(groups, c_out), c_out)
        self.film = nn.Linear(cond_dim, 2 * c_out)
        self.conv2 = nn.Conv1d(c_out, c_out, 3, padding=1)
        self.norm2 = nn.GroupNorm(min(groups, c_out), c_out)
        self.skip = nn.Conv1d(c_in, c_out, 1) if c_in != c_out else nn.Identity()
        self.act = nn.SiLU()

    def forward(self, x: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        scale, shift = per_row(self.film(cond), len(x)).unsqueeze(-1).chunk(2, dim=1)
        h = self.act(self.norm1(self.conv1(x)) * (1 + scale) + shift)
        h = self.norm2(self.conv2(h))
        return self.act(h + self.skip(x))


class FiLMResNet1D(nn.Module):
    def __init__(self, in_dim: int, out_dim: int, cond_dim: int, channels=(32, 64, 128, 256), length: int = 16,
                 blocks_per_stage: int = 2):
        super().__init__()
        self.length, self.c0 = length, channels[0]
        self.lift = nn.Linear(in_dim, channels[0] * length)
        blocks, c = [], channels[0]
        for c_out in channels:
            for _ in range(blocks_per_stage):
                blocks.append(FiLMBlock(c, c_out, cond_dim))
                c = c_out
        self.blocks = nn.ModuleList(blocks)
        self.out = nn.Linear(c, out_dim)

    def forward(self, x: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        h = self.lift(x).view(x.shape[0], self.c0, self.length)
        for block in self.blocks:
            h = block(h, cond)
        return self.out(h.mean(dim=2))


class FiLMResMLP(nn.Module):
    """A residual MLP with FiLM from the condition in every block: the denoiser backbone for
    a 4-16-dimensional latent, where a 1D-conv ResNet spends its time on a sequence the latent
    does not have."""

    def __init__(self, in_dim: int, out_dim: int, cond_dim: int, width: int = 256, blocks: int = 3):
        super().__init__()
        self.lift = nn.Linear(in_dim, width)
        self.norms = nn.ModuleList(nn.LayerNorm(width) for _ in range(blocks))
        self.films = nn.ModuleList(nn.Linear(cond_dim, 2 * width) for _ in range(blocks))
        self.fcs = nn.ModuleList(nn.Sequential(nn.Linear(width, width), nn.SiLU(), nn.Linear(width, width))
                                 for _ in range(blocks))
        self.out = nn.Sequential(nn.SiLU(), nn.Linear(width, out_dim))

    def forward(self, x: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        h = self.lift(x)
        for norm, film, fc in zip(self.norms, self.films, self.fcs):
            scale, shift = per_row(film(cond), len(h)).chunk(2, dim=1)
            h = h + fc(norm(h) * (1 + scale) + shift)
        return self.out(h)
