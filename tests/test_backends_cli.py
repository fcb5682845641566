"""Every registered generator and ranker runs from the CLI on a rendered capture with its
own defaults, and a misspelt backend option is a one-line error listing the valid ones."""

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from graspapp.config import from_dict
from graspapp.errors import ConfigError
from graspapp.pipeline import Pipeline, PipelineConfig
from conftest import in_pipeline_order


def graspapp(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "graspapp.cli.main", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd, timeout=600)


def listed(what: str) -> list[str]:
    r = graspapp("list", what)
    assert r.returncode == 0, r.stderr
    (line,) = r.stdout.strip().splitlines()
    return line.split(":", 1)[1].strip().split(", ")


@pytest.fixture(scope="module")
def capture(tmp_path_factory):
    """depth / mask / intrinsics / pose files of a rendered box, and a grasp NPZ for `file`."""
    from conftest import write_box_capture

    d = tmp_path_factory.mktemp("capture")
    write_box_capture(d)
    args = ["--depth", d / "depth.png", "--mask", d / "mask.png", "--intrinsics", d / "K.json",
            "--camera-pose", d / "pose.json"]
    r = graspapp("grasp", *args, "--generator", "antipodal", "--ranker", "analytic", "--out", d / "seed.npz")
    assert r.returncode == 0, r.stderr
    # an "external" program: reads the observation NPZ, writes grasps (here: the seed file's)
    (d / "ext.py").write_text(textwrap.dedent(f"""
        import sys, numpy as np
        obs = np.load(sys.argv[1])
        assert obs["points"].shape[1] == 3
        g = dict(np.load({str(d / 'seed.npz')!r}))
        np.savez(sys.argv[2], poses=g["poses"], widths=g["widths"], frame=g["frame"])
    """))
    return d, args


# options a backend cannot run without; every other registered backend must run on its defaults
REQUIRED = {"file": lambda d: [f"generator.options.file.path={d / 'seed.npz'}"],
            "external": lambda d: [f"generator.options.external.command={sys.executable} {d / 'ext.py'} "
                                   "{input} {output}"]}


@pytest.mark.parametrize("generator", listed("generators"))
def test_every_generator_runs_from_the_cli(generator, capture, tmp_path):
    d, args = capture
    sets = sum((["--set", s] for s in REQUIRED.get(generator, lambda d: [])(d)), [])
    out = tmp_path / "g.npz"
    r = graspapp("grasp", *args, "--generator", generator, "--ranker", "analytic", *sets, "--out", out)
    assert r.returncode == 0, r.stderr
    g = np.load(out)
    assert str(g["frame"]) == "world" and len(g["poses"]) > 0
    tcp = g["poses"][:, :3, 3] + g["poses"][:, :3, 2] * 0.1034  # FR3's Franka hand
    assert np.all(np.abs(tcp - [0, 0, 0.05]) <= np.array([0.03, 0.02, 0.05]) + 0.02), generator


@pytest.mark.parametrize("ranker", listed("rankers"))
def test_every_ranker_runs_from_the_cli(ranker, capture, tmp_path):
    d, args = capture
    out = tmp_path / "g.npz"
    r = graspapp("grasp", *args, "--generator", "antipodal", "--ranker", ranker, "--out", out)
    assert r.returncode == 0, r.stderr
    g = np.load(out)
    assert len(g["poses"]) > 0 and in_pipeline_order(g)


def test_a_trial_with_the_baseline_takes_its_own_defaults(tmp_path):
    """The README's baseline: another generator and ranker, no other flag."""
    r = graspapp("trial", "--object", "cube_5cm", "--trials", "1", "--generator", "antipodal",
                 "--ranker", "analytic", "--out", tmp_path)
    assert r.returncode == 0, r.stderr
    rec = json.loads((tmp_path / "trials.jsonl").read_text())
    assert rec["generator"] == "antipodal" and rec["ranker"] == "analytic"
    # a backend chosen on the command line runs alone: the config's fallback is cleared
    assert "fallback" not in json.loads((tmp_path / "config.json").read_text())["generator"]


