"""eval labels-vs-picks: positively labelled dataset grasps executed by the arm in the cell."""

import json

from graspapp.data.generate import DataPreset, generate
from graspapp.evaluation import labels_vs_picks


def test_labels_vs_picks_executes_positive_grasps(tmp_path):
    generate(DataPreset(families=("small_box", "food_can"), objects_per_family=1, candidates_per_object=120,
                        test_fraction=1.0), tmp_path)
    s = labels_vs_picks(tmp_path, "fr3", objects=None, poses=2, grasps=20)
    assert s["objects"] == 2 and sum(len(r["attempts"]) for r in s["per_object"]) == 4
    # a positive grasp of the small box is reachable in one of its two resting poses (in the
    # other, every one would need backing off until a pad is left on the box's edge)
    assert s["executed"] >= 1, s["outcomes"]
    assert set(s["outcomes"]) <= {"success", "unreachable", "object unstable on support", "missed grasp",
                                  "slipped during lift", "dropped during transfer", "missed bin", "safety stop",
                                  "collision during execution"}
    assert s["as_labelled"]["executed"] + s["backed_off"]["executed"] == s["executed"]
    assert s["level"]["executed"] + s["tilted"]["executed"] == s["executed"]
    tilts = [a["tilt"] for r in s["per_object"] for a in r["attempts"] if "tilt" in a]
    assert len(tilts) == s["executed"] and all(0 <= t <= 1 for t in tilts)
    json.dumps(s)
