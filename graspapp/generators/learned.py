"""The learned generators: ``graspldm`` (latent diffusion) and ``graspvae`` (same weights,
latents drawn from the VAE prior N(0, I), no diffusion). The ``classifier`` ranker on the
same weights is ``graspapp.ranking.classifier``.

Weights are a run folder of ``graspapp train`` (``vae.*``, ``ddm.*``, optional ``task.*``
and ``classifier.*``) or the name of one shipped in ``graspapp/weights/`` (see
``list_weights()``); checkpoints are safetensors, so loading runs no pickled code.

Sampling: the cloud is subsampled to ``num_points`` (seeded), expressed about its centroid and
scaled by 0.05 m, encoded once, and every grasp decodes from its own latent; grasps come back
in the cloud's frame for the Franka hand (ACRONYM convention), with the decoder's width.

Samplers (``sampler`` option, all on the same denoiser): ``ddpm`` (1000 steps), ``ddim``
(100 steps, graspapp's own loop: equal to diffusers' DDIM and ~6x cheaper per step here),
``dpmsolver++`` and ``unipc`` (10 steps, diffusers). ``task`` = top / body / bottom uses the
task-conditioned denoiser. Classifier-free guidance of scale ``guidance`` mixes in the
prediction without the shape (ddm, card ``shape_dropout`` > 0; default ``SHAPE_GUIDANCE``) or
without the task (task model, card ``task_dropout`` > 0; default ``TASK_GUIDANCE``) where the
model learnt it; each guided step costs two network evaluations. Shape guidance applies on the
low-noise timesteps t < ``guidance_t_max`` only (default ``SHAPE_GUIDANCE_T_MAX``), task
guidance on all.

``clearance`` (m; default ``DEFAULT_CLEARANCE``, 0: off): each decoded grasp whose open
gripper comes closer than that to the observed points, or that has none between its fingers,
moves to the nearest offset along its closing axis (up to 1.5 cm) and back along its approach
(up to 3 cm) where neither holds (``graspapp.geometry.gripper.clear_of_points``); grasps with
no such offset stay as decoded. The decoder places grasps about 1 cm from where they belong,
and on real shapes most of the failures that costs are fingers that start inside the object
(docs/experiments.md). ``mirror`` (default on; needs the cloud's ``viewpoint``, which the
pipeline's camera-frame clouds carry): clear of the unseen far side as well, the seen points
reflected through the centre the view allows (``graspapp.perception.mirrored_far_side``).
``oversample`` (default ``DEFAULT_OVERSAMPLE``; 1 with ``clearance=0``, which turns the step
off): up to that many times the grasps asked for are drawn, in batches of twice the number
asked for (``OVERSAMPLE_BATCH``), until as many as were asked for are clear as decoded; those come first, then the moved
ones, then those no offset frees, each group in the order drawn. On the real shapes grasps
that needed no move hold 0.88, moved ones 0.43.

Example::

    gen = make_generator("graspldm", gripper=g, sampler="dpmsolver++")
    grasps = gen.generate(cloud, 100, seed=0)   # in the cloud's frame, for the Franka hand
"""

from __future__ import annotations

import numpy as np
import torch

from graspapp.errors import InputError
from graspapp.generators.base import GraspGenerator, register_generator
from graspapp.geometry.grasp_vector import TRANSLATION_SCALE, decode_grasps, encode_grasps
from graspapp.geometry.gripper import CLEAR, clear_of_points
from graspapp.models.checkpoint import DEFAULT_WEIGHTS, load_models, resolve_weights
from graspapp.perception.cloud import mirrored_far_side, model_input_points
from graspapp.robots import GripperSpec, load_gripper
from graspapp.types import GraspSet, Observation, PointCloud

