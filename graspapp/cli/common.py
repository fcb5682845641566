"""Shared CLI plumbing: config loading with overrides, progress lines."""

from __future__ import annotations

import itertools
import sys
import time
from pathlib import Path

from graspapp.config import apply_overrides, from_dict, read_toml, to_dict
from graspapp.pipeline import PipelineConfig, with_robot_defaults
from graspapp.robots import configs_dir

DEFAULT_CONFIG = configs_dir() / "pipeline.toml"


def new_run_dir(prefix: str) -> Path:
    """``out/<prefix>-<date>-<time>``, made now; with -2, -3, ... when a run started in the
    same second has it (two commands started together must not share a folder)."""
    base = Path("out") / time.strftime(f"{prefix}-%Y%m%d-%H%M%S")
    base.parent.mkdir(parents=True, exist_ok=True)
    for k in itertools.count(1):
        path = base if k == 1 else base.with_name(f"{base.name}-{k}")
        try:
            path.mkdir()
            return path
        except FileExistsError:
            pass


def add_config_args(p) -> None:
    p.add_argument("--config", type=Path, default=None,
                   help=f"pipeline config TOML (default: {DEFAULT_CONFIG.name} when present)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override a config value, e.g. --set ranking.threshold=0.4 (repeatable)")


def add_test_settings_arg(p, example: str) -> None:
    """``--set KEY=VALUE`` for grasp-test settings (the data preset's ``[test]`` keys)."""
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help=f"a grasp-test setting, e.g. --set {example} (the preset's [test] keys)")


def test_settings(args):
    """The ``GraspTestConfig`` of ``--set KEY=VALUE`` (unknown keys: a one-line error)."""
    from graspapp.labeller import GraspTestConfig

    return from_dict(GraspTestConfig, apply_overrides({}, args.overrides), "--set")


def pipeline_config(args, **flags) -> PipelineConfig:
    """Config file, then --set overrides, then explicit flags (``None`` = not given). A
    ``generator.name`` flag (``--generator``) clears ``generator.fallback`` unless --set
    gives one: a backend chosen on the command line is measured alone."""
    path = args.config or (DEFAULT_CONFIG if DEFAULT_CONFIG.exists() else None)
    data = read_toml(path) if path else {}
    data = apply_overrides(data, args.overrides)
    if flags.get("generator.name") is not None and "fallback" not in apply_overrides({}, args.overrides).get(
            "generator", {}):
        data.setdefault("generator", {})["fallback"] = ""
    for key, value in flags.items():
        if value is not None:
            node = data
            *head, last = key.split(".")
            for h in head:
                node = node.setdefault(h, {})
            node[last] = value
    return from_dict(PipelineConfig, data, str(path or "config"))


def config_toml(cfg: PipelineConfig) -> str:
    """The resolved config as TOML text (saved beside every output)."""
    def emit(d: dict, prefix: str = "") -> list[str]:
        flat = [f"{k} = {_toml_value(v)}" for k, v in d.items() if not isinstance(v, dict)]
        out = ([f"[{prefix}]"] if prefix and flat else []) + flat
        for k, v in d.items():
            if isinstance(v, dict):
                out += [""] + emit(v, f"{prefix}.{k}" if prefix else k)
        return out
    return "\n".join(emit(to_dict(with_robot_defaults(cfg)))) + "\n"


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return f'"{v}"'


class Progress:
    """One line per step on stderr: count, rate, elapsed and ETA."""

    def __init__(self, total: int, label: str):
        self.total, self.label, self.t0, self.done = total, label, time.time(), 0

    def step(self, text: str) -> None:
        self.done += 1
        el = time.time() - self.t0
        eta = el / self.done * (self.total - self.done)
        print(f"[{self.label} {self.done}/{self.total}] {text}  ({el:.0f} s elapsed, ETA {eta:.0f} s)",
              file=sys.stderr, flush=True)


class StolenTime:
    """The share of CPU time a hypervisor took from this virtual machine between the
    object's creation and ``share()``: /proc/stat's steal column over all its columns
    (Linux; None where the file or the column is missing). A timing measured at a steal
    share s ran on about 1 - s of the CPU."""

    def __init__(self):
        self.start = self._read()

    @staticmethod
    def _read() -> list[int] | None:
        try:
            fields = Path("/proc/stat").read_text().splitlines()[0].split()
        except OSError:
            return None
        return [int(x) for x in fields[1:]] if fields[0] == "cpu" and len(fields) > 8 else None

    def share(self) -> float | None:
        end = self._read()
        if self.start is None or end is None:
            return None
        d = [b - a for a, b in zip(self.start, end)]
        return d[7] / sum(d) if sum(d) > 0 else 0.0

    @staticmethod
    def line(share: float | None) -> str:
        """The printed line for a ``share()``."""
        if share is None:
            return "CPU time stolen by the hypervisor: not known (no /proc/stat)"
        return f"CPU time stolen by the hypervisor during the run: {100 * share:.0f} %" + (
            f" (timings about {1 / (1 - share):.1f}x an idle machine's)" if 0.05 <= share < 1 else "")
