"""The data engine job: procedural objects -> grasp candidates -> physics labels -> one
ACRONYM-format h5 per object, a manifest and train/test splits by mesh id.

Layout of a dataset folder::

    meshes/<category>/<name>.obj      the object (metres, frame at the centre of its base)
    grasps/<category>_<name>_1.0.h5   ACRONYM layout + grasps/regions (0 top, 1 body, 2 bottom)
    work/<name>.npz                   partial labels of an object in progress (resume)
    manifest.json, splits.json, preset.toml

Every object's candidates derive from (seed, object index), so an interrupted run resumes
exactly: finished objects are skipped, a half-labelled object continues from its last saved
chunk, nothing is repeated or lost. Objects are spread over ``workers`` processes.

Example::

    generate(DataPreset(objects_per_family=2, candidates_per_object=200), Path("data/tiny"), workers=2)
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing as mp
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from graspapp.data.acronym import AcronymRecord, write_acronym
from graspapp.data.objects import FAMILIES, RANDOM_URDF, make_object
from graspapp.data.user_meshes import find_meshes, load_user_object, object_name

USER = "user"  # the plan's family name for user meshes (their category is their folder's name)
from graspapp.data.sampling import REGIONS, region_labels, sample_candidates
from graspapp.errors import ConfigError
from graspapp.robots import load_gripper, private_tmp
from graspapp.labeller import GraspObject, GraspTestConfig, GraspTester
from graspapp.sim.objects import convex_parts_path, merged_mesh, parts_center_of_mass, write_convex_parts

CHUNK = 100  # candidates labelled between two saves of an object's progress


@dataclass(frozen=True)
class DataPreset:
    families: tuple[str, ...] = tuple(FAMILIES)
    objects_per_family: int = 14
    random_urdfs: int = 0             # pybullet_data random_urdfs meshes added after the families
    candidates_per_object: int = 1000
    colliding_fraction: float = 0.2   # share of candidates kept that collide at spawn (negatives)
    random_fraction: float = 0.2      # share of random (non-antipodal) candidates
    gripper: str = "franka_hand"
    density: float = 150.0            # kg/m^3, as ACRONYM
    friction: float = 1.0
    test_fraction: float = 0.2        # of meshes, per category
    seed: int = 0
    meshes: tuple[str, ...] = ()      # user mesh files or folders (OBJ/STL/PLY/URDF), after the built-ins
    mesh_units: str = "m"             # the user meshes' unit: m, cm or mm
    mesh_repair: str = "fix"          # fix: fill small holes, use a scan as it is; hull: its convex hull
    test: GraspTestConfig = field(default_factory=GraspTestConfig)

    def __post_init__(self):
        unknown = set(self.families) - set(FAMILIES)
        if unknown:
            raise ConfigError(f"unknown object families {sorted(unknown)}; valid: {sorted(FAMILIES)}")
        for key, lo, hi in (("objects_per_family", 0, 100_000), ("random_urdfs", 0, 1000),
                            ("candidates_per_object", 1, 1_000_000)):
            if not lo <= getattr(self, key) <= hi:
                raise ConfigError(f"{key} must be {lo}-{hi}, got {getattr(self, key)}")
        for key in ("colliding_fraction", "random_fraction", "test_fraction"):
            if not 0.0 <= getattr(self, key) <= 1.0:
                raise ConfigError(f"{key} must be in [0, 1], got {getattr(self, key)}")
        if not self.density > 0 or not self.friction > 0:
            raise ConfigError(f"density and friction must be positive, got {self.density} and {self.friction}")


def object_plan(preset: DataPreset) -> list[tuple[int | str, str]]:
    """(key, family) for every object of the dataset, in a fixed order: the key is the
    object index, or a user mesh's path (such objects are named by their content)."""
    plan = [(i * len(preset.families) + j, fam) for i in range(preset.objects_per_family)
            for j, fam in enumerate(preset.families)]
    plan += [(k, RANDOM_URDF) for k in range(preset.random_urdfs)]  # appended: resumes stay valid
    return plan + [(str(p), USER) for p in find_meshes(preset.meshes)]


