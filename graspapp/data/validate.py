"""Agreement of this engine's physics labels with ACRONYM's FleX labels, and repeatability.

Example::

    report = validate_against_flex(sorted(Path("acronym/grasps").glob("*.h5")), per_file=100, seed=0)
    report["accuracy"], report["kappa"], report["confusion"]
"""

from __future__ import annotations

from contextlib import nullcontext
from dataclasses import asdict
from pathlib import Path

import numpy as np

from graspapp.data.acronym import read_acronym
from graspapp.robots import load_gripper
from graspapp.labeller import GraspObject, GraspTestConfig, GraspTester


def agreement(ours: np.ndarray, theirs: np.ndarray) -> dict:
    """Confusion matrix (rows: FleX 1/0, columns: ours 1/0), accuracy and Cohen's kappa."""
    ours, theirs = np.asarray(ours, bool), np.asarray(theirs, bool)
    n = len(ours)
    tp, tn = int((ours & theirs).sum()), int((~ours & ~theirs).sum())
    fp, fn = int((ours & ~theirs).sum()), int((~ours & theirs).sum())
    acc = (tp + tn) / n if n else 0.0
    pe = ((tp + fp) * (tp + fn) + (tn + fn) * (tn + fp)) / n**2 if n else 0.0
    kappa = (acc - pe) / (1 - pe) if pe < 1 else 0.0
    return {"n": n, "confusion": {"flex1_ours1": tp, "flex1_ours0": fn, "flex0_ours1": fp, "flex0_ours0": tn},
            "accuracy": round(acc, 4), "kappa": round(kappa, 4),
            "flex_positive_rate": round(float(theirs.mean()), 4) if n else 0.0,
            "our_positive_rate": round(float(ours.mean()), 4) if n else 0.0}


def _label_file(job) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Our labels, FleX's, and (``repeat``) whether a re-test in reverse order agreed."""
    path, idx, cfg, repeat = job
    rec = read_acronym(path)
    with GraspTester(load_gripper("franka_hand"), GraspObject.from_record(rec), cfg) as tester:
        labels = np.array([tester.test(rec.transforms[i]).success for i in idx])
        again = None
        if repeat:
            again = np.array([tester.test(rec.transforms[i]).success for i in idx[::-1]])[::-1] == labels
    return labels, rec.success[idx], again


def validate_against_flex(files: list[Path], per_file: int = 100, seed: int = 0,
                          cfg: GraspTestConfig = GraspTestConfig(), repeat: bool = True, progress=None,
                          workers: int = 1) -> dict:
    """Agreement on ``per_file`` random grasps of each file (one worker process per file
    at a time; the labels do not depend on the split, a test's result depends on its grasp
    alone)."""
    from graspapp.data.generate import worker_pool

    rng = np.random.default_rng(seed)
    jobs = []
    for f in files:
        n = len(read_acronym(f).transforms)
        jobs.append((f, np.sort(rng.choice(n, min(per_file, n), replace=False)), cfg, repeat))
    ours, theirs, again, per = [], [], [], []
    with worker_pool(workers) if workers > 1 else nullcontext() as pool:
        results = pool.imap(_label_file, jobs) if pool else map(_label_file, jobs)
        for k, (f, (labels, flex, same)) in enumerate(zip(files, results)):
            ours.append(labels)
            theirs.append(flex)
            if same is not None:
                again.append(same)
            per.append({"file": f.name, **agreement(labels, flex)})
            if progress:
                progress(k + 1, len(files))
    report = agreement(np.concatenate(ours), np.concatenate(theirs))
    report["repeatability"] = round(float(np.concatenate(again).mean()), 4) if again else None
    report["test"] = asdict(cfg)
    report["per_file"] = per
    return report
