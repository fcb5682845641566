"""Torch datasets over the data engine's output (or real ACRONYM files): point clouds and
grasps in GraspLDM's normalised representation, with the paper's online augmentation.

One item = one object: ``points`` (num_points, 3) and ``grasps`` (grasps_per_item, 6) about
the cloud centroid and scaled (see ``graspapp.geometry.grasp_vector``), the same grasps as
``poses`` (4 x 4, metres, about the centroid), ``widths`` (metres, the closed width from the
physics test; NaN where unknown), ``success`` (0/1) and ``regions`` (0 top, 1 body, 2 bottom;
-1 where the file has none). ``positive_fraction`` draws that share from the successes and
the rest from the failures (for the classifier); otherwise ``positives_only`` decides.
``generated`` ({"poses": (objects, views, G, 4, 4) in the mesh frame, "success": (objects,
views, G)}) replaces ``generated_fraction`` of each item's grasps by a generator's own
physics-labelled samples on the same view (GraspGen-style on-generator examples).
Full clouds are sampled from the mesh surface; single-view clouds come from ``views/``
(``graspapp data render``) with only the grasps that view sees.

Augmentation (training only): a rotation about a uniformly random axis on the whole sphere
(the authors drew the axis from the positive octant only), jitter with sigma 5 mm clipped
at 5 mm, and dropout of up to 40 % of the points, replaced by duplicates of kept ones.

Example::

    ds = GraspDataset(Path("data/default"), split="train", view="full", positives_only=True)
    item = ds[0]; item["points"].shape, item["grasps"].shape
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from graspapp.data.acronym import read_acronym
from graspapp.errors import InputError
from graspapp.geometry.grasp_vector import TRANSLATION_SCALE, encode_grasps


def augment(points: np.ndarray, poses: np.ndarray, rng: np.random.Generator, jitter: float = 0.005,
            max_dropout: float = 0.4, rotation: str = "sphere") -> tuple[np.ndarray, np.ndarray]:
    """Rotate cloud and grasps together about the cloud centroid (uniform angle about a
    uniformly random axis, or about +z only with ``rotation="z"``, which keeps the top / body /
    bottom regions meaningful), jitter the points and drop up to ``max_dropout`` of them
    (replaced by duplicates)."""
    c = points.mean(axis=0)
    axis = _unit(rng.normal(size=3)) if rotation == "sphere" else np.array([0.0, 0.0, 1.0])
    R = Rotation.from_rotvec(axis * rng.uniform(0, 2 * np.pi)).as_matrix()
    pts = (points - c) @ R.T + c
    T = poses.copy()
    T[:, :3, :3] = R @ poses[:, :3, :3]
    T[:, :3, 3] = (poses[:, :3, 3] - c) @ R.T + c
    pts = pts + np.clip(rng.normal(0, jitter, pts.shape), -jitter, jitter)
    n_drop = int(rng.uniform(0, max_dropout) * len(pts))
    if n_drop:
        drop = rng.choice(len(pts), n_drop, replace=False)
        keep = np.setdiff1d(np.arange(len(pts)), drop)
        pts[drop] = pts[rng.choice(keep, n_drop)]
    return pts, T


def split_files(folder: Path, split: str, splits: Path | None = None, families: list[str] | tuple = ()) -> list[Path]:
    """The h5 files of ``split`` in ``splits`` (default ``folder/splits.json``); entries are
    relative to ``folder`` or to ``folder/grasps`` (as in ACRONYM's own split files).
    ``families``: only the objects of these categories (``folder/manifest.json``, written by
    ``graspapp data generate``); ``"primitive"`` stands for the data engine's primitive families."""
    splits = Path(splits) if splits else folder / "splits.json"
    try:
        names = json.loads(splits.read_text())[split]
    except (OSError, KeyError, json.JSONDecodeError) as e:
        raise InputError(f"no split '{split}' in '{splits}' ({e}); run graspapp data generate or give a splits file") from None
    if families:
        names = _of_families(folder, names, families)
    out = []
    for n in names:
        path = next((p for p in (folder / n, folder / "grasps" / n) if p.exists()), None)
        if path is None:
            raise InputError(f"split '{split}' of '{splits}' names '{n}', which is not in '{folder}' or its grasps/")
        out.append(path)
    return out


def _of_families(folder: Path, names: list[str], families) -> list[str]:
    from graspapp.data.objects import PRIMITIVES
    try:
        category = {e["file"]: e["category"] for e in json.loads((folder / "manifest.json").read_text())}
    except (OSError, KeyError, json.JSONDecodeError) as e:
        raise InputError(f"families needs '{folder}/manifest.json' with each object's category ({e}); "
                         "graspapp data generate writes it, or give a splits file instead") from None
    named = set(families) - {"primitive"}
    unknown = named - set(category.values())
    if unknown:
        raise InputError(f"families {sorted(unknown)} are not in '{folder}' (it has {sorted(set(category.values()))}, "
                         "or 'primitive')")
    wanted = named | (set(PRIMITIVES) if "primitive" in families else set())
    return [n for n in names if category.get(n, category.get(f"grasps/{n}")) in wanted]


def _draw(idx: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    if len(idx) == 0 or n <= 0:
        return np.zeros(0, int)
    return rng.choice(idx, n, replace=len(idx) < n)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


class GraspDataset:
    """Indexable dataset of objects (usable by torch's DataLoader: items are numpy dicts)."""

    def __init__(self, folder: Path, split: str = "train", view: str = "full", num_points: int = 1024,
                 grasps_per_item: int = 100, positives_only: bool = True, augment: bool = True, seed: int = 0,
                 positive_fraction: float | None = None, rotation: str = "sphere", splits: Path | None = None,
                 families: list[str] | tuple = (),
                 generated: dict | None = None, generated_fraction: float = 0.0, origin: float = 0.0):
        if view not in ("full", "single"):
            raise InputError(f"view must be 'full' or 'single', got '{view}'")
        if rotation not in ("sphere", "z"):
            raise InputError(f"rotation must be 'sphere' or 'z', got '{rotation}'")
        self.rotation = rotation
        self.folder, self.view = Path(folder), view
        self.files = files = split_files(self.folder, split, splits, families)
        if not files:
            raise InputError(f"split '{split}' of '{self.folder}' has no objects{' of ' + ', '.join(families) if families else ''}; "
                             "give a splits file or families that name some")
        self.records = [read_acronym(f) for f in files]
        self.meshes = [rec.load_mesh() for rec in self.records]
        if view == "single":
            self.views = [np.load(self.folder / "views" / f"{f.stem}.npz") for f in files]
        self.num_points, self.grasps_per_item = num_points, grasps_per_item
        self.positives_only, self.augment = positives_only, augment
        self.positive_fraction = positive_fraction
        self.generated, self.generated_fraction = generated, generated_fraction
        self.origin = origin  # the grasp vector's origin along +z (GraspLDMConfig.grasp_origin)
        self.rng = np.random.default_rng(seed)

    def __len__(self) -> int:
        return len(self.records)

    def __getitem__(self, i: int) -> dict:
        rng, rec = self.rng, self.records[i]
        keep = np.ones(len(rec.transforms), bool)
        k = None
        if self.view == "full":
            points, _ = trimesh.sample.sample_surface(self.meshes[i], self.num_points, seed=int(rng.integers(2**31)))
        else:
            v = self.views[i]
            k = int(rng.integers(len(v["T_obj_cam"])))
            points = v[f"points_{k}"].astype(np.float64)
            keep = keep & v["visible"][k]
            if len(points) == 0:
                raise InputError(f"view {k} of object {i} is empty; re-render with other seeds")
            points = points[rng.choice(len(points), self.num_points, replace=len(points) < self.num_points)]
        if self.positive_fraction is not None:
            seen = keep  # single view: the grasps this view sees; full: all
            n_pos = int(round(self.positive_fraction * self.grasps_per_item))
            pick = np.concatenate([_draw(np.flatnonzero(seen & rec.success), n_pos, rng),
                                   _draw(np.flatnonzero(seen & ~rec.success), self.grasps_per_item - n_pos, rng)])
            if len(pick) < self.grasps_per_item:  # one class missing in this view
                pick = np.concatenate([pick, _draw(np.flatnonzero(seen), self.grasps_per_item - len(pick), rng)])
        else:
            if self.positives_only:
                keep = keep & rec.success
            idx = np.flatnonzero(keep)
            if len(idx) == 0:
                idx = np.arange(len(rec.transforms))  # nothing qualifies: fall back to all, flagged by success
            pick = _draw(idx, self.grasps_per_item, rng)
        poses = rec.transforms[pick]
        success = rec.success[pick].astype(np.float32)
        regions = rec.extra.get("grasps/regions")
        regions = (np.asarray(regions)[pick] if regions is not None else np.full(len(pick), -1)).astype(np.int64)
        widths = rec.widths[pick].astype(np.float32)  # NaN: unknown
        if self.generated is not None:  # the generator's own labelled samples on this view
            g_poses, g_success = self.generated["poses"][i], self.generated["success"][i]
            kk = k if k is not None and k < len(g_poses) else int(rng.integers(len(g_poses)))
            n = int(round(self.generated_fraction * len(pick)))
            j = rng.integers(0, g_poses.shape[1], n)
            poses[:n], success[:n], regions[:n], widths[:n] = g_poses[kk, j], g_success[kk, j], -1, np.nan
        if self.augment:
            points, poses = augment(np.asarray(points, dtype=np.float64), poses, rng, rotation=self.rotation)
        centroid = points.mean(axis=0)
        rel = poses.copy()
        rel[:, :3, 3] -= centroid
        return {"poses": rel.astype(np.float32), "regions": regions,
                "points": ((points - centroid) / TRANSLATION_SCALE).astype(np.float32),
                "grasps": encode_grasps(poses, centroid, self.origin).astype(np.float32), "widths": widths,
                "success": success, "centroid": centroid.astype(np.float32)}