def test_the_fallback_generator_is_built_from_its_own_options():
    pipe = Pipeline(from_dict(PipelineConfig, {"generator": {"name": "graspvae"}}))
    assert pipe.cfg.generator.fallback == "antipodal" and pipe.fallback.name == "antipodal"
    assert Pipeline(from_dict(PipelineConfig, {"generator": {"name": "antipodal"}})).fallback is None  # itself
    assert Pipeline(from_dict(PipelineConfig, {"generator": {"name": "graspvae", "fallback": ""}})).fallback is None


@pytest.mark.parametrize("override, message", [
    ("generator.options.graspldm.samplr=ddpm", "generator 'graspldm' has no option samplr; valid: weights, sampler"),
    ("generator.options.sampler=ddpm", "generator.options is one table per generator"),
    ("generator.options.grasplm.sampler=ddpm", "'grasplm' is not a generator"),
    ("ranking.options.analytic.weights=x", "ranker 'analytic' has no option weights; valid: fill_points"),
    ("generator.fallback=antipodl", "unknown generator 'antipodl'; valid: antipodal,"),
])
def test_unknown_backend_options_are_one_line_errors(override, message, tmp_path):
    r = graspapp("trial", "--object", "cube_5cm", "--set", override, "--out", tmp_path)
    assert r.returncode == 2 and message in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not (tmp_path / "trials.jsonl").exists()


def test_each_ranker_brings_its_threshold():
    assert Pipeline(from_dict(PipelineConfig, {"ranking": {"name": "analytic"},
                                               "generator": {"name": "antipodal"}})).threshold == 0.3
    assert Pipeline(from_dict(PipelineConfig, {"ranking": {"name": "classifier"},
                                               "generator": {"name": "antipodal"}})).threshold == 0.5
    assert Pipeline(from_dict(PipelineConfig, {"generator": {"name": "antipodal"}})).threshold == 0.3  # the default
    assert Pipeline(from_dict(PipelineConfig, {"ranking": {"threshold": 0.7},
                                               "generator": {"name": "antipodal"}})).threshold == 0.7
    with pytest.raises(ConfigError, match="threshold must be in"):
        from_dict(PipelineConfig, {"ranking": {"threshold": 3.0}})
    with pytest.raises(ConfigError, match="num_grasps must be 1-10000"):
        from_dict(PipelineConfig, {"generator": {"num_grasps": -5}})


def test_bench_sampling_times_every_sampler_in_one_run(tmp_path, capsys):
    """``graspapp bench sampling`` builds each sampler, times them in interleaved repeats and
    writes one row per sampler (seconds for 100 and 1000 grasps) and the CPU share stolen meanwhile."""
    from graspapp.cli.main import main
    assert main(["bench", "sampling", "--repeats", "2", "--samplers", "dpmsolver++:clearance=0,unipc:clearance=0",
                 "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    rows = {r["sampler"]: r for r in summary["samplers"]}
    assert list(rows) == ["dpmsolver++:clearance=0", "unipc:clearance=0"]
    if sys.platform.startswith("linux"):  # /proc/stat's steal column; None elsewhere
        assert 0.0 <= summary["cpu_steal"] <= 1.0
    assert all(0 < r["100_s"] < r["1000_s"] for r in rows.values()), rows
    assert rows["unipc:clearance=0"]["guidance"] == 3.0
    out = capsys.readouterr().out
    assert "repeat 2 of 2" in out and "CPU time stolen by the hypervisor during the run" in out


def test_stolen_time_is_the_steal_column_over_all_columns(monkeypatch):
    """user nice system idle iowait irq softirq steal: 30 of 100 ticks stolen."""
    from graspapp.cli.common import StolenTime
    reads = iter([[0] * 10, [40, 0, 10, 20, 0, 0, 0, 30, 0, 0]])
    monkeypatch.setattr(StolenTime, "_read", staticmethod(lambda: next(reads)))
    steal = StolenTime()
    assert steal.share() == 0.3
    monkeypatch.setattr(StolenTime, "_read", staticmethod(lambda: None))
    assert StolenTime().share() is None and "not known" in StolenTime.line(None)
