"""The four training stages of graspapp's GraspLDM, on the data engine's output.

- ``vae``: PVCNN shape encoder + FiLM grasp VAE on successful grasps: MSE on the normalised
  [t, mrp] (weights 1, 1, summed over the six numbers) plus the width's (in 0.02 m units,
  where the data has it), KL weighted ``kl_start`` -> ``kl_end`` linearly over the first
  ``kl_anneal`` of training, then held.
- ``ddm``: the latent denoiser, VAE frozen, on *sampled* latents z = mu + sigma * eps of the
  VAE's encoder. The frozen encoder's outputs are cached once per run
  (``cache_clouds`` augmented clouds per object, ``RUN/<stage>_cache.safetensors``), so a
  step costs only the small denoiser.
- ``task``: the same denoiser with a region embedding (top / body / bottom), VAE frozen;
  its cache rotates clouds about +z only so "top" keeps its meaning.
- ``classifier``: :class:`graspapp.models.classifier.GraspClassifier` on half successes,
  half physics failures per cloud, of which ``synthetic_negatives`` of the successes are
  turned into synthetic failures (pushed 3-11 cm along or against the approach axis, some
  also rotated 20-60 degrees), as the authors did. With ``generated_grasps`` > 0 it also
  learns from the run's own GraspLDM samples (DDIM-100, on every rendered view or on 4 full
  clouds per object), each tested once in the physics test and cached per object in
  ``RUN/classifier_generated/`` (resumable): the grasps it will rank at run time, with
  their real failure modes (GraspGen's on-generator data).

Example::

    cfg = load_config(TrainConfig, "configs/train.toml")
    train_stage(cfg, "vae", Path("runs/single"))
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
import trimesh
from safetensors import safe_open
from safetensors.torch import load_file, save_file
from scipy.spatial.transform import Rotation
from torch import nn

from graspapp.config import to_dict
from graspapp.errors import ConfigError, InputError
from graspapp.geometry.grasp_vector import TRANSLATION_SCALE
from graspapp.models.checkpoint import NUM_TASKS, file_sha256, load_part, model_config_from, resolve_weights
from graspapp.models.classifier import GraspClassifier, gripper_points
from graspapp.models.graspldm import WIDTH_SCALE, GraspLDMConfig, GraspVAE, LatentDenoiser, diffusion_loss
from graspapp.training.datasets import GraspDataset
from graspapp.training.trainer import fit, pick_device

STAGES = ("vae", "ddm", "task", "classifier")
DIFFUSION_FIELDS = ("timesteps", "beta_start", "beta_end", "denoiser", "denoiser_width", "denoiser_blocks",
                    "denoiser_channels")


@dataclass
class StageConfig:
    steps: int = 1000
    lr: float = 1e-3
    batch: int = 8                  # clouds per step (vae, classifier) or latents per step (ddm, task)
    grasps_per_object: int = 32     # grasps drawn per cloud
    grad_clip: float = 0.5
    ema: float = 0.99
    log_every: int = 25
    save_every: int = 250


@dataclass
class TrainConfig:
    data: str = "~/.cache/graspapp/datasets/default-v3"
    splits: str = ""                # a splits JSON (default DATA/splits.json), e.g. ACRONYM's splits/mug.json
    families: list[str] = field(default_factory=list)  # train on these categories of the split only; "primitive":
                                    # the data engine's primitive families (the curriculum's first stage)
    view: str = "single"            # "single": rendered partial views (graspapp data render); "full": mesh surface
    num_points: int = 1024
    seed: int = 0
    threads: int = 2                # torch CPU threads while training
    device: str = "auto"            # auto: CUDA when present
    model: GraspLDMConfig = field(default_factory=GraspLDMConfig)
    kl_start: float = 1e-7
    kl_end: float = 0.1
    kl_anneal: float = 0.5          # fraction of the VAE steps over which the KL weight rises
    width_weight: float = 1.0
    cache_clouds: int = 16
    ddm_latents: str = "sample"     # the diffusion stages learn z = mu + sigma * eps ("sample", the paper) or mu ("mean")
    standardise_latents: bool = False  # True: diffusion on latents scaled to unit variance per dimension
    vae_init: str = ""              # vae: start from these VAE weights (shipped name or run), e.g. graspldm_single
    classifier_crop: int = 96
    synthetic_negatives: float = 0.25
    generated_grasps: int = 0       # classifier: grasps per view from this run's own GraspLDM, physics-labelled (0: off)
    generated_fraction: float = 0.25  # classifier: share of each cloud's grasps taken from those
    task_dropout: float = 0.1       # task model: share of latents trained without their region (classifier-free guidance)
    shape_dropout: float = 0.1      # ddm: share of latents trained without their shape (classifier-free guidance)
    vae: StageConfig = field(default_factory=lambda: StageConfig(steps=3000))
    ddm: StageConfig = field(default_factory=lambda: StageConfig(steps=6000, batch=512, ema=0.999))
    task: StageConfig = field(default_factory=lambda: StageConfig(steps=4000, batch=512, ema=0.999))
    classifier: StageConfig = field(default_factory=lambda: StageConfig(steps=2000, grasps_per_object=32))


# ---------------------------------------------------------------------------------------------
# objectives


class VAEObjective(nn.Module):
    def __init__(self, vae: GraspVAE, cfg: TrainConfig, steps: int):
        super().__init__()
        self.model, self.cfg, self.steps = vae, cfg, steps

    def kl_weight(self, step: int) -> float:
        c = self.cfg
        f = min(1.0, step / max(1.0, c.kl_anneal * self.steps))
        return c.kl_start + (c.kl_end - c.kl_start) * f

    def forward(self, batch: dict, step: int):
        vae = self.model
        B, G, _ = batch["grasps"].shape
        shape = vae.encode_shape(batch["points"]).repeat_interleave(G, dim=0)
        g = batch["grasps"].reshape(B * G, 6)
        w_true = batch["widths"].reshape(-1)
        mu, logvar = vae.encode(g, shape, w_true)
        z = mu + (0.5 * logvar).exp() * torch.randn_like(mu)
        rec, width = vae.decode(z, shape)
        recon = ((rec - g) ** 2).sum(1).mean()
        kl = (-0.5 * (1 + logvar - mu ** 2 - logvar.exp()).sum(1)).mean()
        known = torch.isfinite(w_true)
        # squared error in the latent's width units (0.02 m), like the pose's six numbers
        width_se = (((width[known] - w_true[known]) / WIDTH_SCALE) ** 2).mean() if known.any() else rec.new_zeros(())
        kw = self.kl_weight(step)
        loss = recon + kw * kl + self.cfg.width_weight * width_se
        width_cm = (width[known] - w_true[known]).abs().mean().item() * 100 if known.any() else float("nan")
        return loss, {"recon": recon.item(), "kl": kl.item(), "width_err_cm": width_cm, "kl_weight": kw}


class DDMObjective(nn.Module):
    def __init__(self, denoiser: LatentDenoiser, latents: str = "sample"):
        super().__init__()
        self.model, self.latents = denoiser, latents

    def forward(self, batch: dict, step: int):
        z = batch["mu"]
        if self.latents == "sample":
            z = z + (0.5 * batch["logvar"]).exp() * torch.randn_like(z)
        loss = diffusion_loss(self.model, z, batch["shape"], task=batch.get("task"), drop_shape=batch.get("drop_shape"))
        return loss, {}


class ClassifierObjective(nn.Module):
    def __init__(self, clf: GraspClassifier):
        super().__init__()
        self.model = clf

    def forward(self, batch: dict, step: int):
        logits = self.model(batch["points"], batch["poses"])
        y = batch["label"]
        loss = nn.functional.binary_cross_entropy_with_logits(logits, y)
        acc = ((logits > 0).float() == y).float().mean()
        return loss, {"accuracy": acc.item()}


# ---------------------------------------------------------------------------------------------
# batches


def _collate(ds: GraspDataset, step: int, rank: int, seed: int, n: int) -> dict:
    rng = np.random.default_rng([seed, rank, step])
    ds.rng = rng
    items = [ds[int(i)] for i in rng.integers(0, len(ds), n)]
    return {k: torch.from_numpy(np.stack([it[k] for it in items])) for k in items[0]}


def synthetic_negatives(poses: np.ndarray, label: np.ndarray, fraction: float, rng: np.random.Generator):
    """Turn ``fraction`` of the successful grasps into failures: pushed 3-11 cm along or
    against the approach axis (+z), half of them also rotated 20-60 degrees."""
    pos = np.flatnonzero(label > 0.5)
    pick = pos[rng.random(len(pos)) < fraction]
    if len(pick) == 0:
        return poses, label
    poses, label = poses.copy(), label.copy()
    shift = rng.uniform(0.03, 0.11, len(pick)) * rng.choice([-1.0, 1.0], len(pick))
    poses[pick, :3, 3] += poses[pick, :3, 2] * shift[:, None]
    rot = pick[rng.random(len(pick)) < 0.5]
    if len(rot):
        axes = rng.normal(size=(len(rot), 3))
        axes /= np.linalg.norm(axes, axis=1, keepdims=True)
        dR = Rotation.from_rotvec(axes * np.deg2rad(rng.uniform(20, 60, len(rot)))[:, None]).as_matrix()
        poses[rot, :3, :3] = poses[rot, :3, :3] @ dR
    label[pick] = 0.0
    return poses, label


# ---------------------------------------------------------------------------------------------
# latent cache for the diffusion stages


@torch.no_grad()
def build_latent_cache(vae: GraspVAE, ds: GraspDataset, clouds: int, grasps: int, seed: int, device) -> dict:
    """For every object, ``clouds`` augmented clouds: shape latent, the grasps' posterior
    (mu, logvar) and their regions."""
    vae.eval().to(device)
    out = {"shape": [], "mu": [], "logvar": [], "task": []}
    for i in range(len(ds)):
        for k in range(clouds):
            ds.rng = np.random.default_rng([seed, 7, i, k])
            it = ds[i]
            shape = vae.encode_shape(torch.from_numpy(it["points"])[None].to(device))
            mu, logvar = vae.encode(torch.from_numpy(it["grasps"]).to(device), shape.expand(grasps, -1),
                                    torch.from_numpy(it["widths"]).to(device))
            out["shape"].append(shape[0].cpu())
            out["mu"].append(mu.cpu())
            out["logvar"].append(logvar.cpu())
            out["task"].append(torch.from_numpy(it["regions"]))
        if (i + 1) % 50 == 0 or i + 1 == len(ds):
            print(f"[cache] {i + 1}/{len(ds)} objects", file=sys.stderr, flush=True)
    return {k: torch.stack(v).contiguous() for k, v in out.items()}


def _cache_matches(cache: Path, vae: Path, vae_id: str) -> bool:
    """Whether a latent cache was made with this VAE: the SHA-256 it records, or, for a cache
    from before it was recorded, whether it is newer than the VAE weights."""
    with safe_open(cache, "pt") as f:
        made_with = (f.metadata() or {}).get("vae_sha256")
    return made_with == vae_id if made_with else cache.stat().st_mtime >= vae.stat().st_mtime


def _latent_batch(cache: dict, step: int, rank: int, seed: int, n: int, task_dropout: float | None = None,
                  shape_dropout: float = 0.0) -> dict:
    """n cached latents; with their regions (a share ``task_dropout`` set to -1, "no task")
    unless ``task_dropout`` is None; a share ``shape_dropout`` flagged to train without their shape."""
    g = torch.Generator().manual_seed(int(np.random.default_rng([seed, rank, step]).integers(2**62)))
    M, G = cache["mu"].shape[:2]
    m = torch.randint(0, M, (n,), generator=g)
    j = torch.randint(0, G, (n,), generator=g)
    batch = {"shape": cache["shape"][m], "mu": cache["mu"][m, j], "logvar": cache["logvar"][m, j]}
    if task_dropout is not None:
        task = cache["task"][m, j].long()
        batch["task"] = torch.where(torch.rand(n, generator=g) < task_dropout, -1, task)
    if shape_dropout > 0:
        batch["drop_shape"] = torch.rand(n, generator=g) < shape_dropout
    return batch


# ---------------------------------------------------------------------------------------------
# the generator's own samples, physics-labelled, for the classifier


GENERATED_FULL_CLOUDS = 4


def _generated_clouds(ds: GraspDataset, i: int, seed: int) -> list[np.ndarray]:
    if ds.view == "single":
        v = ds.views[i]
        return [v[f"points_{k}"] for k in range(len(v["T_obj_cam"]))]
    rng = np.random.default_rng([seed, 11, i])
    return [trimesh.sample.sample_surface(ds.meshes[i], ds.num_points, seed=int(rng.integers(2**31)))[0]
            for _ in range(GENERATED_FULL_CLOUDS)]


def _label_generated(args) -> tuple[np.ndarray, np.ndarray]:
    """One object: the run's GraspLDM on each cloud, every grasp physics-tested."""
    from graspapp.data.acronym import read_acronym
    from graspapp.generators.learned import LatentGraspGenerator
    from graspapp.robots import load_gripper
    from graspapp.labeller import GraspObject, GraspTester
    from graspapp.types import PointCloud
    run, h5, clouds, grasps, seed = args
    torch.set_num_threads(1)
    rec = read_acronym(h5)
    gripper = load_gripper("franka_hand")
    gen = LatentGraspGenerator(gripper, weights=run)
    poses, success = [], []
    with GraspTester(gripper, GraspObject.from_record(rec)) as tester:
        for k, pts in enumerate(clouds):
            gs = gen.generate(PointCloud(np.asarray(pts, dtype=np.float64), "object"), grasps, seed=seed * 1000 + k)
            poses.append(gs.poses)
            success.append([tester.test(T).success for T in gs.poses])
    return np.stack(poses).astype(np.float32), np.array(success, dtype=np.float32)


