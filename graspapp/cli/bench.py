"""``graspapp bench``: speed targets as printed tables.

``graspapp bench pipeline`` times each stage of full simulated trials (perception,
generation, ranking, planning and the observation -> first executable plan total; goal:
median under 1 s on a 2-core CPU) and writes ``--out DIR/summary.json``.

``graspapp bench data`` times the data engine: labelled grasps per second on one object per
family (goal: 150 on this 2-core machine), and each object's seconds.

``graspapp bench pick RUN_DIR`` tabulates a ``graspapp pick`` run (on a real arm or a
protocol simulator): capture -> first motion command (goal: under 1 s), the whole pick
cycle, and how closely each motion's executed joints tracked the plan (max and RMS path
deviation).

``graspapp bench serve`` times the warm grasp server end to end (a client request with a
640 x 480 capture to its reply, 100 grasps, one torch thread; median and p95; goal 200 ms)
beside the per-call time of ``graspapp grasp`` on the same capture, in one run.

``graspapp bench sampling`` is the paper's Table 1 on this CPU: seconds to sample 100 and
1000 grasps per sampler (median of ``--repeats`` runs, cloud encoding and decoding included,
one torch thread), with ``--success SUMMARY`` adding the success column from a
``graspapp eval success`` summary.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from graspapp.cli.common import (Progress, StolenTime, add_config_args, add_test_settings_arg, new_run_dir,
                                 pipeline_config, test_settings)

STAGES = ("perceive", "generate", "rank", "plan")


def add_parser(sub) -> None:
    p = sub.add_parser("bench", help="speed benchmarks, printed as tables")
    bsub = p.add_subparsers(dest="bench", required=True)
    q = bsub.add_parser("pipeline", help="per-stage latency of the pick pipeline (simulated trials)")
    q.add_argument("--robot", help="fr3 or ur10e (default: config)")
    q.add_argument("--object", dest="objects", action="append", help="objects (default: 4 built-ins)")
    q.add_argument("--trials", type=int, default=5, help="poses per object")
    q.add_argument("--seed", type=int, default=0)
    q.add_argument("--out", type=Path, default=None, help="folder for summary.json")
    add_config_args(q)
    q.set_defaults(func=run_pipeline)
    s = bsub.add_parser("sampling", help="sampling time per sampler for 100 and 1000 grasps (paper Table 1)")
    s.add_argument("--weights", default="graspldm_single", help="shipped weights name or a graspapp train run")
    s.add_argument("--repeats", type=int, default=5)
    s.add_argument("--threads", type=int, default=1)
    s.add_argument("--samplers", default="graspvae,ddpm,ddim,dpmsolver++,unipc",
                   help="comma list of sampler[@guidance] (graspvae = no diffusion; ddim@1: without guidance)")
    s.add_argument("--success", type=Path, default=None, help="an eval success summary.json for the success column")
    s.add_argument("--out", type=Path, default=None, help="folder for summary.json")
    s.set_defaults(func=run_sampling)
    v = bsub.add_parser("serve", help="warm server request latency against graspapp grasp's per-call time")
    v.add_argument("--requests", type=int, default=50)
    v.add_argument("--cli-calls", type=int, default=3)
    v.add_argument("--object", default="box_small")
    add_config_args(v)
    v.set_defaults(func=run_serve)
    k = bsub.add_parser("pick", help="latency, cycle time and tracking of a graspapp pick run")
    k.add_argument("run", type=Path, help="a graspapp pick --out folder")
    k.set_defaults(func=run_pick)
    d = bsub.add_parser("data", help="grasp labelling throughput of the data engine, per object family")
    d.add_argument("--families", default="box,cylinder,mug,capsule,bowl,composite,handle,bottle",
                   help="comma list of object families (one object each)")
    d.add_argument("--candidates", type=int, default=1000, help="labelled candidates per object")
    d.add_argument("--workers", type=int, default=2)
    d.add_argument("--seed", type=int, default=7)
    d.add_argument("--out", type=Path, default=None, help="folder for summary.json (and the scratch datasets)")
    add_test_settings_arg(d, "solver_iterations=30")
    d.set_defaults(func=run_data)


def run_pipeline(args) -> int:
    from graspapp.cli.trial import expand_objects
    from graspapp.pipeline import Pipeline
    from graspapp.execution.trial import run_trial

    cfg = pipeline_config(args, robot=args.robot)
    objects = expand_objects(args.objects or ["cube_5cm", "cylinder_can", "mug_pb", "duck"])
    pipe = Pipeline(cfg)
    jobs = [(o, args.seed + k) for o in objects for k in range(args.trials)]
    progress, steal = Progress(len(jobs), "bench"), StolenTime()
    times: dict[str, list[float]] = {s: [] for s in STAGES + ("observation -> plan",)}
    for obj, seed in jobs:
        r = run_trial(pipe, obj, seed)
        for s in r["stages"]:
            if s["name"] in STAGES:
                times[s["name"]].append(s["seconds"])
        if r.get("observation_to_plan_s") is not None:
            times["observation -> plan"].append(r["observation_to_plan_s"])
        progress.step(f"{obj.name} seed {seed}")
    rows = {k: {"n": len(v), "median_s": float(np.median(v)) if v else None,
                "p90_s": float(np.percentile(v, 90)) if v else None} for k, v in times.items()}
    print(f"{'stage':22s} {'n':>4s} {'median ms':>10s} {'p90 ms':>10s}   ({cfg.robot}, {cfg.generator.name}, "
          f"{cfg.ranking.name})")
    for k, row in rows.items():
        if row["n"]:
            print(f"{k:22s} {row['n']:4d} {row['median_s'] * 1000:10.1f} {row['p90_s'] * 1000:10.1f}")
    stolen = steal.share()
    print(StolenTime.line(stolen))
    out = args.out or new_run_dir("bench-pipeline")
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps({"robot": cfg.robot, "generator": cfg.generator.name,
                                                  "ranker": cfg.ranking.name, "stages": rows,
                                                  "cpu_steal": stolen}, indent=2))
    return 0


def run_sampling(args) -> int:

    from graspapp.evaluation import generator_options
    from graspapp.generators import make_generator
    from graspapp.robots import load_gripper
    from graspapp.types import PointCloud

    gripper = load_gripper("franka_hand")
    rng = np.random.default_rng(0)
    # a 6 x 8 x 10 cm box seen from one side (a camera 0.5 m away on +x), 2000 points: the
    # cost hardly depends on the shape
    pts = rng.uniform(-1, 1, (2000, 3)) * [0.03, 0.04, 0.05]
    pts[:, 0] = 0.03
    cloud = PointCloud(pts, "bench", viewpoint=np.array([0.5, 0.0, 0.0]))
    success = json.loads(args.success.read_text())["generators"] if args.success else {}
    names, gens, steps = args.samplers.split(","), {}, {}
    specs = {name: "graspvae" if name == "graspvae" else f"graspldm:{name}" for name in names}
    for name in names:
        base, opts = generator_options(specs[name])
        gens[name] = make_generator(base, gripper, weights=args.weights, threads=args.threads, **opts)
        gens[name].generate(cloud, 10, seed=0)  # warm-up (imports, allocator)
        kind = opts.get("sampler", base)  # graspvae, ddpm, ddim, dpmsolver++, unipc
        steps[name] = {"graspvae": 0, "ddpm": 1000, "ddim": 100}.get(kind, 10)
    # repeats interleaved across the samplers: this machine's speed drifts by up to 2x over
    # minutes, and a drift then slows every sampler alike instead of the ones timed during it
    times = {(name, n): [] for name in names for n in (100, 1000)}
    steal = StolenTime()
    for n in (100, 1000):
        for r in range(args.repeats):
            print(f"{n} grasps: repeat {r + 1} of {args.repeats}", flush=True)
            for name in names:
                if n == 1000 and steps[name] == 1000 and r >= max(1, args.repeats // 2):
                    continue  # DDPM on 1000 grasps: half the repeats
                t0 = time.perf_counter()
                gens[name].generate(cloud, n, seed=r)
                times[name, n].append(time.perf_counter() - t0)
    rows = [{"sampler": name, "100_s": float(np.median(times[name, 100])), "1000_s": float(np.median(times[name, 1000])),
             "guidance": gens[name].guidance if specs[name] != "graspvae" else None,
             "success_median": success.get(specs[name], {}).get("median")} for name in names]
    w = max([15, *(len(row["sampler"]) for row in rows)])
    print(f"\n{'sampler':{w}s} {'steps':>6s} {'guidance':>8s} {'100 grasps':>11s} {'1000 grasps':>12s} {'success':>8s}   "
          f"(median of {args.repeats}, {args.threads} thread(s), encoding included)")
    for row in rows:
        sc = f"{row['success_median']:.3f}" if row["success_median"] is not None else "-"
        g = f"{row['guidance']:g}" if row["guidance"] is not None else "-"
        print(f"{row['sampler']:{w}s} {steps[row['sampler']]:6d} {g:>8s} "
              f"{row['100_s']:10.3f}s {row['1000_s']:11.3f}s {sc:>8s}")
    stolen = steal.share()
    print(StolenTime.line(stolen))
    out = args.out or new_run_dir("bench-sampling")
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps({"weights": args.weights, "threads": args.threads,
                                                  "repeats": args.repeats, "samplers": rows,
                                                  "cpu_steal": stolen}, indent=2))
    return 0


def _capture(object_name: str, folder: Path):
    """A 640 x 480 capture of ``object_name`` in the FR3 cell, written as graspapp grasp's files."""
    import cv2

    from graspapp.config import from_dict
    from graspapp.execution.trial import observation_capture
    from graspapp.pipeline import Pipeline, PipelineConfig
    from graspapp.sim.objects import resolve_object

    pipe = Pipeline(from_dict(PipelineConfig, {"robot": "fr3", "generator": {"name": "antipodal"}}))
    f, mask = observation_capture(pipe, resolve_object(object_name))
    folder.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(folder / "depth.png"), np.round(f.depth * 1000).astype(np.uint16))
    cv2.imwrite(str(folder / "mask.png"), mask.astype(np.uint8) * 255)
    (folder / "K.json").write_text(json.dumps(f.intrinsics.to_dict()))
    (folder / "pose.json").write_text(json.dumps({"T_world_cam": f.T_world_cam.tolist()}))
    return f, mask