def _candidates(preset: DataPreset, mesh, tester: GraspTester, rng: np.random.Generator):
    """Oversample 3x, drop most spawn collisions (a ``colliding_fraction`` stays as
    negatives). The pool is checked in order only until both quotas are full: the same
    candidates as checking all of it, at a third of the checks on mostly convex objects."""
    n = preset.candidates_per_object
    pool = sample_candidates(mesh, tester.gripper, 3 * n, rng, preset.random_fraction, preset.friction)
    want_hit = int(round(n * preset.colliding_fraction))
    free, hit = [], []
    for k, T in enumerate(pool):
        (hit if tester.collides_at_spawn(T) else free).append(k)
        if len(free) >= n - want_hit and len(hit) >= want_hit:
            break
    n_hit = min(len(hit), want_hit)
    n_free = min(len(free), n - n_hit)
    n_hit = min(len(hit), n - n_free)  # top up with collisions if too few are free
    keep = np.sort(np.array(free[:n_free] + hit[:n_hit], dtype=int))
    return pool[keep], np.isin(keep, hit)


def label_object(preset: DataPreset, key: int | str, family: str, out: Path,
                 on_chunk: Callable[[int], None] | None = None) -> Path:
    """Label one object (resuming from ``work/``) and write its h5; returns its path.
    ``key``: the object index, or a user mesh's path."""
    h5 = h5_path(out, family, key)
    if h5.exists():
        return h5
    if family == USER:
        obj = load_user_object(Path(key), preset.mesh_units, preset.mesh_repair, preset.density)  # "user_<hash>"
        rng = np.random.default_rng([preset.seed, int(obj.name.removeprefix("user_"), 16)])
    else:
        rng = np.random.default_rng([preset.seed, key])
        obj = make_object(family, rng, key)  # name "<family>_<index>"
    mesh_rel = Path("meshes") / family / f"{obj.name}.obj"
    if not (out / mesh_rel).exists():
        (out / mesh_rel).parent.mkdir(parents=True, exist_ok=True)
        tmp = private_tmp(out / mesh_rel)
        obj.mesh.export(tmp)
        tmp.replace(out / mesh_rel)
    mass = obj.mass if obj.mass is not None else max(preset.density * abs(obj.mesh.volume), 0.005)
    gripper = load_gripper(preset.gripper)
    work = out / "work" / f"{obj.name}.npz"
    with GraspTester(gripper, _grasp_object(obj, out / mesh_rel, mass), preset.test) as tester:
        if work.exists():
            w = np.load(work)
            T, colliding, labels = w["T"], w["colliding"], [tuple(x) for x in w["labels"]]
            if labels and len(labels[0]) == 6:  # saved before widths were recorded
                labels = [x + (np.nan,) for x in labels]
        else:
            T, colliding = _candidates(preset, obj.mesh, tester, rng)
            labels = []
        while len(labels) < len(T):
            for k in range(len(labels), min(len(T), len(labels) + CHUNK)):
                if colliding[k]:
                    labels.append((0.0, 1.0, 0.0, 0.0, 0.0, 0.0, np.nan))
                else:
                    r = tester.test(T[k])
                    labels.append((float(r.success), float(r.penetration_at_spawn), r.motion_closing_linear,
                                   r.motion_closing_angular, r.motion_shaking_linear, r.motion_shaking_angular,
                                   r.final_width))
            work.parent.mkdir(parents=True, exist_ok=True)
            tmp = work.with_suffix(".tmp.npz")
            np.savez(tmp, T=T, colliding=colliding, labels=np.array(labels))
            tmp.replace(work)
            if on_chunk:
                on_chunk(min(CHUNK, len(T)))
    L = np.array(labels, dtype=float).reshape(-1, 7)
    rec = AcronymRecord(
        transforms=T, qualities={
            "object_in_gripper": L[:, 0].astype(np.int64), "collision_at_spawn": L[:, 1].astype(np.int64),
            "object_motion_during_closing_linear": L[:, 2], "object_motion_during_closing_angular": L[:, 3],
            "object_motion_during_shaking_linear": L[:, 4], "object_motion_during_shaking_angular": L[:, 5],
            "width": L[:, 6]},  # m between the fingers at the end of the test (NaN: not simulated)
        mesh_file=str(mesh_rel), scale=1.0, mass=mass, friction=preset.friction, gripper_type=preset.gripper,
        gripper_configuration=(gripper.max_width / 2,), density=preset.density,
        com=np.asarray(obj.mesh.center_mass), volume=abs(float(obj.mesh.volume)),
        extra={"grasps/regions": region_labels(T, obj.mesh), "object/category": np.array(obj.category),
               "object/params": np.array(json.dumps(obj.params, default=float))})
    write_acronym(h5, rec)
    work.unlink(missing_ok=True)
    return h5


