"""Soak: randomised simulated trials over objects, poses, both robots and every generator
(graspldm, graspvae, antipodal, file, external), in one process. Goal: no crash, every
failure one of the known reasons, memory flat (peak RSS at the start and the end).

    python -m pytest sim_tests/test_soak.py -s            # 1000 trials (GRASPAPP_SOAK_TRIALS)

Writes ``out/soak/report.json``.
"""

import json
import os
import resource
import sys
import time
from pathlib import Path

import numpy as np

from graspapp.cli.trial import expand_objects
from graspapp.config import from_dict
from graspapp.execution.trial import FAILURE_REASONS, run_trial
from graspapp.geometry.se3 import make_pose, rot_z
from graspapp.pipeline import Pipeline, PipelineConfig
from graspapp.robots import load_robot
from graspapp.sim.objects import list_objects

TRIALS = int(os.environ.get("GRASPAPP_SOAK_TRIALS", "1000"))
OUT = Path(__file__).resolve().parents[1] / "out" / "soak"
SHARED_OBJECTS = Path(__file__).resolve().parents[2] / "shared" / "objects"

# an "external" program: another process that reads the observation NPZ and writes grasps
EXTERNAL = f"{sys.executable} -c \"import sys, numpy as np; from graspapp.generators import make_generator; " \
           "from graspapp.robots import load_gripper; from graspapp.types import PointCloud; " \
           "o = np.load(sys.argv[1]); c = PointCloud(o['points'], 'camera', o['normals']); " \
           "g = make_generator('antipodal', gripper=load_gripper('franka_hand')).generate(c, 50, seed=int(o['seed'])); " \
           "np.savez(sys.argv[2], poses=g.poses, widths=g.widths, scores=g.scores, frame='camera', " \
           "gripper='franka_hand')\" {input} {output}"


def top_down_file(robot: str, path: Path) -> Path:
    """A grasp file for the ``file`` backend: top-down grasps over the robot's support, world
    frame, at a few heights and yaws (they fit some objects and miss others, as a file would)."""
    spec = load_robot(robot)
    centre, g = spec.workcell.support_center, spec.gripper
    poses = []
    for h in (0.01, 0.02, 0.04, 0.06):
        for yaw in np.linspace(0, np.pi, 6, endpoint=False):
            R = rot_z(yaw) @ np.diag([1.0, -1.0, -1.0])          # +z (approach) points down
            poses.append(make_pose(R, centre + [0, 0, h + g.grasp_depth]))
    np.savez(path, poses=np.array(poses), widths=np.full(len(poses), g.max_width), frame="world",
             gripper=g.name)
    return path


def rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def test_soak():
    objects = expand_objects(list_objects() + (sorted(str(p) for p in SHARED_OBJECTS.iterdir()
                                                      if (p / "model.urdf").exists()) if SHARED_OBJECTS.is_dir() else []))
    setups = {"graspldm": {}, "graspvae": {"generator": {"name": "graspvae"}},
              "antipodal": {"generator": {"name": "antipodal"}, "ranking": {"name": "analytic"}},
              "external": {"generator": {"name": "external", "options": {"external": {"command": EXTERNAL}}},
                           "ranking": {"name": "analytic"}}}
    OUT.mkdir(parents=True, exist_ok=True)
    pipes = {(s, r): Pipeline(from_dict(PipelineConfig, {"robot": r, **cfg})) for s, cfg in setups.items()
             for r in ("fr3", "ur10e")}
    for r in ("fr3", "ur10e"):
        path = top_down_file(r, OUT / f"grasps-{r}.npz")
        pipes[("file", r)] = Pipeline(from_dict(PipelineConfig, {
            "robot": r, "generator": {"name": "file", "options": {"file": {"path": str(path)}}},
            "ranking": {"name": "analytic"}}))
    rng = np.random.default_rng(0)
    rows, crashes, rss = [], [], [rss_mb()]
    t0 = time.time()
    for k in range(TRIALS):
        key = list(pipes)[int(rng.integers(len(pipes)))]
        obj = objects[int(rng.integers(len(objects)))]
        seed = int(rng.integers(10_000))
        try:
            r = run_trial(pipes[key], obj, seed)
            rows.append({"setup": key[0], "robot": key[1], "object": obj.name, "seed": seed,
                         "success": r["success"], "failure_reason": r["failure_reason"]})
        except Exception as e:  # a crash is what the soak is for: record it, go on
            crashes.append({"setup": key[0], "robot": key[1], "object": obj.name, "seed": seed,
                            "error": f"{type(e).__name__}: {e}"})
        if (k + 1) % 50 == 0:
            rss.append(rss_mb())
            print(f"[soak {k + 1}/{TRIALS}] {len(crashes)} crashes, peak RSS {rss[-1]:.0f} MB, "
                  f"{time.time() - t0:.0f} s", flush=True)
    unclassified = [r for r in rows if not r["success"] and r["failure_reason"] not in FAILURE_REASONS]
    report = {"trials": TRIALS, "crashes": crashes, "unclassified": unclassified,
              "successes": sum(r["success"] for r in rows),
              "by_setup": {s: {"trials": sum(r["setup"] == s for r in rows),
                               "successes": sum(r["success"] for r in rows if r["setup"] == s)} for s in (*setups, "file")},
              "peak_rss_mb": rss, "seconds": round(time.time() - t0)}
    (OUT / "report.json").write_text(json.dumps(report, indent=1))
    print(json.dumps({k: v for k, v in report.items() if k != "peak_rss_mb"} | {"rss_start_end_mb": [rss[0], rss[-1]]}))
    assert not crashes and not unclassified
    first_half = rss[len(rss) // 2]
    assert rss[-1] <= first_half * 1.1 + 50, rss   # flat after warm-up: no leak per trial
