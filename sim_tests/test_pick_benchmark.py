"""The pick benchmark: every built-in object (procedural shapes and pybullet_data's real
meshes: duck, teddy, mug, jenga block, ...) plus the 5 YCB scans of ../shared/objects when
present, x 10 random poses per robot, for the default (GraspLDM + analytic ranker, the
antipodal generator as fallback), GraspLDM + the shipped classifier, and the analytic
baseline (antipodal + analytic, alone), with 95 % Wilson intervals, side by side.

    python -m pytest sim_tests -s                       # all setups, both robots
    python -m pytest sim_tests -s -k antipodal          # one setup (also: graspldm, graspldm_analytic)
    GRASPAPP_BENCH_EXTERNAL='python infer.py {input} {output}' python -m pytest sim_tests -s -k external
    GRASPAPP_BENCH_WEIGHTS=RUN python -m pytest sim_tests -s -k graspldm   # a graspapp train run's weights
    GRASPAPP_BENCH_VARIANT='wide generator.num_grasps=400' python -m pytest sim_tests -s -k wide
                                                        # the default with --set style overrides, as setup 'wide'
    GRASPAPP_BENCH_VARIANT='alone generator.fallback=' python -m pytest sim_tests -s -k alone
                                                        # GraspLDM without the fallback
    GRASPAPP_BENCH_POSES=30 python -m pytest sim_tests -s -k antipodal
                                                        # 30 poses per object (the first 10 or 20 resume)
    GRASPAPP_BENCH_OBJECTS=DATA/grasps GRASPAPP_BENCH_OUT=out/sim_benchmark_data python -m pytest sim_tests -s
                                                        # other objects (what graspapp trial --object takes,
                                                        # space-separated: here a dataset's .h5 objects)

Each (setup, robot) writes ``out/sim_benchmark/<setup>/<robot>/{trials.jsonl,summary.json}``
and resumes from it; ``test_compare`` prints the table of every setup found there
and each setup paired against the default on the same scenes (won, lost, exact McNemar p)
(``GRASPAPP_BENCH_OUT`` moves both: give each object set its own). The bar: each setup
picks a clear majority.
"""

import json
import os
import shlex
from pathlib import Path

import pytest
from scipy.stats import binomtest

from graspapp.cli.common import config_toml
from graspapp.cli.trial import expand_objects, result_config
from graspapp.config import apply_overrides, from_dict
from graspapp.execution.runlog import RunLog
from graspapp.execution.trial import run_trial
from graspapp.pipeline import Pipeline, PipelineConfig
from graspapp.sim.objects import list_objects

SHARED_OBJECTS = Path(__file__).resolve().parents[2] / "shared" / "objects"
OUT = Path(os.environ.get("GRASPAPP_BENCH_OUT", Path(__file__).resolve().parents[1] / "out" / "sim_benchmark"))
OBJECTS = shlex.split(os.environ.get("GRASPAPP_BENCH_OBJECTS", ""))
POSES = int(os.environ.get("GRASPAPP_BENCH_POSES", "10"))
EXTERNAL = os.environ.get("GRASPAPP_BENCH_EXTERNAL")
WEIGHTS = os.environ.get("GRASPAPP_BENCH_WEIGHTS")
VARIANT = shlex.split(os.environ.get("GRASPAPP_BENCH_VARIANT", ""))


def benchmark_objects() -> list[str]:
    if OBJECTS:
        return OBJECTS
    ycb = sorted(str(p) for p in SHARED_OBJECTS.iterdir() if (p / "model.urdf").exists()) \
        if SHARED_OBJECTS.is_dir() else []
    return list_objects() + ycb


SETUPS = {"graspldm": {"ranking": {"name": "classifier"}} if not WEIGHTS else {
              "generator": {"options": {"graspldm": {"weights": WEIGHTS}}},
              "ranking": {"name": "classifier", "options": {"classifier": {"weights": WEIGHTS}}}},
          "antipodal": {"generator": {"name": "antipodal"}, "ranking": {"name": "analytic"}},
          # the default since 2026-12-17: the learned generator ranked analytically
          "graspldm_analytic": {"ranking": {"name": "analytic"}} if not WEIGHTS else {
              "generator": {"options": {"graspldm": {"weights": WEIGHTS}}}, "ranking": {"name": "analytic"}}}
