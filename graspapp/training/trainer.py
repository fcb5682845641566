"""The training loop shared by every stage: resume, EMA, LR steps, clipping, CSV, PNG, DDP.

A stage is an ``objective`` module whose ``forward(batch, step)`` returns ``(loss, metrics)``
and whose ``model`` attribute is what gets saved. ``fit`` trains it for ``steps``:

- Adam, learning rate x0.1 at 1/3 and 2/3 of the steps; gradient-norm clipping;
- an exponential moving average of the weights (``torch.optim.swa_utils``): the averaged
  weights are what ``RUN/<stage>.safetensors`` holds and what every loader reads;
- ``RUN/<stage>_state.pt`` (raw weights, EMA, optimiser, step; loaded with
  ``weights_only=True``) every ``save_every`` steps: an interrupted run resumes there, and
  the per-step seeds make the resumed run draw the same batches and noise;
- ``RUN/<stage>_metrics.csv`` and ``RUN/<stage>_loss.png``; ``RUN/<stage>.json`` holds the
  resolved config, the step count, wall time and the data it saw (the model card's facts);
- under ``torchrun`` (``WORLD_SIZE`` > 1) the objective is wrapped in DDP (NCCL on GPUs,
  gloo on CPUs), each rank draws its own batches and rank 0 writes.

Example::

    fit(objective, batch_fn, run_dir, "vae", steps=3000, lr=1e-3, meta={...})
"""

from __future__ import annotations

import csv
import json
import os
import sys
import time
from pathlib import Path

import torch
from safetensors.torch import save_file
from torch import nn
from torch.optim.swa_utils import AveragedModel, get_ema_multi_avg_fn

from graspapp.models.checkpoint import file_sha256


