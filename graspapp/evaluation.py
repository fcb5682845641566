"""Measure grasp generators the way the paper does: physics success on held-out objects,
SE(3) EMD to the dataset's grasps, task precision, and the classifier's ranking gain.

Objects are the test split of a data engine dataset (``splits.json``). Success is reported
over all of them, and beside it over the objects the paper's filter keeps (dataset grasps
failing at most 75 %): the paper dropped objects whose positives failed in its own
simulator, a simulator mismatch that labels made by this project's test do not have, so the
filter only hides the hardest objects. EMD and task precision keep the filter (they need
the dataset's successes), with the count reported. Clouds are
in the object frame: ``full`` = the mesh surface (1024 points) under a random rotation
(the "augmented clouds"), ``single`` = a rendered view from a random camera 0.3-1.0 m away
with sensor noise. Generated grasps are mapped back to the mesh frame and tested with the
data engine's floating-gripper test (``graspapp.labeller``), so every generator is
scored by the same physics as the training labels.

A generator spec is ``name[:sampler][:option=number ...][@guidance]``: ``graspldm:ddim``,
``graspldm:ddpm``, ``graspldm:dpmsolver++``, ``graspvae``, ``antipodal``; options are the
generator's (``graspldm:dpmsolver++:clearance=0``). ``graspvae:recon`` is no generator but
the ceiling of the learned ones: per cloud, ``grasps`` of the dataset's positives (seeded),
encoded on that cloud and decoded from their posterior means, what the decoder reaches
when the latent is right; its gap to ``graspldm``'s success is what the diffusion model loses.

Example::

    report = success_eval(Path("data/default"), ["graspldm:ddim", "graspvae"], objects=20)
"""

from __future__ import annotations

import multiprocessing as mp
import time
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh
from scipy.optimize import linear_sum_assignment
from scipy.spatial.transform import Rotation

from graspapp.data.acronym import acronym_object, read_acronym
from graspapp.errors import GraspAppError, InputError
from graspapp.ranking.rankers import list_rankers
from graspapp.types import PointCloud

MIN_DATASET_SUCCESS = 0.25  # the paper's filter: drop objects whose dataset grasps fail > 75 %
RECON = "graspvae:recon"      # the VAE's reconstructions of dataset positives (see above)


@dataclass(frozen=True)
class EvalSettings:
    view: str = "full"           # full | single
    clouds: int = 3              # clouds per object (paper: 3 full / 20 single-view)
    grasps: int = 100            # grasps per cloud (paper: 100 full / 25 single-view)
    weights: str = "graspldm_single"
    ranker: str = "analytic"     # top-1 / top-10 success after the pipeline's rank stage with this ranker ("": none)
    seed: int = 0
    split: str = "test"
    splits: str = ""             # a splits JSON (default DATA/splits.json)
    guidance: float | None = None  # task eval: classifier-free guidance scale (None: the generator's default)


def passes_filter(h5: Path) -> bool:
    """The paper's object filter: at least 25 % of the dataset's grasps succeed."""
    return float(read_acronym(h5).success.mean()) >= MIN_DATASET_SUCCESS


def test_objects(data: Path, limit: int | None, seed: int, split: str = "test",
                 splits: Path | None = None, filtered: bool = True) -> tuple[list[Path], int]:
    """Held-out h5 files (passing the paper's filter unless ``filtered`` is False) and how
    many the filter dropped."""
    from graspapp.training.datasets import split_files
    files = split_files(data, split, splits)
    kept = [f for f in files if not filtered or passes_filter(f)]
    dropped = len(files) - len(kept)
    if limit is not None and limit < len(kept):
        rng = np.random.default_rng(seed)
        kept = [kept[i] for i in sorted(rng.choice(len(kept), limit, replace=False))]
    return kept, dropped


