"""``graspapp train STAGE``: the training stages of GraspLDM on a data engine dataset.

    graspapp train vae --out RUN [--config configs/train.toml] [--set vae.steps=500]
    graspapp train ddm --out RUN        # needs RUN/vae.*
    graspapp train task --out RUN       # needs RUN/vae.*
    graspapp train classifier --out RUN
    graspapp train all --out RUN        # the four in order
    graspapp train export --out RUN --name NAME [--eval SUMMARY.json ...]
                                        # copy the weights into graspapp/weights/NAME with a model card

Rerun the same command to resume an interrupted stage; a finished stage is skipped.
Multi-GPU: ``torchrun --nproc_per_node N -m graspapp.cli.main train vae --out RUN``.
"""

from __future__ import annotations

import os
from pathlib import Path

from graspapp.config import apply_overrides, from_dict, read_toml
from graspapp.errors import InputError
from graspapp.robots import configs_dir

DEFAULT_TRAIN = configs_dir() / "train.toml"


def add_parser(sub) -> None:
    p = sub.add_parser("train", help="train the VAE, latent diffusion, task model or classifier")
    p.add_argument("stage", choices=["vae", "ddm", "task", "classifier", "all", "export"])
    p.add_argument("--out", type=Path, required=True, help="run folder (checkpoints, metrics, cards)")
    p.add_argument("--config", type=Path, default=None, help=f"training config TOML (default: {DEFAULT_TRAIN.name})")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config value, e.g. --set vae.steps=500 or --set view=full (repeatable)")
    p.add_argument("--name", help="export: the weights' name in graspapp/weights/")
    p.add_argument("--eval", dest="evals", action="append", default=[], type=Path,
                   help="export: eval/bench summary.json files whose figures go into the model card")
    p.set_defaults(func=run)


def run(args) -> int:
    from graspapp.training.stages import STAGES, TrainConfig, train_stage

    if args.stage == "export":
        from graspapp.training.export import export_weights
        if not args.name:
            raise InputError("export needs --name NAME (the folder in graspapp/weights/)")
        dest = export_weights(args.out, args.name, args.evals)
        print(f"exported to {dest}")
        return 0
    path = args.config or (DEFAULT_TRAIN if DEFAULT_TRAIN.exists() else None)
    data = apply_overrides(read_toml(path) if path else {}, args.overrides)
    cfg = from_dict(TrainConfig, data, str(path or "config"))
    for stage in STAGES if args.stage == "all" else [args.stage]:
        last = train_stage(cfg, stage, args.out)
        if int(os.environ.get("RANK", "0")) == 0:
            print(f"{stage}: {last}")
    return 0