def distributed() -> tuple[int, int]:
    """(rank, world size); initialises the process group under torchrun."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world == 1:
        return 0, 1
    import torch.distributed as dist
    if not dist.is_initialized():
        dist.init_process_group("nccl" if torch.cuda.is_available() else "gloo")
    return dist.get_rank(), world


def pick_device(name: str) -> torch.device:
    if name == "auto":
        if torch.cuda.is_available():
            return torch.device("cuda", int(os.environ.get("LOCAL_RANK", "0")))
        return torch.device("cpu")
    return torch.device(name)


def lr_at(step: int, steps: int, lr: float) -> float:
    return lr * 0.1 ** ((step >= steps / 3) + (step >= 2 * steps / 3))


def fit(objective: nn.Module, batch_fn, run: Path, stage: str, *, steps: int, lr: float, grad_clip: float,
        ema: float, meta: dict, log_every: int = 25, save_every: int = 250, device=torch.device("cpu"),
        seed: int = 0) -> dict:
    """Train ``objective`` (resuming from ``run``); returns the final metrics row."""
    rank, world = distributed()
    run.mkdir(parents=True, exist_ok=True)
    objective.to(device)
    model = objective.model
    averaged = AveragedModel(model, multi_avg_fn=get_ema_multi_avg_fn(ema), use_buffers=True)
    params = [p for p in objective.parameters() if p.requires_grad]
    opt = torch.optim.Adam(params, lr=lr)
    state_path, csv_path = run / f"{stage}_state.pt", run / f"{stage}_metrics.csv"
    start, wall0 = 0, 0.0
    if state_path.exists():
        st = torch.load(state_path, map_location=device, weights_only=True)
        model.load_state_dict(st["model"])
        averaged.load_state_dict(st["ema"])
        opt.load_state_dict(st["optim"])
        start, wall0 = int(st["step"]), float(st["wall_s"])
        _truncate_csv(csv_path, start)  # rows logged after the last checkpoint are redone
        if rank == 0:
            print(f"[{stage}] resuming at step {start}/{steps}", file=sys.stderr, flush=True)
    step_obj = objective
    if world > 1:
        step_obj = nn.parallel.DistributedDataParallel(objective, device_ids=[device.index] if device.type == "cuda" else None)
    t0, last = time.time(), {}

    def save(step: int) -> None:
        if rank != 0:
            return
        wall = wall0 + time.time() - t0
        tmp = state_path.with_suffix(".tmp")
        torch.save({"model": model.state_dict(), "ema": averaged.state_dict(), "optim": opt.state_dict(),
                    "step": step, "wall_s": wall}, tmp)
        tmp.replace(state_path)
        # weights, then the card naming their hash, each written whole and renamed into place:
        # a crash leaves the previous pair, or new weights the old card's hash does not match
        weights = {k: v.detach().cpu().contiguous() for k, v in averaged.module.state_dict().items()}
        wtmp = run / f".{stage}.safetensors.tmp"
        save_file(weights, wtmp)
        digest = file_sha256(wtmp)
        card = dict(meta, stage=stage, steps_done=step, steps=steps, wall_s=round(wall, 1), world_size=world,
                    device=str(device), final=last, weights_sha256=digest)
        ctmp = run / f".{stage}.json.tmp"
        ctmp.write_text(json.dumps(card, indent=1, default=str))
        wtmp.replace(run / f"{stage}.safetensors")
        ctmp.replace(run / f"{stage}.json")
        plot_metrics(csv_path, run / f"{stage}_loss.png", stage)

    objective.train()
    for step in range(start, steps):
        for g in opt.param_groups:
            g["lr"] = lr_at(step, steps, lr)
        torch.manual_seed(seed * 1_000_003 + rank * 7919 + step)  # noise draws: a resumed run repeats them
        batch = {k: v.to(device) if torch.is_tensor(v) else v for k, v in batch_fn(step, rank).items()}
        loss, metrics = step_obj(batch, step)
        if not torch.isfinite(loss):
            raise FloatingPointError(f"{stage}: loss is {loss.item()} at step {step}; lower the learning rate "
                                     f"or check the data (resume restarts from the last checkpoint)")
        opt.zero_grad(set_to_none=True)
        loss.backward()
        gnorm = nn.utils.clip_grad_norm_(params, grad_clip)
        opt.step()
        averaged.update_parameters(model)
        if (step + 1) % log_every == 0 or step + 1 == steps:
            last = {"step": step + 1, "loss": round(loss.item(), 6), "grad_norm": round(gnorm.item(), 4),
                    "lr": opt.param_groups[0]["lr"], **{k: round(float(v), 6) for k, v in metrics.items()}}
            if rank == 0:
                _append_csv(csv_path, last)
                el = time.time() - t0
                eta = el / (step + 1 - start) * (steps - step - 1)
                shown = " ".join(f"{k} {v:.4g}" for k, v in last.items() if k not in ("step", "lr"))
                print(f"[{stage} {step + 1}/{steps}] {shown}  ({el:.0f} s, ETA {eta:.0f} s)", file=sys.stderr, flush=True)
        if (step + 1) % save_every == 0 or step + 1 == steps:
            save(step + 1)
    if start >= steps:
        print(f"[{stage}] already trained ({start} steps); delete {state_path} to retrain", file=sys.stderr)
        last = json.loads((run / f"{stage}.json").read_text()).get("final", {})
    return last


def _truncate_csv(path: Path, step: int) -> None:
    if path.exists():
        with path.open() as f:
            rows = [r for r in csv.DictReader(f) if int(r["step"]) <= step]
        path.unlink()
        for r in rows:
            _append_csv(path, r)


def _append_csv(path: Path, row: dict) -> None:
    new = not path.exists()
    with path.open("a", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(row))
        if new:
            w.writeheader()
        w.writerow(row)


def plot_metrics(csv_path: Path, png: Path, title: str) -> None:
    """Loss curves (every numeric column but step and lr) against step, log scale."""
    if not csv_path.exists():
        return
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    with csv_path.open() as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return
    steps = [int(r["step"]) for r in rows]
    fig, ax = plt.subplots(figsize=(7, 4))
    for key in rows[0]:
        if key in ("step", "lr", "grad_norm"):
            continue
        vals = [abs(float(r[key])) for r in rows]
        if max(vals) > 0:
            ax.plot(steps, vals, label=key)
    ax.set_yscale("log")
    ax.set_xlabel("step")
    ax.set_title(title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(png, dpi=90)
    plt.close(fig)