def _grasp_object(obj, mesh_path: Path, mass: float) -> GraspObject:
    """The object for the physics test: its convex parts where it has them (written beside
    the mesh as ``<name>.parts.obj``; centre of mass of the parts at uniform density), else
    a V-HACD decomposition of the mesh."""
    if not obj.parts:
        return GraspObject.from_mesh(mesh_path, 1.0, mass)
    collision = convex_parts_path(mesh_path)
    if not collision.exists():
        write_convex_parts(obj.parts, collision)
    com = parts_center_of_mass(obj.parts)
    return GraspObject(collision, 1.0, mass, tuple(float(c) for c in com), merged_mesh(mesh_path))


def h5_path(out: Path, family: str, key: int | str) -> Path:
    """ACRONYM-style name: <category>_<id>_<scale>.h5 (a user mesh: user_<content hash>)."""
    if family == USER:
        return out / "grasps" / f"{object_name(Path(key))}_1.0.h5"
    return out / "grasps" / f"{family}_{key:04d}_1.0.h5"


def _worker(args):
    preset, index, family, out = args
    return str(label_object(preset, index, family, out))


def timed_worker(args) -> tuple[str, float]:
    """``_worker`` for benchmarks: (family, seconds to label the object)."""
    t0 = time.perf_counter()
    _worker(args)
    return args[2], time.perf_counter() - t0


def is_test_mesh(mesh_id: str, preset: DataPreset) -> bool:
    """The split by mesh id: a stable hash of (seed, id), so an object's split never changes
    as a dataset grows (a partial dataset's test objects stay test objects)."""
    h = int.from_bytes(hashlib.sha256(f"{preset.seed}:{mesh_id}".encode()).digest()[:8], "big")
    return h / 2**64 < preset.test_fraction


def write_manifest(out: Path, preset: DataPreset) -> dict:
    """manifest.json and splits.json for the objects finished so far."""
    m = manifest(out, preset)
    (out / "manifest.json").write_text(json.dumps(m["objects"], indent=1))
    (out / "splits.json").write_text(json.dumps(m["splits"], indent=1))
    return m


def _source(stem: str, category: str) -> str:
    if stem.startswith(f"{USER}_"):
        return "user mesh"
    return "pybullet_data random_urdfs" if category == RANDOM_URDF else "procedural"


def manifest(out: Path, preset: DataPreset) -> dict:
    """Per-object counts and positive rates, categories, licence; splits by mesh id."""
    import h5py

    objects = []
    for h5 in sorted((out / "grasps").glob("*.h5")):
        with h5py.File(h5, "r") as f:
            ok = np.asarray(f["grasps/qualities/flex/object_in_gripper"])
            regions = np.asarray(f["grasps/regions"])
            category = f["object/category"][()].decode()
            objects.append({"file": str(h5.relative_to(out)), "mesh": f["object/file"][()].decode(),
                            "category": category,
                            "source": _source(h5.stem, category),
                            "licence": {"procedural": "generated by graspapp", "user mesh": "the user's",
                                        "pybullet_data random_urdfs": "zlib (pybullet_data)"}[_source(h5.stem, category)],
                            "grasps": int(len(ok)),
                            "positives": int(ok.sum()), "positive_rate": round(float(ok.mean()), 4),
                            "regions": {r: int((regions == i).sum()) for i, r in enumerate(REGIONS)}})
    splits = {"train": [], "test": []}
    for o in objects:
        splits["test" if is_test_mesh(Path(o["mesh"]).stem, preset) else "train"].append(o["file"])
    return {"objects": objects, "splits": splits}


