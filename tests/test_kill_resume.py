"""kill -9 at a random point of each resumable job (trial, data generate, a training stage),
then the same command again: nothing lost, duplicated or mixed, and the result equals an
uninterrupted run. The kill time is drawn from GRASPAPP_KILL_SEED (default 0), printed."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from graspapp.data.acronym import read_acronym

SEED = int(os.environ.get("GRASPAPP_KILL_SEED", "0"))


def cli(*args) -> list[str]:
    return [sys.executable, "-m", "graspapp.cli.main", *map(str, args)]


def run(*args, **kw):
    return subprocess.run(cli(*args), capture_output=True, text=True, timeout=900, **kw)


def kill_when(args, ready, rng, max_delay: float):
    """Start the command, wait until ``ready()`` holds, then SIGKILL it after a random delay."""
    proc = subprocess.Popen(cli(*args), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    t0 = time.monotonic()
    while not ready():
        assert proc.poll() is None, "the job ended before it could be killed"
        assert time.monotonic() - t0 < 600
        time.sleep(0.05)
    delay = float(rng.uniform(0, max_delay))
    print(f"killing after {delay:.2f} s (GRASPAPP_KILL_SEED={SEED})")
    time.sleep(delay)
    finished = proc.poll() is not None
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:  # it had already finished
        pass
    proc.wait(30)
    return finished


def test_trial(tmp_path):
    rng = np.random.default_rng([SEED, 1])
    out = tmp_path / "run"
    args = ["trial", "--object", "cube_5cm", "--object", "sphere_6cm", "--trials", "2", "--out", out,
            "--generator", "antipodal", "--ranker", "analytic"]
    log = out / "trials.jsonl"
    kill_when(args, lambda: log.exists() and log.stat().st_size > 0, rng, 4.0)
    with log.open("ab") as fh:      # and a line torn by a crash in the middle of a write
        fh.write(b'{"seed": 1, "object": "sphere_6cm", "rob')
    r = run(*args)
    assert r.returncode == 0, r.stderr
    records = [json.loads(line) for line in log.read_text().splitlines()]
    keys = [(x["object"], x["seed"]) for x in records]
    assert sorted(keys) == sorted({("cube_5cm", 0), ("cube_5cm", 1), ("sphere_6cm", 0), ("sphere_6cm", 1)})
    assert len({x["config_hash"] for x in records}) == 1
    summary = json.loads((out / "summary.json").read_text())
    assert summary["trials"] == 4
    other = run("trial", "--object", "cube_5cm", "--trials", "2", "--out", out, "--generator", "antipodal",
                "--ranker", "classifier")
    assert other.returncode == 2 and "another config" in other.stderr and "ranking.name analytic -> classifier" in \
        other.stderr, other.stderr


def test_a_changed_code_default_refuses_to_resume(tmp_path, monkeypatch):
    """A run folder keeps the options of the backends in use with their code defaults: once a
    default changes (here GraspLDM's clearance), the folder is refused, naming the key, instead
    of resumed with trials of the old behaviour."""
    from graspapp.cli.common import config_toml
    from graspapp.cli.trial import result_config
    from graspapp.config import from_dict
    from graspapp.errors import ConfigError
    from graspapp.execution.runlog import RunLog
    from graspapp.generators.base import REGISTRY
    from graspapp.pipeline import PipelineConfig
    cfg = from_dict(PipelineConfig, {})
    assert result_config(cfg)["generator"]["options"]["graspldm"]["clearance"] == 0.003
    RunLog(tmp_path, result_config(cfg), config_toml(cfg))
    RunLog(tmp_path, result_config(cfg), config_toml(cfg))          # the same code: resumes
    options = REGISTRY.options
    monkeypatch.setattr(REGISTRY, "options",
                        lambda name: options(name) | ({"clearance": 0.0} if name == "graspldm" else {}))
    with pytest.raises(ConfigError, match=r"generator\.options\.graspldm\.clearance 0\.003 -> 0\.0") as e:
        RunLog(tmp_path, result_config(cfg), config_toml(cfg))
    assert "depths" not in str(e.value)     # a tuple default, read back as a list, is the same value


def _labels(folder: Path) -> dict:
    return {h5.name: read_acronym(h5).qualities["object_in_gripper"].tolist()
            for h5 in sorted((folder / "grasps").glob("*.h5"))}


def test_data_generate(tmp_path):
    rng = np.random.default_rng([SEED, 2])
    sets = ["--set", "families=['cube', 'cylinder', 'capsule']", "--set", "objects_per_family=2",
            "--set", "candidates_per_object=300", "--set", "random_urdfs=0"]
    ref = tmp_path / "ref"
    assert run("data", "generate", "--out", ref, "--workers", "1", *sets).returncode == 0
    out = tmp_path / "ds"
    work = out / "work"
    kill_when(["data", "generate", "--out", out, "--workers", "1", *sets],
              lambda: work.exists() and any(work.glob("*.npz")), rng, 6.0)
    r = run("data", "generate", "--out", out, "--workers", "1", *sets)
    assert r.returncode == 0, r.stderr
    assert _labels(out) == _labels(ref) and len(_labels(ref)) == 6
    assert not any(work.glob("*")) and not list(out.rglob("*.tmp*"))
    m = json.loads((out / "manifest.json").read_text())
    assert len(m) == 6 and len({o["file"] for o in m}) == 6


@pytest.fixture(scope="module")
def tiny_data(tmp_path_factory):
    from graspapp.data.generate import DataPreset, generate
    from graspapp.data.render import render_dataset

    out = tmp_path_factory.mktemp("tds")
    generate(DataPreset(families=("cube", "cylinder"), objects_per_family=2, candidates_per_object=30,
                        test_fraction=0.3), out)
    render_dataset(out, views=2)
    return out


def test_train_stage(tiny_data, tmp_path):
    from safetensors.torch import load_file

    rng = np.random.default_rng([SEED, 3])
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(f"""data = "{tiny_data}"
num_points = 128
threads = 1
[model]
shape_dim = 16
vae_width = 16
vae_blocks = 1
pvcnn_hidden = 32
pvcnn_channels = [8, 8]
pvcnn_resolutions = [8, 4]
[vae]
steps = 300
batch = 2
grasps_per_object = 8
log_every = 10
save_every = 20
""")
    ref = tmp_path / "ref"
    assert run("train", "vae", "--out", ref, "--config", cfg).returncode == 0
    out = tmp_path / "run"
    killed_early = not kill_when(["train", "vae", "--out", out, "--config", cfg],
                                 lambda: (out / "vae_state.pt").exists(), rng, 3.0)
    card = json.loads((out / "vae.json").read_text())
    assert card["steps_done"] < 300 or not killed_early
    from graspapp.errors import InputError
    from graspapp.models.checkpoint import load_part
    if card["steps_done"] < 300:          # a half-trained stage is refused, not loaded
        with pytest.raises(InputError, match="unfinished"):
            load_part(out, "vae")
    r = run("train", "vae", "--out", out, "--config", cfg)
    assert r.returncode == 0, r.stderr
    a, b = load_file(out / "vae.safetensors"), load_file(ref / "vae.safetensors")
    assert a.keys() == b.keys() and all((a[k] == b[k]).all() for k in a)
    rows = (out / "vae_metrics.csv").read_text().strip().splitlines()[1:]
    assert [int(r.split(",")[0]) for r in rows] == list(range(10, 301, 10))   # no row lost or repeated