def run_serve(args) -> int:
    import socket
    import subprocess
    import sys
    import tempfile

    from graspapp.client import GraspClient

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        f, mask = _capture(args.object, tmp)
        with socket.socket() as sk:
            sk.bind(("127.0.0.1", 0))
            port = sk.getsockname()[1]
        extra = (["--config", str(args.config)] if args.config else []) + sum((["--set", o] for o in args.overrides), [])
        server = subprocess.Popen([sys.executable, "-m", "graspapp.cli.main", "serve", "--bind", f"127.0.0.1:{port}",
                                   *extra], stderr=subprocess.PIPE, text=True)
        try:
            line = server.stderr.readline()
            print(line.strip())
            lat = []
            with GraspClient(f"tcp://127.0.0.1:{port}", timeout_ms=120_000) as c:
                c.grasps(f.depth, mask, f.intrinsics.K, f.T_world_cam, num_grasps=100)  # warm-up
                for k in range(args.requests):
                    t0 = time.perf_counter()
                    r = c.grasps(f.depth, mask, f.intrinsics.K, f.T_world_cam, num_grasps=100, seed=k)
                    lat.append(time.perf_counter() - t0)
        finally:
            server.terminate()
            server.wait(10)
        cli = []
        for k in range(args.cli_calls):
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "graspapp.cli.main", "grasp", "--depth", tmp / "depth.png", "--mask",
                            tmp / "mask.png", "--intrinsics", tmp / "K.json", "--camera-pose", tmp / "pose.json",
                            "--out", tmp / "g.npz", "--seed", str(k), *extra], check=True, capture_output=True)
            cli.append(time.perf_counter() - t0)
    lat, cli = np.array(lat) * 1000, np.array(cli) * 1000
    print(f"{'path':32s} {'n':>4s} {'median ms':>10s} {'p95 ms':>8s}")
    print(f"{'graspapp serve (warm request)':32s} {len(lat):4d} {np.median(lat):10.1f} {np.percentile(lat, 95):8.1f}")
    print(f"{'graspapp grasp (one CLI call)':32s} {len(cli):4d} {np.median(cli):10.1f} {np.percentile(cli, 95):8.1f}")
    print(f"last reply: {r['count']} grasps; stages {r['seconds']} (goal: warm median <= 200 ms)")
    return 0


