"""The run folder of ``graspapp trial`` and ``graspapp pick``: ``trials.jsonl`` (one record a
line, appended as each attempt ends), ``config.toml`` (the resolved config) and
``summary.json``; crash-safe and resumable.

- An append is one ``write`` of a whole line on an ``O_APPEND`` descriptor, then ``fsync``:
  a complete line or nothing. A torn last line (a crash during the write) is cut off on the
  next open, and that attempt reruns.
- Each record carries the hash of the resolved config; a folder holds one config only: opening
  it with another is refused with the keys that differ, so one summary never mixes two.
- The resume key is (object, seed, robot, generator, ranker, config hash).

Example::

    log = RunLog(Path("out/run"), config_dict)
    if not log.done(key): log.append(record)
"""

from __future__ import annotations

import hashlib
import json
import os
import statistics
from collections import Counter
from pathlib import Path

import numpy as np

from graspapp.errors import ConfigError


def _flat(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out |= _flat(v, f"{prefix}{k}.")
        else:
            out[f"{prefix}{k}"] = v
    return out


def config_hash(config: dict) -> str:
    return hashlib.sha256(json.dumps(config, sort_keys=True, default=str).encode()).hexdigest()[:16]


def stage_dict(s) -> dict:
    """A StageResult as a record's JSON."""
    return {"name": s.name, "status": s.status, "seconds": round(s.seconds, 4), **({"detail": s.detail} if s.detail else {})}


def record_key(r: dict) -> tuple:
    return r["object"], r["seed"], r["robot"], r["generator"], r.get("ranker"), r.get("config_hash")


class RunLog:
    def __init__(self, folder: Path, config: dict, config_text: str):
        self.folder, self.config, self.hash = folder, config, config_hash(config)
        folder.mkdir(parents=True, exist_ok=True)
        saved = folder / "config.json"
        if saved.exists():
            old = json.loads(saved.read_text())
            if config_hash(old) != self.hash:
                a, b = _flat(old), _flat(json.loads(json.dumps(config, default=str)))  # as saved: tuples are lists
                diff = sorted(k for k in a.keys() | b.keys() if a.get(k, "unset") != b.get(k, "unset"))
                shown = ", ".join(f"{k} {a.get(k, 'unset')} -> {b.get(k, 'unset')}" for k in diff[:8])
                raise ConfigError(f"'{folder}' holds trials of another config ({shown}); rerun with that config "
                                  "to resume (a default that changed since: pass its old value with --set), "
                                  "or use another --out")
        else:
            _atomic_write(saved, json.dumps(config, indent=1, sort_keys=True))
            _atomic_write(folder / "config.toml", config_text)
        self.path = folder / "trials.jsonl"
        self.records = self._read()

    def _read(self) -> list[dict]:
        if not self.path.exists():
            return []
        data = self.path.read_bytes()
        records, good = [], 0
        for line in data.splitlines(keepends=True):
            try:
                if not line.endswith(b"\n"):
                    raise ValueError("torn")
                records.append(json.loads(line))
            except ValueError:  # a line cut by a crash: only ever the last one
                break
            good += len(line)
        if good < len(data):
            with self.path.open("r+b") as fh:
                fh.truncate(good)
        return records

    def done(self, key: tuple) -> dict | None:
        return next((r for r in self.records if record_key(r) == key), None)

    def append(self, record: dict) -> None:
        record = {**record, "config_hash": self.hash}
        line = (json.dumps(record) + "\n").encode()
        fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            os.write(fd, line)
            os.fsync(fd)
        finally:
            os.close(fd)
        self.records.append(record)

    def write_summary(self, records: list[dict]) -> dict:
        summary = summarize(records)
        _atomic_write(self.folder / "summary.json", json.dumps(summary, indent=2))
        return summary


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    tmp.replace(path)


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval of k successes in n trials."""
    if n == 0:
        return 0.0, 1.0
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return round(float(max(0.0, c - h)), 4), round(float(min(1.0, c + h)), 4)


def summarize(records: list[dict]) -> dict:
    n = len(records)
    ok = sum(r["success"] for r in records)
    stage_times: dict[str, list[float]] = {}
    for r in records:
        for s in r["stages"]:
            stage_times.setdefault(s["name"], []).append(s["seconds"])
    per_object: dict[str, list[bool]] = {}
    for r in records:
        per_object.setdefault(r["object"], []).append(r["success"])
    t2p = [r["observation_to_plan_s"] for r in records if r.get("observation_to_plan_s") is not None
           and r["failure_reason"] not in ("no IK", "no collision-free plan")]
    executed: dict[str, list[bool]] = {}  # by the backend whose grasp was executed (a fallback's too)
    for r in records:
        if r.get("chosen_grasp"):
            executed.setdefault(r["chosen_grasp"].get("generator", r["generator"]), []).append(r["success"])
    return {
        "trials": n, "successes": ok, "success_rate": round(ok / n, 4) if n else 0.0,
        "success_interval_95": wilson(ok, n),
        "failures_by_reason": dict(Counter(r["failure_reason"] for r in records if not r["success"])),
        "median_stage_seconds": {k: round(statistics.median(v), 4) for k, v in stage_times.items()},
        "median_observation_to_plan_seconds": round(statistics.median(t2p), 4) if t2p else None,
        "per_object_success_rate": {k: round(sum(v) / len(v), 3) for k, v in per_object.items()},
        "per_object": {k: {"successes": int(sum(v)), "trials": len(v), "interval_95": wilson(int(sum(v)), len(v))}
                       for k, v in per_object.items()},
        "robots": sorted({r["robot"] for r in records}), "generators": sorted({r["generator"] for r in records}),
        "executed_by_generator": {k: {"executed": len(v), "successes": int(sum(v))} for k, v in executed.items()},
    }
