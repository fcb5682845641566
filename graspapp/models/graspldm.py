"""GraspVAE and the latent diffusion model of GraspLDM (Barad et al. 2024), torch only.

- ``GraspVAE``: a PVCNN shape encoder gives the shape latent; a FiLM grasp encoder maps
  (grasp vector, width, shape latent) to a Gaussian over the grasp latent; a FiLM decoder
  maps (grasp latent, shape latent) back to the grasp vector and the width (users ask for
  it; the paper has none). The width goes through the latent like the pose, because a global
  shape code cannot tell a grasp's local thickness (measured: a decoder-only width head
  stayed at the dataset mean, 1.9 cm mean error). Unknown widths (real ACRONYM files, older
  data) enter as the mean width and are left out of the loss. Trained on successful grasps only: the authors' VAE also
  saw and predicted a success flag, which a generator that should only propose successes
  does not need (the classifier scores grasps).
- ``LatentDenoiser``: epsilon prediction on grasp latents, conditioned on diffusion time
  (random Fourier features) plus the projected shape latent, FiLM in every block. The
  default backbone is a residual MLP (0.4 M parameters), because the latent is 4-16
  dimensional; ``denoiser = "resnet1d"`` builds the authors' ResNet1D (32-256) instead.
- Samplers are diffusers' schedulers on the same network: ``ddpm`` (1000 steps), ``ddim``,
  ``dpmsolver++`` and ``unipc`` (few-step solvers); all use the training noise schedule.
- Classifier-free guidance (``guided_eps``): a denoiser trained with some latents stripped of
  their shape (they see the mean training shape) or of their task predicts both branches, and
  sampling mixes them, eps_u + w (eps_c - eps_u).

Example::

    vae = GraspVAE(GraspLDMConfig())
    out = vae(points, grasp_vec)                 # training forward
    z = sample_latents(denoiser, shape, n, "ddim", steps=100, generator=g)
"""

from __future__ import annotations

import math
from functools import lru_cache
from dataclasses import dataclass

import torch
from torch import nn

from graspapp.models.pvcnn import PVCNNEncoder
from graspapp.errors import ConfigError
from graspapp.models.resnet1d import FiLMResMLP, FiLMResNet1D


@dataclass(frozen=True)
class GraspLDMConfig:
    shape_dim: int = 192            # 3 x 64, the paper's full-cloud shape latent
    latent_dim: int = 4             # grasp latent (4 full cloud, 16 single view)
    grasp_origin: float = 0.0       # m along +z whose position the grasp vector encodes (0: the base, the paper's)
    vae: str = "mlp"                                # grasp encoder/decoder: "mlp" (FiLMResMLP) or "resnet1d"
    vae_width: int = 256                            # mlp
    vae_blocks: int = 3                             # mlp
    vae_channels: tuple[int, ...] = (32, 64, 128, 256)  # resnet1d (the authors')
    vae_length: int = 16                            # resnet1d
    denoiser: str = "mlp"                           # "mlp" (FiLMResMLP) or "resnet1d" (the authors')
    denoiser_width: int = 192
    denoiser_blocks: int = 3
    denoiser_channels: tuple[int, ...] = (32, 64, 128, 256)  # resnet1d only
    pvcnn_channels: tuple[int, ...] = (32, 64)      # the authors': 48, 96
    pvcnn_resolutions: tuple[int, ...] = (12, 6)    # the authors': 24, 12 (over +-5 cm; ours span the cloud)
    pvcnn_hidden: int = 256
    timesteps: int = 1000
    beta_start: float = 5e-5
    beta_end: float = 1e-3


WIDTH_MEAN, WIDTH_SCALE = 0.04, 0.02  # m: the width's normalisation in the grasp latent


def _film_net(cfg: GraspLDMConfig, in_dim: int, out_dim: int) -> nn.Module:
    if cfg.vae == "mlp":
        return FiLMResMLP(in_dim, out_dim, cfg.shape_dim, cfg.vae_width, cfg.vae_blocks)
    if cfg.vae == "resnet1d":
        return FiLMResNet1D(in_dim, out_dim, cfg.shape_dim, cfg.vae_channels, cfg.vae_length)
    raise ConfigError(f"model.vae must be 'mlp' or 'resnet1d', got '{cfg.vae}'")