TASKS = ("top", "body", "bottom")
SAMPLERS = ("ddpm", "ddim", "dpmsolver++", "unipc")
# The default: DPM-Solver++ with 10 steps matches DDIM-100's success (shipped weights, single
# view, median: 0.848 against 0.855 on held-out procedural objects, 0.632 against 0.620 on the
# real-shape development set; full cloud 0.912 against 0.908) at a fifth of the time
# (22 against 107 ms for 100 grasps, without the clearance step): docs/benchmarks.md.
DEFAULT_SAMPLER = "dpmsolver++"
MODEL_GRIPPER = "franka_hand"  # the gripper the shipped data and weights are for
TASK_GUIDANCE = 2.0  # classifier-free guidance scale of task sampling (README: precision by scale)
SHAPE_GUIDANCE = 3.0  # classifier-free guidance scale on the shape (README: success and EMD by scale)
SHAPE_GUIDANCE_T_MAX = 300  # ... applied on timesteps t < 300 only: as good as all 1000, at 30 % of the cost
# Decoded grasps moved 3 mm clear of the observed cloud: on the real-shape development set the
# shipped weights' single-view success goes from 0.635 to 0.725 (DPM-Solver++), 7 objects better
# and 1 worse; the pick benchmark is unchanged within its noise (docs/benchmarks.md).
DEFAULT_CLEARANCE = 0.003
# ... clear of the far side too, the seen points mirrored through the centre the view allows
# (where the cloud has a viewpoint), and twice the grasps drawn, the clear ones kept first: the
# real-shape median goes from 0.725 to 0.850, the 36 new objects' from 0.597 to 0.742 (33
# better, 0 worse), at 88 ms for 100 grasps against 38 (docs/benchmarks.md).
DEFAULT_MIRROR = True
# ... up to 4x drawn, in batches of 2x, until enough are clear: the real-shape median 0.850 ->
# 0.890 (6 better, 0 worse), the 36 new objects' 0.742 -> 0.765 (20 / 4), as much as 4x in one
# batch, whose cost the second batch adds only on views where fewer than half are clear.
DEFAULT_OVERSAMPLE = 4.0
OVERSAMPLE_BATCH = 2.0