def build_generated(run: Path, ds: GraspDataset, grasps: int, seed: int, workers: int) -> dict:
    """{"poses": (objects, clouds, grasps, 4, 4), "success": ...}; one npz per object in
    ``RUN/classifier_generated/``, so an interrupted run resumes (delete the folder after
    retraining the run's DDM)."""
    import multiprocessing as mp
    if not (run / "ddm.safetensors").exists():
        raise InputError(f"generated_grasps needs this run's GraspLDM; train it first (graspapp train ddm --out {run})")
    folder, files = run / "classifier_generated", ds.files
    folder.mkdir(exist_ok=True)
    todo = [i for i in range(len(files)) if not (folder / f"{files[i].stem}.npz").exists()]
    jobs = [(str(run), str(files[i]), _generated_clouds(ds, i, seed), grasps, seed) for i in todo]
    with mp.get_context("spawn").Pool(max(1, workers)) as pool:
        for n, (i, (poses, success)) in enumerate(zip(todo, pool.imap(_label_generated, jobs)), 1):
            np.savez(folder / f"{files[i].stem}.npz", poses=poses, success=success)
            if n % 25 == 0 or n == len(todo):
                print(f"[generated] {n}/{len(todo)} objects labelled", file=sys.stderr, flush=True)
    arrays = [np.load(folder / f"{f.stem}.npz") for f in files]
    if any(a["poses"].shape[1] != grasps for a in arrays):
        raise InputError(f"'{folder}' holds another number of grasps per view than generated_grasps = {grasps}; "
                         "delete it to relabel")
    K = min(len(a["poses"]) for a in arrays)
    return {key: np.stack([a[key][:K] for a in arrays]) for key in ("poses", "success")}


