"""Load one trained part of a ``graspapp train`` run folder: ``<part>.json`` (the card with
the resolved model config) and ``<part>.safetensors`` (no pickle). Weights are a run folder
or the name of one shipped in ``graspapp/weights/`` (``list_weights()``).

Example::

    vae, card = load_part(resolve_weights("graspldm_single"), "vae")
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from functools import lru_cache
from pathlib import Path

from safetensors import SafetensorError
from safetensors.torch import load_file
from torch import nn

from graspapp.errors import InputError
from graspapp.models.graspldm import GraspLDMConfig, GraspVAE, LatentDenoiser

NUM_TASKS = 3  # top, body, bottom (graspapp.data.sampling.REGIONS)
WEIGHTS_DIR = Path(__file__).resolve().parent.parent / "weights"
DEFAULT_WEIGHTS = "graspldm_single"
LEGACY_IDENTITY_BUFFERS = ("latent_mean", "latent_std")  # absent from checkpoints of before 2026-12-17


def file_sha256(path: Path) -> str:
    """The SHA-256 hex digest of a file (weights' cards name theirs as ``weights_sha256``)."""
    return hashlib.sha256(path.read_bytes()).hexdigest()


def list_weights() -> list[str]:
    return sorted(p.name for p in WEIGHTS_DIR.iterdir() if (p / "vae.json").exists()) if WEIGHTS_DIR.is_dir() else []


def resolve_weights(weights: str | Path) -> Path:
    path = Path(weights).expanduser()
    if (path / "vae.json").exists() or (path / "classifier.json").exists():
        return path
    if (WEIGHTS_DIR / str(weights)).is_dir():
        return WEIGHTS_DIR / str(weights)
    raise InputError(f"no weights '{weights}': give a `graspapp train` run folder or one of "
                     f"{list_weights() or '(none shipped in this install)'}")


def model_config_from(card: dict) -> GraspLDMConfig:
    """The GraspLDMConfig of a card (unknown keys ignored, lists back to tuples)."""
    fields = {f.name for f in dataclasses.fields(GraspLDMConfig)}
    return GraspLDMConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in card["model"].items() if k in fields})


def unfinished(card: dict) -> str | None:
    """"step N of M" when a stage's card says it stopped before its last step, else None."""
    return f"step {card['steps_done']} of {card['steps']}" if card["steps_done"] < card["steps"] else None


def load_part(run: Path, part: str, allow_unfinished: bool = False) -> tuple[nn.Module, dict]:
    """(module in eval mode, card) for ``part`` in vae / ddm / task / classifier. A stage
    whose card says it stopped before its last step (a run still training, or interrupted)
    is refused unless ``allow_unfinished``."""
    card_path = run / f"{part}.json"
    if not card_path.exists():
        raise InputError(f"'{run}' has no trained {part} ({card_path.name} missing); run `graspapp train {part} --out {run}`")
    try:
        card = json.loads(card_path.read_text())
    except json.JSONDecodeError as e:
        raise InputError(f"'{card_path}' is not a valid card ({e}); retrain or restore it") from None
    left = unfinished(card) if "steps_done" in card else None
    if left and not allow_unfinished:
        raise InputError(f"the {part} in '{run}' is unfinished ({left}); finish it with `graspapp train {part} "
                         f"--out {run}` (it resumes), or load it anyway with allow_unfinished")
    if part == "classifier":
        from graspapp.models.classifier import GraspClassifier, gripper_points
        from graspapp.robots import load_gripper
        c = card["classifier"]
        model = GraspClassifier(gripper_points(load_gripper(c["gripper"])), crop=c["crop"])
    elif part == "vae":
        model = GraspVAE(model_config_from(card))
    else:
        model = LatentDenoiser(model_config_from(card), num_tasks=NUM_TASKS if part == "task" else 0)
    weights = run / f"{part}.safetensors"
    if "weights_sha256" in card and weights.exists() and \
            file_sha256(weights) != card["weights_sha256"]:
        raise InputError(f"'{weights}' is not the file its card {card_path.name} describes (interrupted while "
                         f"saving?); resume the stage with `graspapp train {part} --out {run}`")
    try:
        state = load_file(weights)
        # denoisers trained before latents were standardised: identity statistics
        for key in LEGACY_IDENTITY_BUFFERS:
            if key in model.state_dict() and key not in state:
                state[key] = model.state_dict()[key]
        model.load_state_dict(state)
    except (OSError, RuntimeError, ValueError, SafetensorError) as e:  # missing, corrupt, another architecture
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise InputError(f"cannot load '{run / (part + '.safetensors')}' with its card: {first}; "
                         "retrain the stage or restore both files") from None
    return model.eval(), card


load_models = lru_cache(maxsize=8)(load_part)  # (module, card) per (run, part), shared by users
