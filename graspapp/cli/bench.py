"""``graspapp bench``: speed targets as printed tables.

``graspapp bench pipeline`` times each stage of full simulated trials (perception,
generation, ranking, planning and the observation -> first executable plan total; goal:
median under 1 s on a 2-core CPU) and writes ``--out DIR/summary.json``.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from graspapp.cli.common import Progress, add_config_args, pipeline_config

STAGES = ("perceive", "generate", "rank", "plan")


def add_parser(sub) -> None:
    p = sub.add_parser("bench", help="speed benchmarks, printed as tables")
    bsub = p.add_subparsers(dest="bench", required=True)
    q = bsub.add_parser("pipeline", help="per-stage latency of the pick pipeline (simulated trials)")
    q.add_argument("--robot", help="fr3 or ur10e (default: config)")
    q.add_argument("--object", dest="objects", action="append", help="objects (default: 4 built-ins)")
    q.add_argument("--trials", type=int, default=5, help="poses per object")
    q.add_argument("--seed", type=int, default=0)
    q.add_argument("--out", type=Path, default=None, help="folder for summary.json")
    add_config_args(q)
    q.set_defaults(func=run_pipeline)


def run_pipeline(args) -> int:
    from graspapp.cli.trial import expand_objects
    from graspapp.pipeline import Pipeline
    from graspapp.sim.trial import run_trial

    cfg = pipeline_config(args, robot=args.robot)
    objects = expand_objects(args.objects or ["cube_5cm", "cylinder_can", "mug_pb", "duck"])
    pipe = Pipeline(cfg)
    jobs = [(o, args.seed + k) for o in objects for k in range(args.trials)]
    progress = Progress(len(jobs), "bench")
    times: dict[str, list[float]] = {s: [] for s in STAGES + ("observation -> plan",)}
    for obj, seed in jobs:
        r = run_trial(pipe, obj, seed)
        for s in r["stages"]:
            if s["name"] in STAGES:
                times[s["name"]].append(s["seconds"])
        if r.get("observation_to_plan_s") is not None:
            times["observation -> plan"].append(r["observation_to_plan_s"])
        progress.step(f"{obj.name} seed {seed}")
    rows = {k: {"n": len(v), "median_s": float(np.median(v)) if v else None,
                "p90_s": float(np.percentile(v, 90)) if v else None} for k, v in times.items()}
    print(f"{'stage':22s} {'n':>4s} {'median ms':>10s} {'p90 ms':>10s}   ({cfg.robot}, {cfg.generator.name}, "
          f"{cfg.ranking.name})")
    for k, row in rows.items():
        if row["n"]:
            print(f"{k:22s} {row['n']:4d} {row['median_s'] * 1000:10.1f} {row['p90_s'] * 1000:10.1f}")
    out = args.out or Path("out") / time.strftime("bench-pipeline-%Y%m%d-%H%M%S")
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps({"robot": cfg.robot, "generator": cfg.generator.name,
                                                  "ranker": cfg.ranking.name, "stages": rows}, indent=2))
    return 0
