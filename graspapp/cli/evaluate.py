"""``graspapp eval``: the paper's measurements of the grasp generators.

    graspapp eval success --data DIR [--generators graspldm:ddim,graspvae,antipodal] [--view single]
    graspapp eval emd --data DIR [--generators ...]
    graspapp eval task --data DIR
    graspapp eval labels-vs-picks --data DIR [--robot fr3] [--objects 8] [--poses 3]

Each writes ``--out DIR/summary.json`` (per-object figures, medians, settings) besides its
printed table (and, for success, a box plot PNG).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from graspapp.cli.common import new_run_dir

DEFAULT_SPECS = "graspldm:ddim,graspldm:ddpm,graspldm:dpmsolver++,graspvae,antipodal"


def add_parser(sub) -> None:
    p = sub.add_parser("eval", help="measure generators: physics success, SE(3) EMD, task precision")
    esub = p.add_subparsers(dest="eval", required=True)
    for name, helptext in [("success", "physics success on held-out objects (box plot, median, IQR)"),
                           ("emd", "SE(3) EMD between generated and dataset grasps"),
                           ("task", "precision of region-conditioned (top/body/bottom) sampling")]:
        q = esub.add_parser(name, help=helptext)
        q.add_argument("--data", type=Path, default=Path("~/.cache/graspapp/datasets/default-v3").expanduser(),
                       help="data engine dataset (its test split is evaluated)")
        q.add_argument("--weights", default="graspldm_single", help="shipped weights name or a graspapp train run")
        q.add_argument("--view", choices=["full", "single"], default="single",
                       help="single: 20 views x 25 grasps (paper's single-view protocol); full: 3 clouds x 100")
        q.add_argument("--clouds", type=int, default=None, help="clouds per object (default by view)")
        q.add_argument("--grasps", type=int, default=None, help="grasps per cloud (default by view)")
        q.add_argument("--objects", type=int, default=None, help="evaluate this many test objects (seeded draw)")
        q.add_argument("--seed", type=int, default=0)
        q.add_argument("--split", default="test", help="dataset split to evaluate")
        q.add_argument("--splits", default="", help="a splits JSON (default DATA/splits.json), e.g. ACRONYM's")
        q.add_argument("--out", type=Path, default=None, help="folder for summary.json")
        if name != "task":
            q.add_argument("--generators", default=DEFAULT_SPECS,
                           help="comma list of name[:sampler][:option=number ...][@guidance], e.g. graspldm:ddim@1 "
                                "(no guidance), graspldm:dpmsolver++:clearance=0.003; "
                                "graspvae:recon: the VAE's reconstructions of dataset positives, the learned "
                                "generators' ceiling")
        if name == "success":
            q.add_argument("--workers", type=int, default=2)
            q.add_argument("--ranker", default="analytic",
                           help="top-1/top-10: the grasps the pipeline's rank stage keeps with this ranker "
                                "(default: analytic, the pipeline's; classifier: the shipped or --weights one)")
            q.add_argument("--no-rank", action="store_true", help="skip the top-1/top-10 figures")
        if name == "task":
            q.add_argument("--guidance", type=float, default=None,
                           help="classifier-free guidance scale (default: the generator's, 1 = none)")
        if name == "emd":
            q.add_argument("--resamples", type=int, default=5)
        q.set_defaults(func=run)
    q = esub.add_parser("labels-vs-picks", help="do positively labelled grasps hold when the arm executes them?")
    q.add_argument("--data", type=Path, default=Path("~/.cache/graspapp/datasets/default-v3").expanduser())
    q.add_argument("--robot", default="fr3", help="fr3 or ur10e")
    q.add_argument("--objects", type=int, default=8, help="test objects (seeded draw)")
    q.add_argument("--poses", type=int, default=3, help="resting poses per object")
    q.add_argument("--grasps", type=int, default=40, help="positive grasps offered to the planner per pose")
    q.add_argument("--split", default="test")
    q.add_argument("--seed", type=int, default=0)
    q.add_argument("--out", type=Path, default=None, help="folder for summary.json")
    q.set_defaults(func=run_labels_vs_picks)


def run_labels_vs_picks(args) -> int:
    from graspapp.evaluation import labels_vs_picks

    out = args.out or new_run_dir("eval-labels-vs-picks")
    out.mkdir(parents=True, exist_ok=True)

    def progress(k, n, row):
        outcomes = ", ".join(a["outcome"] for a in row["attempts"])
        print(f"[labels-vs-picks {k}/{n}] {row['object']}: {outcomes}", file=sys.stderr, flush=True)

    s = labels_vs_picks(args.data, args.robot, args.objects, args.poses, args.grasps, args.seed, args.split, progress)
    lo, hi = s["interval_95"]
    rate = f"{s['success_rate']:.1%}" if s["success_rate"] is not None else "-"
    print(f"{args.robot}: {s['successes']}/{s['executed']} executed positive grasps picked = {rate} [{lo:.0%}-{hi:.0%}]"
          f"; outcomes {s['outcomes']}")
    for part in ("as_labelled", "backed_off", "level", "tilted"):
        p = s[part]
        lo, hi = p["interval_95"]
        print(f"  {part.replace('_', ' ')}: {p['successes']}/{p['executed']} [{lo:.0%}-{hi:.0%}]")
    (out / "summary.json").write_text(json.dumps(s, indent=1, default=str))
    print(f"summary: {out / 'summary.json'}")
    return 0


def run(args) -> int:
    from graspapp.evaluation import EvalSettings, box_plot, emd_eval, success_eval, task_eval

    single = args.view == "single"
    st = EvalSettings(view=args.view, clouds=args.clouds or (20 if single else 3),
                      grasps=args.grasps or (25 if single else 100), weights=args.weights,
                      ranker="" if getattr(args, "no_rank", False) else getattr(args, "ranker", "analytic"),
                      seed=args.seed, split=args.split, splits=args.splits,
                      guidance=getattr(args, "guidance", None))
    out = args.out or new_run_dir(f"eval-{args.eval}")
    out.mkdir(parents=True, exist_ok=True)

    def progress(k, n, row):
        print(f"[eval {k}/{n}] {row['object']}", file=sys.stderr, flush=True)

    specs = args.generators.split(",") if args.eval != "task" else []
    if args.eval == "success":
        summary = success_eval(args.data, specs, st, args.objects, args.workers, progress)
        box_plot(summary, out / "success_boxplot.png")
        n, dropped = summary["objects"], summary["filtered_out"]
        print(f"{st.clouds} {st.view} clouds x {st.grasps} grasps; all {n} objects, and the {n - dropped} the paper's "
              f"filter keeps (dataset success >= 25 %)")
        w = max([22, *map(len, specs)])
        if st.ranker:
            print(f"top-1 / top-10 (mean and median over objects): the grasps the rank stage keeps with the "
                  f"'{st.ranker}' ranker, none kept counting 0; kept: grasps per cloud")
        print(f"{'generator':{w}s} {'objects':>8s} {'median':>7s} {'IQR':>13s} {'mean':>6s} {'top-1':>6s} {'top-10':>7s} "
              f"{'(med)':>6s} {'kept':>6s} {'gen ms':>7s}")
        for table, label in (("generators", "all"), ("generators_filtered", "filtered")):
            for spec, g in summary[table].items():
                if g is None:
                    continue
                t1, t10, t10m, kept = (f"{g[k]:.3f}" if g.get(k) is not None else "-"
                                       for k in ("top1", "top10", "top10_median", "kept"))
                print(f"{spec:{w}s} {label:>8s} {g['median']:7.3f} {g['q25']:6.3f}-{g['q75']:.3f} {g['mean']:6.3f} "
                      f"{t1:>6s} {t10:>7s} {t10m:>6s} {kept:>6s} {g['generate_s_median'] * 1000:7.1f}")
    elif args.eval == "emd":
        summary = emd_eval(args.data, specs, st, args.objects, args.resamples, progress)
        print(f"SE(3) EMD to dataset successes, {summary['objects']} objects, {args.resamples} resamples (lower is better)")
        for spec, g in summary["generators"].items():
            print(f"{spec:22s} median {g['median']:.4f}  mean {g['mean']:.4f}" if g else f"{spec:22s} -")
    else:
        summary = task_eval(args.data, st, args.objects, progress)
        print(f"task precision over {summary['objects']} objects (guidance {summary['guidance']:g}): "
              f"{summary['precision']:.3f} " + " ".join(f"{t} {v:.3f}" for t, v in summary["per_task"].items()))
        print("median physics success of those grasps: "
              + " ".join(f"{t} {v:.3f}" for t, v in summary["success_median"].items()))
    (out / "summary.json").write_text(json.dumps(summary, indent=1, default=str))
    print(f"summary: {out / 'summary.json'}")
    return 0
