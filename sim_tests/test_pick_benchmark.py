"""The pick benchmark: 16 objects x 5 random poses per robot, for the shipped default
(GraspLDM + GraspClassifier) and the analytic baseline (antipodal + analytic).

Objects: the first 11 built-in objects plus the 5 YCB objects of ../shared/objects when
present, else all 16 built-in objects. Each robot's summary is written to
``out/sim_benchmark/<setup>/<robot>/`` for the report. The bar: a clear majority succeed.
"""

import json
from pathlib import Path

import pytest

from graspapp.cli.trial import expand_objects
from graspapp.execution.runlog import summarize
from graspapp.config import from_dict
from graspapp.pipeline import Pipeline, PipelineConfig
from graspapp.sim.objects import list_objects
from graspapp.execution.trial import run_trial

SHARED_OBJECTS = Path(__file__).resolve().parents[2] / "shared" / "objects"
OUT = Path(__file__).resolve().parents[1] / "out" / "sim_benchmark"


def benchmark_objects() -> list[str]:
    if SHARED_OBJECTS.is_dir():
        ycb = sorted(str(p) for p in SHARED_OBJECTS.iterdir() if (p / "model.urdf").exists())
        return list_objects()[: 16 - len(ycb)] + ycb
    return list_objects()


SETUPS = {"graspldm": {}, "antipodal": {"generator": {"name": "antipodal"},
                                       "ranking": {"name": "analytic", "threshold": 0.3}}}



@pytest.mark.parametrize("setup", list(SETUPS))
@pytest.mark.parametrize("robot", ["fr3", "ur10e"])
def test_pick_benchmark(robot, setup):
    objects = expand_objects(benchmark_objects())
    assert len(objects) == 16
    pipe = Pipeline(from_dict(PipelineConfig, {"robot": robot, **SETUPS[setup]}))
    out = OUT / setup / robot
    out.mkdir(parents=True, exist_ok=True)
    records = [run_trial(pipe, obj, seed) for obj in objects for seed in range(5)]
    (out / "trials.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))
    summary = summarize(records)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    print(robot, json.dumps(summary, indent=1))
    assert summary["trials"] == 80
    assert summary["success_rate"] >= 0.6, summary["failures_by_reason"]
    assert summary["median_observation_to_plan_seconds"] < 1.0
