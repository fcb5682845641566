"""Agreement of this engine's physics labels with ACRONYM's FleX labels, and repeatability.

Example::

    report = validate_against_flex(sorted(Path("acronym/grasps").glob("*.h5")), per_file=100, seed=0)
    report["accuracy"], report["kappa"], report["confusion"]
"""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path

import numpy as np

from graspapp.data.acronym import read_acronym
from graspapp.robots import load_gripper
from graspapp.sim.grasp_test import GraspObject, GraspTestConfig, GraspTester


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


def validate_against_flex(files: list[Path], per_file: int = 100, seed: int = 0,
                          cfg: GraspTestConfig = GraspTestConfig(), repeat: bool = True, progress=None) -> dict:
    gripper = load_gripper("franka_hand")
    rng = np.random.default_rng(seed)
    ours, theirs, again, per = [], [], [], []
    for k, f in enumerate(files):
        rec = read_acronym(f)
        idx = np.sort(rng.choice(len(rec.transforms), min(per_file, len(rec.transforms)), replace=False))
        obj = GraspObject.from_record(rec)
        with GraspTester(gripper, obj, cfg) as tester:
            labels = np.array([tester.test(rec.transforms[i]).success for i in idx])
            if repeat:
                again.append(np.array([tester.test(rec.transforms[i]).success for i in idx[::-1]])[::-1] == labels)
        ours.append(labels)
        theirs.append(rec.success[idx])
        per.append({"file": f.name, **agreement(labels, rec.success[idx])})
        if progress:
            progress(k + 1, len(files))
    report = agreement(np.concatenate(ours), np.concatenate(theirs))
    report["repeatability"] = round(float(np.concatenate(again).mean()), 4) if again else None
    report["test"] = asdict(cfg)
    report["per_file"] = per
    return report