def eval_clouds(mesh: trimesh.Trimesh, view: str, n: int, rng: np.random.Generator, num_points: int = 1024,
                rotation: str = "sphere"):
    """[(cloud in a rotated object frame "eval", R such that p_eval = R p_mesh)]; the rotation
    is uniform on SO(3), or about +z only with ``rotation="z"``."""
    import open3d as o3d

    from graspapp.data.render import render_views
    out = []
    for _ in range(n):
        R = (Rotation.random(random_state=rng.integers(2**31)) if rotation == "sphere"
             else Rotation.from_euler("z", rng.uniform(0, 2 * np.pi))).as_matrix()
        if view == "full":
            pts, face = trimesh.sample.sample_surface(mesh, num_points, seed=int(rng.integers(2**31)))
            normals = mesh.face_normals[face]
        else:
            pts = np.zeros((0, 3))
            while len(pts) < 64:  # a view that sees the object
                T, pts = render_views(mesh, 1, rng)[0]
            pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
            pc.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=0.01, max_nn=30))
            pc.orient_normals_towards_camera_location(T[:3, 3])
            normals = np.asarray(pc.normals)
        out.append((PointCloud(pts @ R.T, "eval", normals @ R.T, None if view == "full" else R @ T[:3, 3]), R))
    return out


