"""``graspapp trial``: full simulated pick trials, the paper's real-robot protocol.

Writes ``DIR/trials.jsonl`` (one line per trial, appended crash-safely as each finishes, so
an interrupted run resumes; ``graspapp.execution.runlog``), ``DIR/summary.json``,
``DIR/config.toml`` (a folder holds one config), and PNG pictures (camera view with the
ranked grasps and the chosen one; the scene at the end) and each trial's scene record
``<object>_s<seed>_scene.npz`` for ``graspapp view`` (``--view`` shows them as they end).
"""

from __future__ import annotations

from pathlib import Path

from graspapp.cli.common import Progress, add_config_args, config_toml, new_run_dir, pipeline_config
from graspapp.cli.view import add_view_args, hold, open_viewer
from graspapp.config import to_dict
from graspapp.data.acronym import acronym_object
from graspapp.errors import InputError
from graspapp.execution.runlog import RunLog
from graspapp.pipeline import with_robot_defaults
from graspapp.sim.objects import OBJECT_SUFFIXES, ObjectSpec, list_objects, resolve_object
from graspapp.types import SceneRecord

DEFAULT_OBJECTS = ["cylinder_can"]


def add_parser(sub) -> None:
    p = sub.add_parser("trial", help="run simulated pick trials (PyBullet)",
                       description="Scene -> observe -> perceive -> generate -> rank -> plan -> pick and place.")
    p.add_argument("--robot", help="fr3 or ur10e (default: config, fr3)")
    p.add_argument("--object", dest="objects", action="append", metavar="NAME_OR_PATH",
                   help="built-in object name, @builtin (all 16), mesh (OBJ/STL/PLY), URDF, a folder with "
                        "model.urdf, an ACRONYM-format grasp file (.h5: its mesh, scale, mass and friction), "
                        f"or a folder of such objects (a dataset's grasps/); repeatable (default: {', '.join(DEFAULT_OBJECTS)})")
    p.add_argument("--generator", help="grasp generator backend, alone: no fallback (default: config, graspldm "
                   "with the antipodal fallback)")
    p.add_argument("--ranker", help="grasp ranker (default: config, analytic)")
    p.add_argument("--seed", type=int, default=0, help="seed of the first trial; trial k uses seed+k")
    p.add_argument("--trials", type=int, default=3, help="trials (random object poses) per object")
    p.add_argument("--out", type=Path, default=None, help="output folder (default: out/trial-<time>)")
    p.add_argument("--save-observation", action="store_true",
                   help="store each trial's masked depth, mask, RGB, intrinsics, camera pose and clouds (NPZ)")
    p.add_argument("--gui", action="store_true", help="show the PyBullet window")
    p.add_argument("--view", action="store_true", help="show each trial in the 3D viewer as it ends (graspapp view)")
    add_view_args(p, "--view-bind")
    add_config_args(p)
    p.set_defaults(func=run)


def trial_object(item: str) -> ObjectSpec:
    """``resolve_object``'s objects, or the object of an ACRONYM-format grasp file (.h5)."""
    if not item.lower().endswith(".h5"):
        return resolve_object(item)
    path = Path(item).expanduser()
    if not path.is_file():
        raise InputError(f"object file '{item}' does not exist")
    return acronym_object(path)


def expand_objects(items: list[str]) -> list[ObjectSpec]:
    """Names, files, folders of objects, or ``@builtin`` (the 16 built-in objects)."""
    specs = []
    for item in items:
        if item == "@builtin":
            specs += [resolve_object(n) for n in list_objects()]
            continue
        path = Path(item)
        if path.is_dir() and not (path / "model.urdf").exists():
            children = sorted(c for c in path.iterdir() if (c.is_dir() and (c / "model.urdf").exists())
                              or c.suffix.lower() in OBJECT_SUFFIXES + (".h5",))
            if not children:
                raise InputError(f"folder '{path}' holds no objects (meshes, URDFs, .h5 grasp files or folders with model.urdf)")
            specs += [trial_object(str(c)) for c in children]
        else:
            specs.append(trial_object(item))
    names = [s.name for s in specs]
    dupes = {n for n in names if names.count(n) > 1}
    if dupes:
        raise InputError(f"object names repeat ({', '.join(sorted(dupes))}); rename the files")
    return specs


def run(args) -> int:
    from graspapp.pipeline import Pipeline
    from graspapp.execution.trial import run_trial

    cfg = pipeline_config(args, robot=args.robot, **{"generator.name": args.generator, "ranking.name": args.ranker,
                                                     "sim.gui": True if args.gui else None})
    if args.trials < 1:
        raise InputError(f"--trials must be >= 1, got {args.trials}")
    objects = expand_objects(args.objects or DEFAULT_OBJECTS)
    pipe = Pipeline(cfg)
    out = args.out or new_run_dir("trial")
    log = RunLog(out, result_config(cfg), config_toml(cfg))
    jobs = [(o, args.seed + k) for o in objects for k in range(args.trials)]
    progress = Progress(len(jobs), "trial")
    viewer = open_viewer(args.view_bind) if args.view else None
    records = []
    for obj, seed in jobs:
        done = log.done((obj.name, seed, cfg.robot, cfg.generator.name, cfg.ranking.name, log.hash))
        if not done:
            r = run_trial(pipe, obj, seed, out, save_observation=args.save_observation)
            log.append(r)
        tag = f"{obj.name}_s{seed}"
        if viewer is not None and (out / f"{tag}_scene.npz").exists():
            viewer.add(SceneRecord.load(out / f"{tag}_scene.npz"), tag)
        if done:
            records.append(done)
            progress.step(f"{obj.name} seed {seed}: already in {log.path.name}")
            continue
        records.append(r)
        rate = sum(x["success"] for x in records) / len(records)
        progress.step(f"{obj.name} seed {seed}: {'success' if r['success'] else r['failure_reason']} "
                      f"(success so far {rate:.0%})")
    summary = log.write_summary(records)
    print(f"{summary['successes']}/{summary['trials']} successful ({summary['success_rate']:.0%}); "
          f"failures: {summary['failures_by_reason'] or 'none'}")
    print(f"median observation -> plan: {summary['median_observation_to_plan_seconds']} s; report in {out}/")
    if viewer is not None:
        hold(viewer, None)
    return 0


def result_config(cfg) -> dict:
    """The resolved config as the run folder keeps it: everything that can change a result
    (the GUI window does not). The backends in use carry all their options, their code
    defaults included, so a folder made before a default changed refuses to resume instead
    of mixing trials of the two."""
    from graspapp.generators.base import REGISTRY as GENERATORS
    from graspapp.ranking.rankers import REGISTRY as RANKERS
    d = to_dict(with_robot_defaults(cfg))
    d["sim"].pop("gui", None)
    if cfg.generator.fallback_backend is None:  # "" or the generator itself: the same runs
        d["generator"].pop("fallback")
    for section, registry, used in (("generator", GENERATORS, [cfg.generator.name, cfg.generator.fallback_backend]),
                                    ("ranking", RANKERS, [cfg.ranking.name])):
        given = d[section]["options"]
        d[section]["options"] = {**given, **{n: {**registry.options(n), **given.get(n, {})} for n in used if n}}
    return d