def run_pick(args) -> int:
    from graspapp.errors import InputError

    log = args.run / "trials.jsonl"
    if not log.exists():
        raise InputError(f"'{args.run}' has no trials.jsonl; run graspapp pick --out {args.run} first")
    records = [json.loads(line) for line in log.read_text().splitlines() if line.strip()]
    executed = [r for r in records if "first_motion_s" in r]
    if not executed:
        raise InputError(f"'{args.run}' has no executed attempt (dry runs only?)")
    first = np.array([r["first_motion_s"] for r in executed])
    cycle = np.array([sum(s["seconds"] for s in r["stages"]) for r in executed])
    rows = {}
    for r in executed:
        for s in r["stages"]:
            tr = s.get("detail", {}).get("tracking")
            if tr:
                rows.setdefault(s["name"], []).append(tr)
    print(f"{len(executed)} executed attempts of {len(records)} ({args.run})")
    print(f"capture -> first motion command: median {np.median(first):.3f} s, max {first.max():.3f} s (goal 1 s)")
    print(f"pick cycle (every stage, observe to release): median {np.median(cycle):.2f} s")
    print(f"{'motion':12s} {'n':>3s} {'max dev mrad':>13s} {'RMS dev mrad':>13s} {'executed / planned s':>21s}")
    for name, trs in rows.items():
        mx = max(t["max_rad"] for t in trs) * 1000
        rms = np.sqrt(np.mean([t["rms_rad"] ** 2 for t in trs])) * 1000
        ratio = np.median([t["seconds"] / max(t["planned_seconds"], 1e-9) for t in trs])
        print(f"{name:12s} {len(trs):3d} {mx:13.1f} {rms:13.1f} {ratio:21.2f}")
    return 0


