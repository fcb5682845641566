"""``graspapp report RUN_DIRS... --out DIR``: the paper's tables and figures from eval and
trial summaries, so the docs' figures can be regenerated.

Each RUN_DIR holds a ``summary.json`` of ``graspapp eval success|emd|task|labels-vs-picks``,
``graspapp trial`` or ``graspapp pick``; its kind is read from its keys. Writes
``DIR/report.md`` (success by generator and view with the filtered figures beside, sampling
time, SE(3) EMD, task precision, labels against picks, pick trials per object and robot with
95 % Wilson intervals) and PNG figures: success box plots per generator, per-object pick
bars, success against sampling time.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from graspapp.errors import InputError


def add_parser(sub) -> None:
    p = sub.add_parser("report", help="markdown tables and PNG figures from eval and trial summaries")
    p.add_argument("runs", nargs="+", type=Path, help="folders with a summary.json")
    p.add_argument("--out", type=Path, required=True, help="folder for report.md and the figures")
    p.set_defaults(func=run)


def kind(s: dict) -> str:
    if "per_task" in s:
        return "task"
    if "resamples" in s:
        return "emd"
    if "executed" in s and "interval_95" in s:
        return "labels"
    if "trials" in s and "success_interval_95" in s:
        return "trials"
    if isinstance(s.get("generators"), dict) and "per_object" in s:
        return "success"
    raise InputError("a summary.json of an unknown kind (expected eval success/emd/task/labels-vs-picks, trial or pick)")


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def run(args) -> int:
    from graspapp.execution.runlog import wilson

    found = []
    for r in args.runs:
        path = r / "summary.json" if r.is_dir() else r
        if not path.exists():
            raise InputError(f"'{r}' has no summary.json; give the --out folder of an eval, trial or pick run")
        s = json.loads(path.read_text())
        found.append((r, kind(s), s))
    args.out.mkdir(parents=True, exist_ok=True)
    md = ["# graspapp report", "", "Sources: " + ", ".join(f"`{r}` ({k})" for r, k, _ in found), ""]
    plt = _plt()

    succ = [(r, s) for r, k, s in found if k == "success"]
    if succ:
        md += ["## Grasp success (floating-gripper test, held-out objects)", "",
               "| run | view | generator | objects | median | IQR | mean | top-1 | filtered: objects, median | ms |",
               "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
        for r, s in succ:
            for g, v in s["generators"].items():
                f = (s.get("generators_filtered") or {}).get(g)
                t1 = f"{v['top1']:.3f}" if v.get("top1") is not None else "-"
                fl = f"{f['objects']}, {f['median']:.3f}" if f else "-"
                md.append(f"| {r.name} | {s['settings']['view']} | {g} | {v.get('objects', s['objects'])} | "
                          f"{v['median']:.3f} | {v['q25']:.3f}-{v['q75']:.3f} | {v['mean']:.3f} | {t1} | {fl} | "
                          f"{v['generate_s_median'] * 1000:.0f} |")
            specs = list(s["generators"])
            fig, ax = plt.subplots(figsize=(1.6 * len(specs) + 2, 4))
            ax.boxplot([[o["generators"][g]["success"] for o in s["per_object"]] for g in specs])
            ax.set_xticks(range(1, len(specs) + 1), specs, rotation=20)
            ax.set_ylabel("success per object")
            ax.set_title(f"{r.name}: {s['objects']} objects, {s['settings']['view']} clouds")
            fig.tight_layout()
            fig.savefig(args.out / f"success_{r.name}.png", dpi=90)
            plt.close(fig)
            fig, ax = plt.subplots(figsize=(5, 4))
            for g, v in s["generators"].items():
                ax.scatter(v["generate_s_median"] * 1000, v["median"], label=g)
            ax.set_xscale("log")
            ax.set_xlabel("generation time for one cloud (ms, log)")
            ax.set_ylabel("median success")
            ax.legend(fontsize=7)
            fig.tight_layout()
            fig.savefig(args.out / f"success_vs_time_{r.name}.png", dpi=90)
            plt.close(fig)
            md += ["", f"![success {r.name}](success_{r.name}.png) ![time {r.name}](success_vs_time_{r.name}.png)", ""]

    for r, k, s in found:
        if k == "emd":
            md += [f"## SE(3) EMD to the dataset's successes ({r.name}, lower is better)", "",
                   "| generator | median | mean |", "| --- | --- | --- |"]
            md += [f"| {g} | {v['median']:.4f} | {v['mean']:.4f} |" if v else f"| {g} | - | - |"
                   for g, v in s["generators"].items()]
            md.append("")
        elif k == "task":
            md += [f"## Task-conditioned precision ({r.name})", "",
                   f"precision {s['precision']:.3f} over {s['objects']} objects: "
                   + ", ".join(f"{t} {v:.3f}" for t, v in s["per_task"].items()), ""]
        elif k == "labels":
            lo, hi = s["interval_95"]
            rate = f"{s['success_rate']:.1%}" if s["success_rate"] is not None else "-"
            md += [f"## Positive labels executed by the arm ({r.name}, {s['robot']})", "",
                   f"{s['successes']}/{s['executed']} = {rate} [{lo:.0%}-{hi:.0%}]; outcomes: {s['outcomes']}", ""]

    trials = [(r, s) for r, k, s in found if k == "trials"]
    if trials:
        md += ["## Pick trials", "", "| run | robots | generators | picks | 95 % interval | failures |",
               "| --- | --- | --- | --- | --- | --- |"]
        for r, s in trials:
            lo, hi = s["success_interval_95"]
            md.append(f"| {r.name} | {', '.join(s['robots'])} | {', '.join(s['generators'])} | "
                      f"{s['successes']}/{s['trials']} = {s['success_rate']:.1%} | {lo:.0%}-{hi:.0%} | "
                      f"{s['failures_by_reason']} |")
        objects = sorted({o for _, s in trials for o in s["per_object"]})
        md += ["", "| object | " + " | ".join(r.name for r, _ in trials) + " |", "| --- |" + " --- |" * len(trials)]
        for o in objects:
            cells = []
            for _, s in trials:
                p = s["per_object"].get(o)
                cells.append(f"{p['successes']}/{p['trials']}" if p else "-")
            md.append(f"| {Path(o).name} | " + " | ".join(cells) + " |")
        fig, ax = plt.subplots(figsize=(max(6, 0.5 * len(objects) + 2), 4))
        width = 0.8 / len(trials)
        for k, (r, s) in enumerate(trials):
            rates, err = [], [[], []]
            for o in objects:
                p = s["per_object"].get(o, {"successes": 0, "trials": 0})
                rate = p["successes"] / p["trials"] if p["trials"] else 0.0
                lo, hi = wilson(p["successes"], p["trials"])
                rates.append(rate)
                err[0].append(rate - lo)
                err[1].append(hi - rate)
            ax.bar(np.arange(len(objects)) + k * width, rates, width, yerr=err, capsize=2, label=r.name)
        ax.set_xticks(np.arange(len(objects)) + 0.4 - width / 2, [Path(o).name for o in objects], rotation=60,
                      fontsize=7)
        ax.set_ylabel("pick success (95 % Wilson)")
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(args.out / "picks_per_object.png", dpi=90)
        plt.close(fig)
        md += ["", "![picks per object](picks_per_object.png)", ""]
    (args.out / "report.md").write_text("\n".join(md) + "\n")
    print(f"report: {args.out / 'report.md'} ({len(found)} summaries)")
    return 0
