"""graspapp report turns trial and eval summaries into markdown tables and PNG figures."""

import json
import subprocess
import sys

from graspapp.execution.runlog import summarize


def record(obj, ok):
    return {"object": obj, "seed": 0, "robot": "fr3", "generator": "antipodal", "success": ok,
            "failure_reason": None if ok else "slipped during lift", "stages": [{"name": "plan", "seconds": 0.1}]}


def test_report_from_trial_and_eval_summaries(tmp_path):
    a, b, e = tmp_path / "a", tmp_path / "b", tmp_path / "eval"
    for d, recs in ((a, [record("cube", True), record("cube", False), record("mug", True)]),
                    (b, [record("cube", True), record("mug", False)])):
        d.mkdir()
        (d / "summary.json").write_text(json.dumps(summarize(recs)))
    e.mkdir()
    row = lambda s: {"object": "x", "generators": {"antipodal": {"success": s, "generate_s": 0.1, "top1": None}}}  # noqa: E731
    stats = {"median": 0.5, "q25": 0.4, "q75": 0.6, "mean": 0.5, "objects": 2, "generate_s_median": 0.1,
             "top1": None, "top10": None}
    (e / "summary.json").write_text(json.dumps({"settings": {"view": "single"}, "objects": 2, "filtered_out": 1,
                                                "generators": {"antipodal": stats},
                                                "generators_filtered": {"antipodal": {**stats, "objects": 1}},
                                                "per_object": [row(0.4), row(0.6)]}))
    r = subprocess.run([sys.executable, "-m", "graspapp.cli.main", "report", a, b, e, "--out", tmp_path / "rep"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    md = (tmp_path / "rep" / "report.md").read_text()
    assert "| a | fr3 | antipodal | 2/3 = 66.7% | 21%-94% |" in md
    assert "| cube | 1/2 | 1/1 |" in md and "| mug | 1/1 | 0/1 |" in md
    assert "| eval | single | antipodal | 2 | 0.500 |" in md and "| 1, 0.500 |" in md
    for png in ("picks_per_object.png", "success_eval.png", "success_vs_time_eval.png"):
        assert (tmp_path / "rep" / png).stat().st_size > 1000
    bad = subprocess.run([sys.executable, "-m", "graspapp.cli.main", "report", tmp_path, "--out", tmp_path / "x"],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "no summary.json" in bad.stderr


def test_the_summary_counts_executed_grasps_by_the_generator_that_proposed_them():
    recs = [dict(record("cube", True), generator="graspldm", chosen_grasp={"generator": "graspldm"}),
            dict(record("cube", True), generator="graspldm", chosen_grasp={"generator": "antipodal"}),
            dict(record("mug", False), generator="graspldm", chosen_grasp={"generator": "antipodal"}),
            dict(record("mug", False), generator="graspldm", failure_reason="no IK")]   # nothing executed
    assert summarize(recs)["executed_by_generator"] == {"graspldm": {"executed": 1, "successes": 1},
                                                        "antipodal": {"executed": 2, "successes": 1}}