def run_data(args) -> int:
    """Labelled grasps per second of ``data generate`` on one object per family. A warm-up
    pass with 20 candidates an object fills the V-HACD cache first (the same meshes), so
    the timed pass measures labelling alone."""
    import shutil

    from graspapp.data.generate import DataPreset, object_plan, timed_worker, worker_pool

    test = test_settings(args)
    out = args.out or new_run_dir("bench-data")
    families = tuple(args.families.split(","))
    with worker_pool(args.workers) as pool:
        for phase, n in (("warm-up", 20), ("timed", args.candidates)):
            steal = StolenTime()  # the timed pass, the last, is the one reported
            preset = DataPreset(families=families, objects_per_family=1, candidates_per_object=n, seed=args.seed,
                                test=test)
            folder = out / phase
            shutil.rmtree(folder, ignore_errors=True)
            jobs = [(preset, i, f, folder) for i, f in object_plan(preset)]
            t0 = time.perf_counter()
            timings = dict(pool.imap_unordered(timed_worker, jobs))
            wall = time.perf_counter() - t0
            stolen = steal.share()
            print(f"{phase}: {len(jobs)} objects x {n} candidates in {wall:.1f} s", flush=True)
    total = len(families) * args.candidates
    print(f"\n{'family':12s} {'seconds':>8s} {'grasps/s':>9s}   (one object each, {args.candidates} candidates, "
          f"{args.workers} workers at once)")
    for fam in families:
        print(f"{fam:12s} {timings[fam]:8.2f} {args.candidates / timings[fam]:9.1f}")
    busy = sum(timings.values()) / args.workers
    print(f"{'all':12s} {wall:8.2f} {total / wall:9.1f}   wall clock (the last objects leave workers idle)")
    print(f"{'all, busy':12s} {busy:8.2f} {total / busy:9.1f}   object seconds / workers (a long run's rate)")
    print(StolenTime.line(stolen))
    (out / "summary.json").write_text(json.dumps({"families": list(families), "candidates": args.candidates,
                                                  "workers": args.workers, "seed": args.seed, "test": asdict(test),
                                                  "wall_s": wall,
                                                  "grasps_per_s": total / wall, "grasps_per_busy_s": total / busy,
                                                  "object_s": timings, "cpu_steal": stolen}, indent=2))
    return 0