class LatentGraspGenerator(GraspGenerator):
    slow_first_call = True
    """GraspLDM (``diffusion=True``) or GraspVAE (``diffusion=False``) on one set of weights."""

    def __init__(self, gripper: GripperSpec, weights: str = DEFAULT_WEIGHTS, sampler: str = "ddim",
                 steps: int | None = None, task: str | None = None, num_points: int = 1024, threads: int = 1,
                 diffusion: bool = True, guidance: float | None = None, guidance_t_max: int | None = None,
                 clearance: float = DEFAULT_CLEARANCE, mirror: bool = DEFAULT_MIRROR,
                 oversample: float = DEFAULT_OVERSAMPLE):
        if sampler not in SAMPLERS:
            raise InputError(f"unknown sampler '{sampler}'; choose one of {', '.join(SAMPLERS)}")
        if task is not None and task not in TASKS:
            raise InputError(f"unknown task '{task}'; choose one of {', '.join(TASKS)}")
        self.gripper, self.run = gripper, resolve_weights(weights)
        self.sampler, self.steps, self.task, self.num_points = sampler, steps, task, num_points
        self.diffusion, self.name = diffusion, "graspldm" if diffusion else "graspvae"
        torch.set_num_threads(threads)  # 1: 2 threads stalled 20-40x under load on 2 cores
        self.vae, self.card = load_models(self.run, "vae")
        self.model_gripper = load_gripper(MODEL_GRIPPER)
        self.denoiser, card = load_models(self.run, "task" if task else "ddm") if diffusion else (None, {})
        # classifier-free guidance on the task (task model) or on the shape (ddm), where that
        # model also learnt the prediction without it
        key, stage, w, t_max = (("task_dropout", "task", TASK_GUIDANCE, None) if task else
                                ("shape_dropout", "ddm", SHAPE_GUIDANCE, SHAPE_GUIDANCE_T_MAX))
        learnt = card.get("config", {}).get(key, 0.0) > 0
        if guidance is not None and not (np.isfinite(guidance) and guidance >= 0):
            raise InputError(f"guidance must be a number >= 0 (1: none), got {guidance}")
        if guidance is not None and guidance != 1.0 and not learnt:
            raise InputError(f"guidance needs a {stage} model trained with {key} > 0; retrain it with "
                             f"`graspapp train {stage} --set {key}=0.1` or drop guidance")
        if guidance_t_max is not None and not (isinstance(guidance_t_max, int) and guidance_t_max > 0):
            raise InputError(f"guidance_t_max must be a positive whole number of timesteps, got {guidance_t_max}")
        self.guidance = guidance if guidance is not None else (w if learnt else 1.0)
        self.guidance_t_max = guidance_t_max if guidance_t_max is not None else t_max
        if not (np.isfinite(clearance) and 0 <= clearance <= 0.01):
            raise InputError(f"clearance must be 0 (off) to 0.01 m, got {clearance}")
        self.clearance, self.mirror = float(clearance), bool(mirror)
        if not (np.isfinite(oversample) and 1 <= oversample <= 8):
            raise InputError(f"oversample must be 1 (off) to 8, got {oversample}")
        # oversampling orders by the clearance step's states: clearance=0 (the generator as trained) turns both off
        self.oversample = float(oversample) if self.clearance else 1.0

    def _obstacles(self, points: np.ndarray, viewpoint: np.ndarray | None) -> np.ndarray:
        """What decoded grasps are cleared of: the observed ``points``, and with ``mirror`` and a
        ``viewpoint`` their mirrored far side too (same frame)."""
        if self.clearance and self.mirror and viewpoint is not None:
            return np.r_[points, mirrored_far_side(points, viewpoint)]
        return points

    def _cleared(self, poses: np.ndarray, obstacles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Decoded poses moved clear of ``obstacles`` (same frame), if ``clearance``. -> (poses,
        ``clear_of_points`` state)."""
        if not self.clearance:
            return poses, np.full(len(poses), CLEAR)
        return clear_of_points(poses, obstacles, self.model_gripper, self.clearance)

    def _latents(self, shape: torch.Tensor, g: torch.Generator) -> torch.Tensor:
        """Latents (K, L) for the K rows of ``shape``: the sampler's, or N(0, I) for GraspVAE."""
        from graspapp.models.graspldm import ddim_sample, sample_latents
        task = torch.full((len(shape),), TASKS.index(self.task)) if self.task else None
        if not self.diffusion:
            return torch.randn((len(shape), self.vae.cfg.latent_dim), generator=g)
        if self.sampler == "ddim":
            return ddim_sample(self.denoiser, shape, self.steps or 100, generator=g, task=task, guidance=self.guidance,
                               guidance_t_max=self.guidance_t_max)
        return sample_latents(self.denoiser, shape, self.sampler, self.steps, generator=g, task=task,
                              guidance=self.guidance, guidance_t_max=self.guidance_t_max)

    def _shape(self, pts: np.ndarray) -> tuple[torch.Tensor, np.ndarray]:
        centroid = pts.mean(axis=0)
        with torch.no_grad():
            return self.vae.encode_shape(torch.as_tensor((pts - centroid) / TRANSLATION_SCALE,
                                                         dtype=torch.float32)[None]), centroid

    def reconstruct(self, cloud: PointCloud, poses: np.ndarray, widths: np.ndarray, *, seed: int) -> GraspSet:
        """Known grasps (N, 4, 4) in the cloud's frame, model gripper, with their widths (N,)
        (NaN: unknown) -> the VAE's decoding of their posterior means: what the decoder can
        reach on this cloud, the ceiling of any sampler's success (``eval success``'s
        ``graspvae:recon``)."""
        pts = model_input_points(cloud, self.num_points, seed)
        shape, centroid = self._shape(pts)
        v = torch.as_tensor(encode_grasps(poses, centroid, self.vae.cfg.grasp_origin), dtype=torch.float32)
        shape = shape.expand(len(v), -1)
        with torch.no_grad():
            mu, _ = self.vae.encode(v, shape, torch.as_tensor(widths, dtype=torch.float32))
            out, width = self.vae.decode(mu, shape)
        return GraspSet(self._cleared(decode_grasps(out.double().numpy(), centroid, self.vae.cfg.grasp_origin),
                                      self._obstacles(pts, cloud.viewpoint))[0],
                        np.clip(width.double().numpy(), 0.0, self.model_gripper.max_width), np.ones(len(v)),
                        cloud.frame, MODEL_GRIPPER)

    def generate(self, cloud: PointCloud, num_grasps: int, *, seed: int,
                 observation: Observation | None = None) -> GraspSet:
        # Regions (top / body / bottom) are along +z of the frame the model sees, so a
        # camera-frame cloud is turned upright with the observation's camera orientation.
        R_up = np.eye(3)
        if self.task is not None and cloud.frame == "camera":
            if observation is None:
                raise InputError("task-conditioned grasps need to know which way is up: pass the observation "
                                 "(its camera pose) or give the cloud in a z-up frame")
            R_up = observation.T_world_cam[:3, :3]
        T_cloud_up = np.eye(4)
        T_cloud_up[:3, :3] = R_up.T
        up = cloud.transformed(np.linalg.inv(T_cloud_up), "up")   # its viewpoint too
        pts = model_input_points(up, self.num_points, seed)
        shape, centroid = self._shape(pts)
        g = torch.Generator().manual_seed(seed)
        cap = int(np.ceil(self.oversample * num_grasps))
        batch = int(np.ceil(min(self.oversample, OVERSAMPLE_BATCH) * num_grasps))
        obstacles = self._obstacles(pts, up.viewpoint)
        poses, widths, state = np.zeros((0, 4, 4)), np.zeros(0), np.zeros(0, int)
        while len(state) < cap and (state == CLEAR).sum() < num_grasps:   # until enough are clear as decoded
            shapes = shape.expand(min(batch, cap - len(state)), -1)
            with torch.no_grad():
                v, width = self.vae.decode(self._latents(shapes, g), shapes)
            p, s = self._cleared(decode_grasps(v.double().numpy(), centroid, self.vae.cfg.grasp_origin), obstacles)
            poses, widths, state = np.r_[poses, p], np.r_[widths, width.double().numpy()], np.r_[state, s]
        keep = np.argsort(state, kind="stable")[:num_grasps] if len(state) > num_grasps else slice(None)  # clear first
        poses, widths = poses[keep], np.clip(widths[keep], 0.0, self.model_gripper.max_width)
        grasps = GraspSet(poses, widths, np.ones(num_grasps), cloud.frame, MODEL_GRIPPER)
        return grasps.transformed(T_cloud_up, cloud.frame)


@register_generator("graspldm")
def _graspldm(gripper: GripperSpec, weights: str = DEFAULT_WEIGHTS, sampler: str = DEFAULT_SAMPLER,
              steps: int | None = None,
              task: str | None = None, guidance: float | None = None, guidance_t_max: int | None = None,
              num_points: int = 1024, threads: int = 1, clearance: float = DEFAULT_CLEARANCE,
              mirror: bool = DEFAULT_MIRROR, oversample: float = DEFAULT_OVERSAMPLE) -> LatentGraspGenerator:
    return LatentGraspGenerator(gripper, weights, sampler, steps, task, num_points, threads, diffusion=True,
                                guidance=guidance, guidance_t_max=guidance_t_max, clearance=clearance, mirror=mirror,
                                oversample=oversample)


@register_generator("graspvae")
def _graspvae(gripper: GripperSpec, weights: str = DEFAULT_WEIGHTS, num_points: int = 1024,
              threads: int = 1, clearance: float = DEFAULT_CLEARANCE, mirror: bool = DEFAULT_MIRROR,
              oversample: float = DEFAULT_OVERSAMPLE) -> LatentGraspGenerator:
    return LatentGraspGenerator(gripper, weights, num_points=num_points, threads=threads, diffusion=False,
                                clearance=clearance, mirror=mirror, oversample=oversample)
