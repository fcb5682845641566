"""The wheel carries everything a user runs: built from this tree, installed into a fresh
venv (its dependencies taken from this one's site-packages), run from another folder."""

import json
import subprocess
import sys
import sysconfig
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_the_package_list_is_complete():
    """pyproject lists packages explicitly (robots/ and configs/ map into the package): a new
    subpackage missing from the list would be left out of the wheel."""
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "graspapp").rglob("__init__.py")}
    assert found | {"graspapp._robots", "graspapp._configs"} == listed


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("wheel")
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-w", tmp, ROOT],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    (wheel,) = tmp.glob("graspapp-*.whl")
    venv = tmp / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", venv], check=True, timeout=300)
    site = next((venv / "lib").glob("python3*/site-packages"))
    # dependencies from this environment's site-packages (after the venv's own, so the
    # wheel's graspapp comes first: checked below)
    (site / "deps.pth").write_text(f"import site; site.addsitedir({sysconfig.get_paths()['purelib']!r})\n")
    r = subprocess.run([sys.executable, "-m", "pip", "--python", venv / "bin" / "python", "install", "--no-deps",
                        wheel], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    work = tmp / "elsewhere"
    work.mkdir()
    return venv / "bin", work


def test_the_wheel_runs_a_trial_and_a_grasp_from_another_folder(installed, tmp_path):
    bin_, work = installed
    where = subprocess.run([bin_ / "python", "-c", "import graspapp, graspapp.robots as r; "
                            "print(graspapp.__file__); print(r.robots_dir()); print(r.configs_dir())"],
                           capture_output=True, text=True, cwd=work, timeout=120)
    assert where.returncode == 0, where.stderr
    pkg, robots, configs = where.stdout.split()
    assert str(ROOT) not in pkg and str(ROOT) not in robots and str(ROOT) not in configs
    r = subprocess.run([bin_ / "graspapp", "trial", "--object", "cube_5cm", "--trials", "1", "--out", tmp_path / "t"],
                       capture_output=True, text=True, cwd=work, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    rec = json.loads((tmp_path / "t" / "trials.jsonl").read_text())
    assert rec["generator"] == "graspldm" and rec["stages"][0]["status"] == "ok"
    obs = tmp_path / "obs.npz"
    r = subprocess.run([bin_ / "graspapp", "trial", "--object", "cube_5cm", "--trials", "1", "--out", tmp_path / "t2",
                        "--save-observation", "--generator", "antipodal", "--ranker", "analytic"],
                       capture_output=True, text=True, cwd=work, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    import cv2
    import numpy as np
    o = np.load(next((tmp_path / "t2").glob("*_observation.npz")))
    cv2.imwrite(str(tmp_path / "d.png"), np.round(o["depth"] * 1000).astype(np.uint16))
    cv2.imwrite(str(tmp_path / "m.png"), o["mask"].astype(np.uint8) * 255)
    (tmp_path / "K.json").write_text(json.dumps({"K": o["K"].tolist(), "width": int(o["depth"].shape[1]),
                                                 "height": int(o["depth"].shape[0])}))
    r = subprocess.run([bin_ / "graspapp", "grasp", "--depth", tmp_path / "d.png", "--mask", tmp_path / "m.png",
                        "--intrinsics", tmp_path / "K.json", "--out", obs], capture_output=True, text=True, cwd=work,
                       timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    assert len(np.load(obs)["poses"]) > 0