class GraspVAE(nn.Module):
    def __init__(self, cfg: GraspLDMConfig = GraspLDMConfig()):
        super().__init__()
        self.cfg = cfg
        self.shape_encoder = PVCNNEncoder(cfg.shape_dim, cfg.pvcnn_channels, cfg.pvcnn_resolutions, cfg.pvcnn_hidden)
        self.encoder = _film_net(cfg, 6 + 1, 2 * cfg.latent_dim)
        self.decoder = _film_net(cfg, cfg.latent_dim, 6 + 1)

    def encode_shape(self, points: torch.Tensor) -> torch.Tensor:
        """(B, N, 3) normalised points -> (B, shape_dim)."""
        return self.shape_encoder(points)

    def encode(self, grasps: torch.Tensor, shape: torch.Tensor, widths: torch.Tensor | None = None):
        """grasps (B, 6), shape (B, D), widths (B,) metres (NaN / None: unknown) -> (mu, logvar),
        each (B, latent_dim)."""
        w = torch.zeros(len(grasps), device=grasps.device) if widths is None else \
            torch.nan_to_num((widths - WIDTH_MEAN) / WIDTH_SCALE, nan=0.0)
        mu, logvar = self.encoder(torch.cat([grasps, w[:, None]], dim=1), shape).chunk(2, dim=1)
        return mu, logvar.clamp(-12.0, 8.0)

    def decode(self, z: torch.Tensor, shape: torch.Tensor):
        """-> grasp vector (B, 6), width (B,) in metres (>= 0)."""
        out = self.decoder(z, shape)
        return out[:, :6], (WIDTH_MEAN + WIDTH_SCALE * out[:, 6]).clamp_min(0.0)