def worker_pool(workers: int, ray_address: str | None = None):
    """A process pool: multiprocessing (spawn) on this machine, or Ray's drop-in
    ``ray.util.multiprocessing.Pool`` (``ray_address``: "auto" for a running cluster,
    "local" to start one here). On a cluster ``out`` must be a filesystem every node mounts."""
    if ray_address is None:
        return mp.get_context("spawn").Pool(workers)
    try:
        from ray.util.multiprocessing import Pool
    except ImportError:
        raise ConfigError("--ray needs Ray: pip install 'graspapp[ray]'") from None
    return Pool(processes=workers, ray_address=None if ray_address == "local" else ray_address)


GROWABLE = ("objects_per_family", "random_urdfs", "meshes")  # preset keys a resumed dataset may grow by


def _check_resume(saved: Path, preset: dict) -> None:
    """A dataset resumes only with the preset (``asdict`` as JSON) it was started with (it
    may grow by more objects): another test, seed or candidate mix would mix two kinds of
    labels."""
    if not saved.exists():
        return

    def flat(d: dict) -> dict:  # {"test": {"k": v}} -> {"test.k": v}, growable keys left out
        out = {k: v for k, v in d.items() if k not in GROWABLE and k != "test"}
        return out | {f"test.{k}": v for k, v in d.get("test", {}).items()}

    a, b = flat(json.loads(saved.read_text())), flat(preset)
    diff = sorted(k for k in a.keys() | b.keys() if a.get(k, "unset") != b.get(k, "unset"))
    if diff:
        shown = ", ".join(f"{k} {a.get(k, 'unset')} -> {b.get(k, 'unset')}" for k in diff)
        raise ConfigError(f"'{saved.parent}' was started with another preset ({shown}); resume it with the "
                          f"same preset or --set values, or generate into a new --out")


def generate(preset: DataPreset, out: Path, workers: int = 1,
             progress: Callable[[int, int, float], None] | None = None, ray_address: str | None = None) -> dict:
    """Run (or resume) the whole job; returns the manifest. ``progress(done, total, rate)``
    is called as candidates are labelled. Objects are the unit of work: each worker labels
    whole objects, resuming any it finds half done."""
    load_gripper(preset.gripper)  # an unknown gripper is refused before anything is written
    for path in find_meshes(preset.meshes):  # refuse a bad user mesh before any labelling
        load_user_object(path, preset.mesh_units, preset.mesh_repair, preset.density)
    out.mkdir(parents=True, exist_ok=True)
    text = json.dumps(asdict(preset), indent=2)
    _check_resume(out / "preset.json", json.loads(text))
    (out / "preset.json").write_text(text)
    plan = object_plan(preset)
    total = len(plan) * preset.candidates_per_object
    pending = [(preset, i, f, out) for i, f in plan if not h5_path(out, f, i).exists()]
    done = total - len(pending) * preset.candidates_per_object
    t0, start = time.time(), done

    def step():
        nonlocal done
        done += preset.candidates_per_object
        if progress:
            progress(done, total, (done - start) / max(time.time() - t0, 1e-9))

    if workers <= 1 and ray_address is None:
        for job in pending:
            _worker(job)
            step()
    else:
        with worker_pool(workers, ray_address) as pool:
            for _ in pool.imap_unordered(_worker, pending):
                step()
        if ray_address == "local":
            import ray
            ray.shutdown()
    return write_manifest(out, preset)