# ---------------------------------------------------------------------------------------------
# entry point


def train_stage(cfg: TrainConfig, stage: str, run: Path) -> dict:
    if stage not in STAGES:
        raise ConfigError(f"unknown training stage '{stage}'; choose one of {', '.join(STAGES)}")
    if cfg.view not in ("single", "full"):
        raise ConfigError(f"view must be 'single' or 'full', got '{cfg.view}'")
    data = Path(cfg.data).expanduser()
    # which objects of the train split every stage reads
    subset = dict(splits=Path(cfg.splits).expanduser() if cfg.splits else None, families=cfg.families)
    if cfg.view == "single" and not (data / "views").is_dir():
        raise InputError(f"'{data}' has no views/; run `graspapp data render {data}` first or set view = \"full\"")
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    device = pick_device(cfg.device)
    sc: StageConfig = getattr(cfg, stage)
    meta = {"config": to_dict(cfg), "model": to_dict(cfg.model), "data": str(data), "view": cfg.view}
    manifest = data / "manifest.json"
    if manifest.exists():
        objects = json.loads(manifest.read_text())
        meta["dataset"] = {"objects": len(objects), "grasps": sum(o.get("grasps", 0) for o in objects)}
    common = dict(steps=sc.steps, lr=sc.lr, grad_clip=sc.grad_clip, ema=sc.ema, log_every=sc.log_every,
                  save_every=sc.save_every, device=device, seed=cfg.seed)

    if stage == "vae":
        ds = GraspDataset(data, "train", cfg.view, cfg.num_points, sc.grasps_per_object, seed=cfg.seed,
                          **subset, origin=cfg.model.grasp_origin)
        meta["train_objects"] = len(ds)
        vae = GraspVAE(cfg.model)
        if cfg.vae_init:  # a warm start (docs/experiments.md 2026-12-21: fits new data that from scratch underfits)
            src_dir = resolve_weights(cfg.vae_init)
            src, card = load_part(src_dir, "vae")
            theirs, ours = to_dict(model_config_from(card)), to_dict(cfg.model)
            differ = [k for k in ours if k not in DIFFUSION_FIELDS and theirs[k] != ours[k]]
            if differ:
                raise ConfigError(f"vae_init '{cfg.vae_init}' has another VAE: " + ", ".join(
                    f"model.{k} {theirs[k]} (config: {ours[k]})" for k in differ) + "; set them to match or drop vae_init")
            vae.load_state_dict(src.state_dict())
            meta["vae_init"] = {"weights": cfg.vae_init, "sha256": file_sha256(src_dir / "vae.safetensors")}
        objective = VAEObjective(vae, cfg, sc.steps)
        return fit(objective, lambda s, r: _collate(ds, s, r, cfg.seed, sc.batch), run, stage, meta=meta, **common)

    if stage in ("ddm", "task"):
        if cfg.ddm_latents not in ("sample", "mean"):
            raise ConfigError(f"ddm_latents must be 'sample' or 'mean', got '{cfg.ddm_latents}'")
        vae, vae_card = load_part(run, "vae")  # refuses an unfinished VAE
        vae.to(device)
        # the VAE's fields from its card (the denoiser must match the VAE it samples for),
        # the diffusion and denoiser fields from this config
        own = {k: v for k, v in to_dict(cfg.model).items() if k in DIFFUSION_FIELDS}
        mcfg = model_config_from({"model": {**vae_card["model"], **own}})
        meta["model"] = to_dict(mcfg)
        cache_path = run / f"{stage}_cache.safetensors"
        # the latents, and the denoiser trained on them, belong to one VAE
        vae_path = run / "vae.safetensors"
        vae_id = file_sha256(vae_path)
        if cache_path.exists():
            if not _cache_matches(cache_path, vae_path, vae_id):
                raise InputError(f"the {stage} files in '{run}' were made with another VAE; delete {run}/{stage}_* and "
                                 f"{run}/{stage}.* to train the {stage} model on this one")
            cache = load_file(cache_path)
        else:
            ds = GraspDataset(data, "train", cfg.view, cfg.num_points, sc.grasps_per_object, seed=cfg.seed,
                              rotation="z" if stage == "task" else "sphere", **subset, origin=mcfg.grasp_origin)
            cache = build_latent_cache(vae, ds, cfg.cache_clouds, sc.grasps_per_object, cfg.seed, device)
            save_file(cache, cache_path, metadata={"vae_sha256": vae_id})
        if stage == "task" and (cache["task"] < 0).any():
            raise InputError(f"'{data}' lacks grasps/regions labels; the task model needs the data engine's output")
        meta["train_latents"] = int(cache["mu"].shape[0] * cache["mu"].shape[1])
        den = LatentDenoiser(mcfg, num_tasks=NUM_TASKS if stage == "task" else 0)
        den.shape_mean.copy_(cache["shape"].mean(0))
        den.shape_std.copy_(cache["shape"].std(0).clamp_min(1e-6))
        if cfg.standardise_latents:  # the statistics of the latents it trains on (samples: mu + sigma eps)
            mu, var = cache["mu"].flatten(0, -2), cache["logvar"].flatten(0, -2).exp()
            den.latent_mean.copy_(mu.mean(0))
            den.latent_std.copy_((mu.var(0) + (var.mean(0) if cfg.ddm_latents == "sample" else 0)).sqrt().clamp_min(1e-6))
        task_dropout, shape_dropout = (cfg.task_dropout, 0.0) if stage == "task" else (None, cfg.shape_dropout)
        return fit(DDMObjective(den, cfg.ddm_latents),
                   lambda s, r: _latent_batch(cache, s, r, cfg.seed, sc.batch, task_dropout, shape_dropout),
                   run, stage, meta=meta, **common)

    from graspapp.robots import load_gripper
    ds = GraspDataset(data, "train", cfg.view, cfg.num_points, sc.grasps_per_object, seed=cfg.seed,
                      positive_fraction=0.5, **subset)
    meta["train_objects"] = len(ds)
    if cfg.generated_grasps > 0:
        ds.generated = build_generated(run, ds, cfg.generated_grasps, cfg.seed, cfg.threads)
        ds.generated_fraction = cfg.generated_fraction
        meta["generated"] = {"grasps": int(ds.generated["success"].size),
                             "positive_rate": float(ds.generated["success"].mean())}
    meta["classifier"] = {"crop": cfg.classifier_crop, "gripper": "franka_hand"}
    clf = GraspClassifier(gripper_points(load_gripper("franka_hand")), crop=cfg.classifier_crop)

    def batch_fn(step: int, rank: int) -> dict:
        b = _collate(ds, step, rank, cfg.seed, sc.batch)
        rng = np.random.default_rng([cfg.seed, rank, step, 1])
        poses, labels = [], []
        for p, y in zip(b["poses"].numpy(), b["success"].numpy()):
            p2, y2 = synthetic_negatives(p.astype(np.float64), y, cfg.synthetic_negatives, rng)
            poses.append(p2)
            labels.append(y2)
        return {"points": b["points"] * TRANSLATION_SCALE, "poses": torch.tensor(np.stack(poses), dtype=torch.float32),
                "label": torch.tensor(np.stack(labels), dtype=torch.float32)}

    return fit(ClassifierObjective(clf), batch_fn, run, stage, meta=meta, **common)