if EXTERNAL:
    SETUPS["external"] = {"generator": {"name": "external", "fallback": "",
                                        "options": {"external": {"command": EXTERNAL}}},
                          "ranking": {"name": "generator"}}
if VARIANT:  # NAME KEY=VALUE ...: the default pipeline with those overrides
    SETUPS[VARIANT[0]] = apply_overrides({}, VARIANT[1:])


@pytest.mark.parametrize("setup", list(SETUPS))
@pytest.mark.parametrize("robot", ["fr3", "ur10e"])
def test_pick_benchmark(robot, setup):
    objects = expand_objects(benchmark_objects())
    assert OBJECTS or len(objects) >= 16
    cfg = from_dict(PipelineConfig, {"robot": robot, **SETUPS[setup]})
    pipe = Pipeline(cfg)
    log = RunLog(OUT / setup / robot, result_config(cfg), config_toml(cfg))
    records = []
    for obj in objects:
        for seed in range(POSES):
            r = log.done((obj.name, seed, robot, cfg.generator.name, cfg.ranking.name, log.hash))
            if r is None:
                r = run_trial(pipe, obj, seed)
                log.append(r)
            records.append(r)
    summary = log.write_summary(records)
    lo, hi = summary["success_interval_95"]
    print(f"\n{setup} {robot}: {summary['successes']}/{summary['trials']} = {summary['success_rate']:.1%} "
          f"[{lo:.0%}-{hi:.0%}]; {summary['failures_by_reason']}")
    assert summary["trials"] == len(objects) * POSES
    assert summary["success_rate"] >= 0.6, summary["failures_by_reason"]


def test_compare():
    """Every setup measured so far, side by side: overall and per object, with intervals."""
    found = {(s.parent.name, s.name): json.loads((s / "summary.json").read_text())
             for s in sorted(OUT.glob("*/*")) if (s / "summary.json").exists()}
    if not found:
        pytest.skip("no benchmark run yet")
    print("\n| setup | robot | picks | 95 % interval |\n| --- | --- | --- | --- |")
    for (setup, robot), s in found.items():
        lo, hi = s["success_interval_95"]
        print(f"| {setup} | {robot} | {s['successes']}/{s['trials']} = {s['success_rate']:.1%} | {lo:.0%}-{hi:.0%} |")
    objects = sorted({o for s in found.values() for o in s["per_object"]})
    print("\n| object | " + " | ".join(f"{a} {b}" for a, b in found) + " |")
    print("| --- |" + " --- |" * len(found))
    for o in objects:
        cells = [f"{s['per_object'][o]['successes']}/{s['per_object'][o]['trials']}" if o in s["per_object"] else "-"
                 for s in found.values()]
        print(f"| {Path(o).name} | " + " | ".join(cells) + " |")
    print("\nPaired against the default on the same scenes (object, seed): exact McNemar")
    print("| setup | robot | scenes | won | lost | p |\n| --- | --- | --- | --- | --- | --- |")
    for (setup, robot) in found:
        base = OUT / "graspldm_analytic" / robot / "trials.jsonl"
        if setup == "graspldm_analytic" or not base.exists():
            continue
        won, lost, n = paired(OUT / setup / robot / "trials.jsonl", base)
        p = binomtest(won, won + lost).pvalue if won + lost else 1.0
        print(f"| {setup} | {robot} | {n} | {won} | {lost} | {p:.2g} |")


def paired(a: Path, b: Path) -> tuple[int, int, int]:
    """Scenes (object, seed) picked by run ``a`` and not ``b`` (won), the reverse (lost), and
    the number of scenes both ran."""
    runs = [{(r["object"], r["seed"]): r["success"] for r in map(json.loads, p.read_text().splitlines())}
            for p in (a, b)]
    both = runs[0].keys() & runs[1].keys()
    return (sum(runs[0][k] and not runs[1][k] for k in both), sum(runs[1][k] and not runs[0][k] for k in both),
            len(both))