def _to_mesh_frame(poses: np.ndarray, R: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R.T
    return T @ poses


_CACHE: dict = {}


def generator_options(spec: str) -> tuple[str, dict]:
    """``name[:sampler][:option=number ...][@guidance]`` -> (name, make_generator options); e.g.
    ``graspldm:ddim@1`` is DDIM without guidance, ``graspldm:dpmsolver++:clearance=0`` the
    default sampler without the cloud-clearance step."""
    body, _, w = spec.partition("@")
    name, *parts = body.split(":")
    opts: dict = {}
    for part in parts:
        key, eq, value = part.partition("=")
        if not eq:
            opts["sampler"] = part
            continue
        try:
            opts[key] = float(value)
        except ValueError:
            raise InputError(f"'{part}' in '{spec}' is not option=number; write e.g. graspldm:ddim:clearance=0") from None
    if w:
        try:
            opts["guidance"] = float(w)
        except ValueError:
            raise InputError(f"'{w}' in '{spec}' is not a guidance scale; write e.g. graspldm:ddim@2") from None
    return name, opts


def _generator(spec: str, weights: str):
    if (spec, weights) not in _CACHE:
        from graspapp.generators import make_generator
        from graspapp.robots import load_gripper
        name, opts = generator_options(spec)
        if name == "graspvae" and opts.pop("sampler", "recon") != "recon":
            raise InputError(f"'{spec}': graspvae takes no sampler (graspvae:recon: its reconstructions)")
        if name in ("graspldm", "graspvae"):
            opts["weights"] = weights
        _CACHE[spec, weights] = make_generator(name, gripper=load_gripper("franka_hand"), **opts)
    return _CACHE[spec, weights]


def _object_success(args) -> dict:
    """Every generator on one object: success per cloud, and the success of the top 1 and 10
    that the pipeline's rank stage keeps (``pipeline.rank_grasps`` in the cloud's frame:
    no table or reach rules; centred grasps are tested as centred; none kept counts 0)."""
    import torch

    from graspapp.robots import load_gripper
    from graspapp.labeller import GraspObject, GraspTester
    torch.set_num_threads(1)
    h5, specs, st = args
    rec = read_acronym(h5)
    mesh = rec.load_mesh()
    gripper = load_gripper("franka_hand")
    rng = np.random.default_rng([st.seed, zlib.crc32(Path(h5).stem.encode())])  # stable across processes
    clouds = eval_clouds(mesh, st.view, st.clouds, rng)
    ranker = None
    if st.ranker:
        from graspapp.pipeline import RankingConfig, rank_grasps
        from graspapp.ranking import make_ranker
        from graspapp.ranking.rankers import default_threshold
        ranker = make_ranker(st.ranker, gripper=gripper, **({"weights": st.weights} if st.ranker == "classifier" else {}))
        threshold, rc = default_threshold(st.ranker), RankingConfig(name=st.ranker)
    row = {"object": Path(h5).stem, "generators": {}}
    obj = GraspObject.from_record(rec)
    with GraspTester(gripper, obj) as tester:
        for spec in specs:
            gen = _generator(spec, st.weights)
            succ, top1, top10, kept, times = [], [], [], [], []
            for k, (cloud, R) in enumerate(clouds):
                t0 = time.perf_counter()
                if spec == RECON or spec.startswith(RECON + ":"):
                    gs = _reconstructed(gen, rec, cloud, R, st.grasps, st.seed * 1000 + k)
                else:
                    gs = gen.generate(cloud, st.grasps, seed=st.seed * 1000 + k)
                times.append(time.perf_counter() - t0)
                ok = np.array([tester.test(T).success for T in _to_mesh_frame(gs.poses, R)], bool)
                succ.append(float(ok.mean()) if len(ok) else 0.0)
                if ranker is not None:
                    ranked, _ = rank_grasps(ranker, threshold, rc, cloud, gs, gripper) if len(gs) else (gs, None)
                    top = np.array([tester.test(T).success for T in _to_mesh_frame(ranked.poses[:10], R)], bool)
                    top1.append(float(top[:1].sum()))
                    top10.append(float(top.mean()) if len(top) else 0.0)
                    kept.append(len(ranked))
            row["generators"][spec] = {"success": float(np.mean(succ)), "per_cloud": succ,
                                       "top1": float(np.mean(top1)) if top1 else None,
                                       "top10": float(np.mean(top10)) if top10 else None,
                                       "kept": float(np.mean(kept)) if kept else None,
                                       "generate_s": float(np.median(times))}
    return row


def _reconstructed(gen, rec, cloud: PointCloud, R: np.ndarray, n: int, seed: int):
    """``graspvae:recon`` on one cloud: n of the record's positives (seeded), in the cloud's
    frame (the cloud is the mesh turned by R), through the VAE."""
    from graspapp.types import GraspSet
    pos = np.flatnonzero(rec.success)
    if len(pos) == 0:
        return GraspSet.empty(cloud.frame)
    pick = np.random.default_rng(seed).choice(pos, min(n, len(pos)), replace=False)
    T = np.eye(4)
    T[:3, :3] = R
    return gen.reconstruct(cloud, T @ rec.transforms[pick], rec.widths[pick], seed=seed)


def _success_stats(rows: list[dict], spec: str) -> dict:
    s = np.array([r["generators"][spec]["success"] for r in rows])
    g = {"median": float(np.median(s)), "q25": float(np.percentile(s, 25)), "q75": float(np.percentile(s, 75)),
         "mean": float(s.mean()), "objects": len(rows),
         "generate_s_median": float(np.median([r["generators"][spec]["generate_s"] for r in rows]))}
    for key in ("top1", "top10", "kept"):
        vals = [r["generators"][spec].get(key) for r in rows if r["generators"][spec].get(key) is not None]
        g[key] = float(np.mean(vals)) if vals else None
        if key == "top10":
            g["top10_median"] = float(np.median(vals)) if vals else None
    return g


def success_eval(data: Path, specs: list[str], settings: EvalSettings = EvalSettings(), objects: int | None = None,
                 workers: int = 2, progress=None) -> dict:
    files, _ = test_objects(data, objects, settings.seed, settings.split,
                            Path(settings.splits) if settings.splits else None, filtered=False)
    if not files:
        raise InputError(f"no test objects in '{data}'; check its splits.json")
    for spec in specs:  # fail early, in this process, on a bad spec or missing weights
        _generator(spec, settings.weights)
    if settings.ranker and settings.ranker not in list_rankers():
        raise InputError(f"unknown ranker '{settings.ranker}'; choose one of {', '.join(list_rankers())}")
    jobs = [(str(f), specs, settings) for f in files]
    rows = []
    if workers > 1:
        with mp.get_context("spawn").Pool(workers) as pool:
            for row in pool.imap(_object_success, jobs):
                rows.append(row)
                progress and progress(len(rows), len(jobs), row)
    else:
        for job in jobs:
            rows.append(_object_success(job))
            progress and progress(len(rows), len(jobs), rows[-1])
    for r, f in zip(rows, files):
        r["passes_filter"] = passes_filter(f)
    kept = [r for r in rows if r["passes_filter"]]
    summary = {"settings": settings.__dict__, "data": str(data), "objects": len(rows),
               "filtered_out": len(rows) - len(kept), "generators": {}, "generators_filtered": {}, "per_object": rows}
    for spec in specs:
        summary["generators"][spec] = _success_stats(rows, spec)
        summary["generators_filtered"][spec] = _success_stats(kept, spec) if kept else None
    return summary


def box_plot(summary: dict, png: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    specs = list(summary["generators"])
    data = [[r["generators"][s]["success"] for r in summary["per_object"]] for s in specs]
    fig, ax = plt.subplots(figsize=(1.6 * len(specs) + 2, 4))
    ax.boxplot(data)
    ax.set_xticks(range(1, len(specs) + 1), specs, rotation=20)
    ax.set_ylabel("grasp success per object")
    ax.set_title(f"{summary['objects']} held-out objects, {summary['settings']['view']} clouds")
    fig.tight_layout()
    fig.savefig(png, dpi=90)
    plt.close(fig)


# ---------------------------------------------------------------------------------------------
# SE(3) EMD and task precision (no physics)


def se3_emd(A: np.ndarray, B: np.ndarray) -> float:
    """Earth mover's distance between equal-size grasp sets (N, 4, 4): optimal one-to-one
    assignment with cost ||t_a - t_b|| + (1 - cos dtheta), dtheta the relative rotation angle."""
    dt = np.linalg.norm(A[:, None, :3, 3] - B[None, :, :3, 3], axis=-1)
    tr = np.einsum("aij,bij->ab", A[:, :3, :3], B[:, :3, :3])       # trace(Ra^T Rb)
    cos = np.clip((tr - 1) / 2, -1, 1)
    cost = dt + (1 - cos)
    r, c = linear_sum_assignment(cost)
    return float(cost[r, c].mean())


def emd_eval(data: Path, specs: list[str], settings: EvalSettings, objects: int | None = None,
             resamples: int = 5, progress=None) -> dict:
    files, dropped = test_objects(data, objects, settings.seed, settings.split, Path(settings.splits) if settings.splits else None)
    rows = []
    for i, h5 in enumerate(files):
        rec = read_acronym(h5)
        mesh = rec.load_mesh()
        pos = rec.transforms[rec.success]
        rng = np.random.default_rng([settings.seed, i])
        row = {"object": h5.stem, "generators": {}}
        vals = {spec: [] for spec in specs}
        for k in range(resamples):  # the same cloud and reference grasps for every generator
            (cloud, R), = eval_clouds(mesh, settings.view, 1, rng)
            ref = pos[rng.choice(len(pos), min(settings.grasps, len(pos)), replace=False)]
            for spec in specs:
                gs = _generator(spec, settings.weights).generate(cloud, settings.grasps, seed=settings.seed * 1000 + k)
                n = min(len(gs), len(ref))
                if n:
                    vals[spec].append(se3_emd(_to_mesh_frame(gs.poses[:n], R), ref[:n]))
        for spec in specs:
            row["generators"][spec] = float(np.mean(vals[spec])) if vals[spec] else None
        rows.append(row)
        progress and progress(i + 1, len(files), row)
    summary = {"settings": settings.__dict__, "objects": len(rows), "filtered_out": dropped, "resamples": resamples,
               "generators": {}, "per_object": rows}
    for spec in specs:
        v = [r["generators"][spec] for r in rows if r["generators"][spec] is not None]
        summary["generators"][spec] = {"median": float(np.median(v)), "mean": float(np.mean(v))} if v else None
    return summary


def task_eval(data: Path, settings: EvalSettings, objects: int | None = None, progress=None) -> dict:
    """Precision of region-conditioned sampling: the share of grasps generated for a region
    whose gripper root lands in that region of the upright object (clouds rotated about +z
    only, so "top" keeps its meaning), and those grasps' physics success."""
    from graspapp.data.sampling import region_labels
    from graspapp.generators import make_generator
    from graspapp.generators.learned import TASKS
    from graspapp.robots import load_gripper
    from graspapp.labeller import GraspObject, GraspTester
    files, dropped = test_objects(data, objects, settings.seed, settings.split, Path(settings.splits) if settings.splits else None)
    gripper = load_gripper("franka_hand")
    gens = {t: make_generator("graspldm", gripper=gripper, weights=settings.weights, task=t, guidance=settings.guidance)
            for t in TASKS}
    rows = []
    for i, h5 in enumerate(files):
        rec = read_acronym(h5)
        mesh = rec.load_mesh()
        rng = np.random.default_rng([settings.seed, i])
        row = {"object": h5.stem, "success": {}}
        with GraspTester(gripper, GraspObject.from_record(rec)) as tester:
            for t, gen in gens.items():
                hits, ok = [], []
                for k, (cloud, R) in enumerate(eval_clouds(mesh, settings.view, settings.clouds, rng, rotation="z")):
                    poses = _to_mesh_frame(gen.generate(cloud, settings.grasps, seed=settings.seed * 1000 + k).poses, R)
                    hits.append(float((region_labels(poses, mesh) == TASKS.index(t)).mean()))
                    ok.append(np.mean([tester.test(T).success for T in poses]))
                row[t] = float(np.mean(hits))
                row["success"][t] = float(np.mean(ok))
        rows.append(row)
        progress and progress(i + 1, len(files), row)
    per_task = {t: float(np.mean([r[t] for r in rows])) for t in TASKS}
    success = {t: float(np.median([r["success"][t] for r in rows])) for t in TASKS}
    return {"settings": settings.__dict__, "objects": len(rows), "filtered_out": dropped, "per_task": per_task,
            "precision": float(np.mean(list(per_task.values()))), "success_median": success,
            "guidance": gens[TASKS[0]].guidance, "per_object": rows}


LEVEL_TILT = 0.2   # labels-vs-picks: a grasp whose closing axis's world z component is within this is level


def labels_vs_picks(data: Path, robot: str = "fr3", objects: int | None = 8, poses: int = 3, grasps: int = 40,
                    seed: int = 0, split: str = "test", progress=None) -> dict:
    """Do grasps the floating-gripper test labels positive hold when the arm executes them?
    Per object and pose: the object dropped on the support of the simulated cell, up to
    ``grasps`` of its positive grasps (random order, moved into the world by the object's
    settled pose and to the robot's gripper) given to the pick planner with the object's
    true surface as the obstacle, the first plannable one executed like a trial (pre-grasp,
    approach, close, lift, transfer, release). Reports the share of those picks that end in
    the bin, the failure reasons, and per object; and the same split into the grasps executed
    as labelled and those the planner backed off from the support (another grasp than the
    labelled one), and into level and tilted grasps (``tilt``: the executed closing axis's
    world z component, within ``LEVEL_TILT`` or beyond; a tilted axis puts one finger above
    the object, which can press it into the support, and the floating test has none)."""
    from graspapp.config import from_dict
    from graspapp.execution.pick import execute_pick
    from graspapp.geometry.gripper import change_gripper
    from graspapp.hardware.pybullet_sim import PyBulletHardware
    from graspapp.hardware.safety import SafetyLimits
    from graspapp.pipeline import Pipeline, PipelineConfig
    from graspapp.robots import load_gripper
    from graspapp.sim.scene import Workcell
    from graspapp.training.datasets import split_files
    from graspapp.types import GraspSet

    files = split_files(data, split)
    if objects is not None and objects < len(files):
        files = [files[i] for i in sorted(np.random.default_rng(seed).choice(len(files), objects, replace=False))]
    pipe = Pipeline(from_dict(PipelineConfig, {"robot": robot, "generator": {"name": "antipodal"}}))
    rows = []
    for i, h5 in enumerate(files):
        rec, spec = read_acronym(h5), acronym_object(h5)
        positives = rec.transforms[rec.success]
        src = load_gripper(rec.gripper_type if rec.gripper_type != "panda" else "franka_hand")
        row = {"object": h5.stem, "attempts": []}
        for k in range(poses):
            rng = np.random.default_rng([seed, i, k])
            cell = Workcell(pipe.robot)
            try:
                try:
                    T_world_obj = cell.place_object(spec, rng)
                except GraspAppError:
                    row["attempts"].append({"outcome": "object unstable on support"})
                    continue
                pipe.add_workcell_boxes(cell.boxes)
                pick = rng.permutation(len(positives))[:grasps]
                world = T_world_obj @ positives[pick]
                world = change_gripper(world, src, pipe.gripper) if src.name != pipe.gripper.name else world
                gs = GraspSet(world, np.full(len(world), pipe.gripper.max_width), np.ones(len(world)), "world",
                              pipe.gripper.name)
                surface = rec.load_mesh().sample(800, seed=int(rng.integers(2**31)))
                surface = surface @ T_world_obj[:3, :3].T + T_world_obj[:3, 3]
                hw = PyBulletHardware(cell, SafetyLimits.for_robot(pipe.robot, pipe.kin, boxes=cell.boxes))
                with hw:
                    hw.arm.reset(pipe.robot.home)
                    hw.gripper.reset(pipe.gripper.max_width)
                    out = pipe.planner.plan(hw.arm.read_joints(), gs, surface, cell.place_position, cell.support_top,
                                            seed=seed)
                    if out.plan is None:
                        row["attempts"].append({"outcome": "unreachable", "tried": out.tried})
                        continue
                    stages = execute_pick(hw, out.plan, pipe.gripper.grasp_force, retime=pipe.planner.retime_from)
                    failed = next((s.status for s in stages if not s.ok), None)
                    if failed is None:
                        cell.settle(max_seconds=2.0)
                        failed = None if cell.object_in_bin() else "missed bin"
                    # the planner backs a grasp off along its approach when the fingertips would
                    # hit the support: then the arm executes another grasp than the labelled one
                    back = float(np.linalg.norm(out.plan.T_world_grasp[:3, 3] - world[out.plan.grasp_index, :3, 3]))
                    row["attempts"].append({"outcome": failed or "success", "grasp": int(pick[out.plan.grasp_index]),
                                            "backoff_mm": round(back * 1000, 1),
                                            "tilt": round(abs(float(out.plan.T_world_grasp[2, 0])), 3)})
            finally:
                cell.close()
        rows.append(row)
        progress and progress(i + 1, len(files), row)
    from collections import Counter

    from graspapp.execution.runlog import wilson
    executed = [a for r in rows for a in r["attempts"] if a["outcome"] not in ("unreachable", "object unstable on support")]

    def share(attempts: list) -> dict:
        k = sum(a["outcome"] == "success" for a in attempts)
        return {"executed": len(attempts), "successes": k, "interval_95": wilson(k, len(attempts))}

    overall = share(executed)
    return {"data": str(data), "robot": robot, "objects": len(rows), "poses": poses, **overall,
            "success_rate": overall["successes"] / len(executed) if executed else None,
            "as_labelled": share([a for a in executed if a["backoff_mm"] < 0.5]),
            "backed_off": share([a for a in executed if a["backoff_mm"] >= 0.5]),
            "level": share([a for a in executed if a["tilt"] <= LEVEL_TILT]),
            "tilted": share([a for a in executed if a["tilt"] > LEVEL_TILT]),
            "outcomes": dict(Counter(a["outcome"] for r in rows for a in r["attempts"])), "per_object": rows}
