"""``graspapp data``: generate physics-labelled ACRONYM-format grasp data, and summarise it.

    graspapp data generate [--preset configs/data_default.toml] --out DIR [--workers 2] [--ray auto] [--set key=value]
    graspapp data render DIR [--views 10]
    graspapp data stats DIR
    graspapp data validate ACRONYM_GRASPS_DIR [--files 10] [--per-file 100] [--workers 2] [--set key=value]
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from graspapp.cli.common import DEFAULT_CONFIG, add_test_settings_arg, test_settings
from graspapp.config import apply_overrides, from_dict, read_toml
from graspapp.errors import InputError

DEFAULT_PRESET = DEFAULT_CONFIG.parent / "data_default.toml"


def add_parser(sub) -> None:
    p = sub.add_parser("data", help="generate and inspect grasp datasets")
    dsub = p.add_subparsers(dest="data", required=True)
    g = dsub.add_parser("generate", help="physics-labelled grasps for procedural objects (resumable)")
    g.add_argument("--preset", type=Path, default=DEFAULT_PRESET, help="dataset preset TOML")
    g.add_argument("--out", type=Path, required=True, help="dataset folder (rerun to resume)")
    g.add_argument("--workers", type=int, default=2, help="processes (one per core; with --ray, across the cluster)")
    g.add_argument("--ray", metavar="ADDRESS", default=None,
                   help="run the workers on a Ray cluster ('auto': the running cluster, 'local': start one here); "
                        "needs the [ray] extra and an --out folder every node mounts")
    g.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a preset value, e.g. --set objects_per_family=2")
    g.set_defaults(func=run_generate)
    v = dsub.add_parser("validate", help="agreement of the physics labels with ACRONYM FleX labels")
    v.add_argument("acronym", type=Path, help="folder of ACRONYM .h5 files (meshes resolved as published)")
    v.add_argument("--files", type=int, default=10, help="files drawn at random (seeded)")
    v.add_argument("--per-file", type=int, default=100, help="grasps drawn per file")
    v.add_argument("--seed", type=int, default=0)
    v.add_argument("--out", type=Path, help="write the report JSON here")
    v.add_argument("--workers", type=int, default=2, help="processes (files are labelled in parallel)")
    add_test_settings_arg(v, "finger_force=20")
    v.set_defaults(func=run_validate)
    r = dsub.add_parser("render", help="single-view partial clouds of a dataset's objects, with visible grasps")
    r.add_argument("folder", type=Path)
    r.add_argument("--views", type=int, default=10, help="views per object")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--shard", default="0/1", metavar="K/N", help="render every N-th object from the K-th (run N processes)")
    r.set_defaults(func=run_render)
    s = dsub.add_parser("stats", help="counts, positive rates and regions of a dataset")
    s.add_argument("folder", type=Path)
    s.add_argument("--refresh", action="store_true",
                   help="rewrite manifest.json and splits.json from the objects finished so far (a partial dataset)")
    s.set_defaults(func=run_stats)


def run_generate(args) -> int:
    from graspapp.data.generate import DataPreset, generate

    if args.workers < 1:
        raise InputError(f"--workers must be >= 1, got {args.workers}")
    preset = from_dict(DataPreset, apply_overrides(read_toml(args.preset), args.overrides), str(args.preset))
    t0 = time.time()

    def progress(done, total, rate):
        eta = (total - done) / rate if rate > 0 else float("inf")
        print(f"[data] {done}/{total} candidates labelled, {rate:.1f}/s, {time.time() - t0:.0f} s elapsed, "
              f"ETA {eta:.0f} s", file=sys.stderr, flush=True)

    m = generate(preset, args.out, workers=args.workers, progress=progress, ray_address=args.ray)
    _print_stats(m["objects"], m["splits"])
    return 0


def _print_stats(objects: list[dict], splits: dict) -> None:
    n = sum(o["grasps"] for o in objects)
    pos = sum(o["positives"] for o in objects)
    cats = sorted({o["category"] for o in objects})
    print(f"{len(objects)} objects in {len(cats)} categories, {n} grasps, {pos / max(n, 1):.1%} positive; "
          f"split {len(splits['train'])} train / {len(splits['test'])} test objects (by mesh)")
    print(f"{'category':16s} {'objects':>7s} {'grasps':>7s} {'positive':>8s}")
    for c in cats:
        sel = [o for o in objects if o["category"] == c]
        g = sum(o["grasps"] for o in sel)
        print(f"{c:16s} {len(sel):7d} {g:7d} {sum(o['positives'] for o in sel) / max(g, 1):8.1%}")


def run_stats(args) -> int:
    if args.refresh:
        from graspapp.data.generate import DataPreset, write_manifest
        preset = from_dict(DataPreset, json.loads((args.folder / "preset.json").read_text()), "preset.json")
        write_manifest(args.folder, preset)
    try:
        objects = json.loads((args.folder / "manifest.json").read_text())
        splits = json.loads((args.folder / "splits.json").read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise InputError(f"'{args.folder}' is not a finished dataset (manifest.json/splits.json): {e}; "
                         "--refresh writes them for the objects finished so far") from None
    _print_stats(objects, splits)
    return 0


def run_validate(args) -> int:
    import numpy as np

    from graspapp.data.validate import validate_against_flex

    if args.workers < 1:
        raise InputError(f"--workers must be >= 1, got {args.workers}")
    cfg = test_settings(args)
    files = sorted(args.acronym.glob("*.h5"))
    if not files:
        raise InputError(f"no .h5 files in '{args.acronym}'")
    pick = sorted(np.random.default_rng(args.seed).choice(len(files), min(args.files, len(files)), replace=False))
    report = validate_against_flex(
        [files[i] for i in pick], args.per_file, args.seed, cfg, workers=args.workers,
        progress=lambda k, n: print(f"[validate] {k}/{n} files", file=sys.stderr, flush=True))
    c = report["confusion"]
    print(f"{report['n']} grasps from {len(pick)} files: accuracy {report['accuracy']:.3f}, kappa {report['kappa']:.3f}, "
          f"repeatability {report['repeatability']:.3f}")
    print(f"              ours=1  ours=0\nFleX=1 {c['flex1_ours1']:13d} {c['flex1_ours0']:7d}\n"
          f"FleX=0 {c['flex0_ours1']:13d} {c['flex0_ours0']:7d}")
    for f in report["per_file"]:
        print(f"  {f['file'][:60]:60s} acc {f['accuracy']:.2f} kappa {f['kappa']:.2f} (FleX+ {f['flex_positive_rate']:.2f}, ours+ {f['our_positive_rate']:.2f})")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(report, indent=2))
    return 0


def run_render(args) -> int:
    from graspapp.data.render import render_dataset

    if not (args.folder / "grasps").is_dir():
        raise InputError(f"'{args.folder}' has no grasps/ folder; run graspapp data generate first")
    try:
        shard = tuple(int(x) for x in args.shard.split("/"))
        assert len(shard) == 2 and 0 <= shard[0] < shard[1]
    except (ValueError, AssertionError):
        raise InputError(f"--shard must be K/N with 0 <= K < N, got '{args.shard}'") from None
    n = render_dataset(args.folder, args.views, args.seed, shard=shard,
                       progress=lambda k, total: print(f"[render] {k}/{total} objects", file=sys.stderr, flush=True))
    print(f"{n} objects rendered ({args.views} views each) into {args.folder / 'views'}")
    return 0