class FourierTime(nn.Module):
    """Random Fourier features of the normalised time t in [0, 1]."""

    def __init__(self, dim: int = 64, scale: float = 16.0):
        super().__init__()
        self.register_buffer("freq", torch.randn(dim // 2) * scale)

    def forward(self, t: torch.Tensor) -> torch.Tensor:
        x = 2 * math.pi * t[:, None] * self.freq[None]
        return torch.cat([x.sin(), x.cos()], dim=1)


class LatentDenoiser(nn.Module):
    def __init__(self, cfg: GraspLDMConfig = GraspLDMConfig(), cond_dim: int = 128, num_tasks: int = 0):
        super().__init__()
        self.cfg = cfg
        self.time = nn.Sequential(FourierTime(64), nn.Linear(64, cond_dim), nn.SiLU())
        self.shape = nn.Linear(cfg.shape_dim, cond_dim)
        # per-dimension statistics of the training shape latents (set by the training stage):
        # shapes differ by ~0.08 per dimension, too little for a freshly initialised projection
        self.register_buffer("shape_mean", torch.zeros(cfg.shape_dim))
        self.register_buffer("shape_std", torch.ones(cfg.shape_dim))
        # ... and of the training grasp latents: diffusion runs on standardised latents (the
        # scale factor of Rombach et al.'s latent diffusion), so the N(0, I) start of sampling
        # matches the end of the forward chain whatever scale a VAE's latents took
        self.register_buffer("latent_mean", torch.zeros(cfg.latent_dim))
        self.register_buffer("latent_std", torch.ones(cfg.latent_dim))
        self.task = nn.Embedding(num_tasks, cond_dim) if num_tasks else None
        if cfg.denoiser == "mlp":
            self.net = FiLMResMLP(cfg.latent_dim, cfg.latent_dim, cond_dim, cfg.denoiser_width, cfg.denoiser_blocks)
        elif cfg.denoiser == "resnet1d":
            self.net = FiLMResNet1D(cfg.latent_dim, cfg.latent_dim, cond_dim, cfg.denoiser_channels, length=16)
        else:
            raise ConfigError(f"model.denoiser must be 'mlp' or 'resnet1d', got '{cfg.denoiser}'")

    def standardise(self, z: torch.Tensor) -> torch.Tensor:
        """VAE latents (B, L) -> the diffusion's unit-variance space."""
        return (z - self.latent_mean) / self.latent_std

    def destandardise(self, x: torch.Tensor) -> torch.Tensor:
        return x * self.latent_std + self.latent_mean

    def forward(self, z: torch.Tensor, t: torch.Tensor, shape: torch.Tensor,
                task: torch.Tensor | None = None, drop_shape: torch.Tensor | None = None) -> torch.Tensor:
        """Predicted noise for latents z (B, L) at integer timesteps t (B,). The unconditional
        branches of classifier-free guidance: a task index of -1 means "no task", and rows
        where ``drop_shape`` (B,) is True see the mean training shape instead of their own."""
        s = (shape - self.shape_mean) / self.shape_std
        if drop_shape is not None:
            s = s * ~drop_shape[:, None]
        cond = self.time(t.float() / self.cfg.timesteps) + self.shape(s)
        if self.task is not None and task is not None:
            cond = cond + self.task(task.clamp(min=0)) * (task >= 0)[:, None]
        return self.net(z, cond)


def guided_eps(denoiser: LatentDenoiser, z: torch.Tensor, t: torch.Tensor, shape: torch.Tensor,
               task: torch.Tensor | None, guidance: float = 1.0) -> torch.Tensor:
    """Noise prediction with classifier-free guidance: eps_u + w (eps_c - eps_u), both branches
    in one batch, where the unconditional branch drops the task when there is one, else the
    shape. w = 1 is the plain conditional prediction. t, shape and task may have one row for
    all of z (then the two branches are two groups of rows, one condition each)."""
    if guidance == 1.0:
        return denoiser(z, t, shape, task)
    two = lambda x: torch.cat([x, x])  # noqa: E731
    if task is not None:
        both = denoiser(two(z), two(t), two(shape), torch.cat([task, torch.full_like(task, -1)]))
    else:
        drop = torch.arange(2 * len(shape), device=z.device) >= len(shape)
        both = denoiser(two(z), two(t), two(shape), drop_shape=drop)
    cond, uncond = both.chunk(2)
    return uncond + guidance * (cond - uncond)


def _shared_condition(shape: torch.Tensor, task: torch.Tensor | None):
    """One row of (shape, task) when every sample has the same (one cloud: the generator's
    case), so the time, shape and FiLM projections run once per step instead of once per
    sample (about 40 % of the denoiser's cost); the rows as given otherwise."""
    if len(shape) > 1 and bool((shape == shape[:1]).all()) and (task is None or bool((task == task[:1]).all())):
        return shape[:1], None if task is None else task[:1]
    return shape, task


def make_scheduler(name: str, cfg: GraspLDMConfig):
    """A diffusers scheduler for the training schedule (linear betas, epsilon prediction)."""
    from diffusers import DDIMScheduler, DDPMScheduler, DPMSolverMultistepScheduler, UniPCMultistepScheduler

    from graspapp.errors import UnknownNameError

    common = dict(num_train_timesteps=cfg.timesteps, beta_start=cfg.beta_start, beta_end=cfg.beta_end,
                  beta_schedule="linear", prediction_type="epsilon")
    if name == "ddpm":
        return DDPMScheduler(**common, clip_sample=False)
    if name == "ddim":
        return DDIMScheduler(**common, clip_sample=False)
    if name == "dpmsolver++":
        return DPMSolverMultistepScheduler(**common, algorithm_type="dpmsolver++", solver_order=2)
    if name == "unipc":
        return UniPCMultistepScheduler(**common)
    raise UnknownNameError("sampler", name, ["ddim", "ddpm", "dpmsolver++", "unipc"])


def diffusion_loss(denoiser: LatentDenoiser, z0: torch.Tensor, shape: torch.Tensor,
                   generator: torch.Generator | None = None, task: torch.Tensor | None = None,
                   drop_shape: torch.Tensor | None = None) -> torch.Tensor:
    """The DDPM epsilon-prediction L2 loss on VAE latents z0 (B, L), standardised first
    (forward process as diffusers' ``add_noise``: z_t = sqrt(ab_t) z0 + sqrt(1 - ab_t) eps)."""
    z0 = denoiser.standardise(z0)
    ab = alphas_cumprod(denoiser.cfg).float().to(z0.device)
    t = torch.randint(0, denoiser.cfg.timesteps, (len(z0),), generator=generator).to(z0.device)
    noise = torch.randn(z0.shape, generator=generator).to(z0.device)
    a = ab[t][:, None]
    zt = a.sqrt() * z0 + (1 - a).sqrt() * noise
    return nn.functional.mse_loss(denoiser(zt, t, shape, task, drop_shape), noise)


@lru_cache(maxsize=8)
def alphas_cumprod(cfg: GraspLDMConfig) -> torch.Tensor:
    betas = torch.linspace(cfg.beta_start, cfg.beta_end, cfg.timesteps, dtype=torch.float64)
    return torch.cumprod(1.0 - betas, dim=0)


@torch.no_grad()
def ddim_sample(denoiser: LatentDenoiser, shape: torch.Tensor, steps: int = 100,
                generator: torch.Generator | None = None, task: torch.Tensor | None = None,
                guidance: float = 1.0, guidance_t_max: int | None = None) -> torch.Tensor:
    """Deterministic DDIM (eta = 0) with diffusers' "leading" timesteps, written out because
    diffusers' DDIM step costs ~19 ms of overhead per step on this CPU against 3 ms for the
    network itself; equal to ``sample_latents(..., "ddim")`` to float precision (tested)."""
    cfg = denoiser.cfg
    ab = alphas_cumprod(cfg).float()
    ts = list(range(0, cfg.timesteps, cfg.timesteps // steps))[::-1]
    z = torch.randn((len(shape), cfg.latent_dim), generator=generator).to(shape.device)
    ab = ab.to(shape.device)
    shape, task = _shared_condition(shape, task)
    for i, t in enumerate(ts):
        a_t = ab[t]
        a_prev = ab[ts[i + 1]] if i + 1 < len(ts) else torch.ones((), device=z.device)
        w = guidance if guidance_t_max is None or t < guidance_t_max else 1.0
        eps = guided_eps(denoiser, z, torch.full((len(shape),), t, device=z.device), shape, task, w)
        x0 = (z - (1 - a_t).sqrt() * eps) / a_t.sqrt()
        z = a_prev.sqrt() * x0 + (1 - a_prev).sqrt() * eps
    return denoiser.destandardise(z)


@torch.no_grad()
def sample_latents(denoiser: LatentDenoiser, shape: torch.Tensor, sampler: str = "ddim", steps: int | None = None,
                   generator: torch.Generator | None = None, task: torch.Tensor | None = None,
                   guidance: float = 1.0, guidance_t_max: int | None = None) -> torch.Tensor:
    """Reverse diffusion from N(0, I) for each row of ``shape`` (B, D) -> latents (B, L);
    guidance applies on the timesteps t < ``guidance_t_max`` (None: all), as in Kynkaanniemi
    et al. 2024 ("guidance in a limited interval")."""
    sched = make_scheduler(sampler, denoiser.cfg)
    steps = steps or {"ddpm": denoiser.cfg.timesteps, "ddim": 100}.get(sampler, 10)
    sched.set_timesteps(steps)
    z = torch.randn((len(shape), denoiser.cfg.latent_dim), generator=generator).to(shape.device)
    shape, task = _shared_condition(shape, task)
    for t in sched.timesteps:
        w = guidance if guidance_t_max is None or int(t) < guidance_t_max else 1.0
        eps = guided_eps(denoiser, z, t.expand(len(shape)), shape, task, w)
        kwargs = {"generator": generator} if sampler in ("ddpm", "ddim") else {}
        z = sched.step(eps, t, z, **kwargs).prev_sample
    return denoiser.destandardise(z)
