"""ACRONYM-format grasp files: one h5 per object, read and written exactly as published.

Layout (Eppner et al., ICRA 2021): ``grasps/transforms`` (N, 4, 4) float64 in the scaled
mesh frame (mesh units x ``object/scale`` = metres, not centred), ``grasps/qualities/flex/*``
(N,) with ``object_in_gripper`` 0/1 and the object-motion measures, ``gripper/type`` and
``gripper/configuration``, ``object/{file, scale, mass, friction, density, com, inertia,
volume}``. Grasp poses use the graspapp convention (it is ACRONYM's). Extra groups (such
as ``grasps/affordance/*`` in the shared subset, or graspapp's ``grasps/regions``) are
kept as they are.

Example::

    rec = read_acronym("Mug_10f6..._0.00026.h5")
    rec.transforms.shape, rec.success.mean(), rec.mesh_path
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import h5py
import numpy as np

from graspapp.errors import InputError
from graspapp.geometry.se3 import is_rigid

if TYPE_CHECKING:
    from graspapp.sim.objects import ObjectSpec

QUALITY_KEYS = ("object_in_gripper", "object_motion_during_closing_angular", "object_motion_during_closing_linear",
                "object_motion_during_shaking_angular", "object_motion_during_shaking_linear")


@dataclass
class AcronymRecord:
    """One object's grasps. ``transforms`` (N, 4, 4) in the scaled mesh frame (metres);
    ``qualities`` name -> (N,) arrays (``object_in_gripper`` is the success label)."""

    transforms: np.ndarray
    qualities: dict[str, np.ndarray]
    mesh_file: str
    scale: float
    mass: float
    friction: float
    gripper_type: str = "panda"
    gripper_configuration: tuple[float, ...] = (0.04,)
    density: float | None = None
    com: np.ndarray | None = None        # as stored; real ACRONYM files: not in the mesh frame (GraspObject.from_record)
    inertia: np.ndarray | None = None
    volume: float | None = None
    extra: dict[str, np.ndarray] = field(default_factory=dict)   # other datasets, by h5 path
    source: Path | None = None

    @property
    def success(self) -> np.ndarray:
        return np.asarray(self.qualities["object_in_gripper"]).astype(bool)

    @property
    def widths(self) -> np.ndarray:
        """(N,) closed finger widths in metres from the physics test; NaN where the file has none."""
        w = self.qualities.get("width")
        return np.full(len(self.transforms), np.nan) if w is None else np.asarray(w, dtype=float)

    @property
    def mesh_path(self) -> Path:
        """``object/file`` resolved against the folder above ``grasps/`` (as published)."""
        if self.source is None:
            return Path(self.mesh_file)
        root = self.source.parent.parent if self.source.parent.name == "grasps" else self.source.parent
        return root / self.mesh_file

    def load_mesh(self):
        """The object's mesh in metres (``object/file`` at ``object/scale``), as a trimesh."""
        import trimesh

        mesh = trimesh.load(self.mesh_path, force="mesh")
        mesh.apply_scale(self.scale)
        return mesh

    @property
    def mesh_id(self) -> str:
        """The mesh's identity (file stem), the unit of train/test splits."""
        return Path(self.mesh_file).stem


def _str(value) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)


def read_acronym(path: str | Path) -> AcronymRecord:
    path = Path(path)
    try:
        h = h5py.File(path, "r")
    except OSError as e:
        raise InputError(f"cannot open ACRONYM file '{path}': {e}") from None
    with h:
        try:
            T = np.asarray(h["grasps/transforms"], dtype=np.float64)
            q = {k: np.asarray(v) for k, v in h["grasps/qualities/flex"].items()} if "grasps/qualities/flex" in h else {}
            obj = h["object"]
            rec = AcronymRecord(
                transforms=T, qualities=q, mesh_file=_str(obj["file"][()]), scale=float(obj["scale"][()]),
                mass=float(obj["mass"][()]), friction=float(obj["friction"][()]) if "friction" in obj else 1.0,
                gripper_type=_str(h["gripper/type"][()]) if "gripper/type" in h else "panda",
                gripper_configuration=tuple(np.atleast_1d(h["gripper/configuration"][()]).tolist())
                if "gripper/configuration" in h else (0.04,),
                density=float(obj["density"][()]) if "density" in obj else None,
                com=np.asarray(obj["com"]) if "com" in obj else None,
                inertia=np.asarray(obj["inertia"]) if "inertia" in obj else None,
                volume=float(obj["volume"][()]) if "volume" in obj else None, source=path)
        except KeyError as e:
            raise InputError(f"'{path}' is not an ACRONYM grasp file: missing {e}") from None
        # Per-grasp qualities are (N,); anything else under flex/ is kept as an extra.
        for k in [k for k, v in rec.qualities.items() if v.shape != (len(T),)]:
            rec.extra[f"grasps/qualities/flex/{k}"] = rec.qualities.pop(k)
        known = {"grasps/transforms"} | {f"grasps/qualities/flex/{k}" for k in rec.qualities} | set(rec.extra)
        h.visititems(lambda name, o: rec.extra.__setitem__(name, np.asarray(o)) if isinstance(o, h5py.Dataset)
                     and not name.startswith(("object/", "gripper/")) and name not in known else None)
    if T.ndim != 3 or T.shape[1:] != (4, 4):
        raise InputError(f"'{path}': grasps/transforms has shape {T.shape}, expected (N, 4, 4)")
    if "object_in_gripper" not in rec.qualities and rec.qualities:
        raise InputError(f"'{path}': grasps/qualities/flex has no per-grasp object_in_gripper label")
    return rec


def write_acronym(path: str | Path, rec: AcronymRecord) -> None:
    """Write ``rec`` atomically (a temporary file renamed into place)."""
    path = Path(path)
    T = np.asarray(rec.transforms, dtype=np.float64)
    if T.ndim != 3 or T.shape[1:] != (4, 4) or (len(T) and not is_rigid(T).all()):
        raise InputError(f"grasp transforms must be (N, 4, 4) rigid transforms, got {T.shape}")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".h5.tmp")
    with h5py.File(tmp, "w") as h:
        h["grasps/transforms"] = T
        for k, v in rec.qualities.items():
            h[f"grasps/qualities/flex/{k}"] = np.asarray(v)
        h["gripper/type"] = rec.gripper_type
        h["gripper/configuration"] = np.asarray(rec.gripper_configuration, dtype=np.float64)
        h["object/file"] = rec.mesh_file
        h["object/scale"] = float(rec.scale)
        h["object/mass"] = float(rec.mass)
        h["object/friction"] = float(rec.friction)
        for k in ("density", "volume"):
            if getattr(rec, k) is not None:
                h[f"object/{k}"] = float(getattr(rec, k))
        for k in ("com", "inertia"):
            if getattr(rec, k) is not None:
                h[f"object/{k}"] = np.asarray(getattr(rec, k), dtype=np.float64)
        for name, value in rec.extra.items():
            value = np.asarray(value)
            if value.dtype.kind == "U":  # h5py stores text as variable-length UTF-8
                value = value.astype(object).astype(h5py.string_dtype())
            h[name] = value
    tmp.replace(path)


def acronym_object(h5: Path) -> ObjectSpec:
    """The object of an ACRONYM-format grasp file (a real ACRONYM file or a ``graspapp data``
    dataset's): its mesh at ``object/scale``, its mass and friction. Physics on the convex
    parts the data engine labelled it with (``<mesh>.parts.obj``, centre of mass of the parts
    at uniform density, as the floating-gripper test) where they exist, else on a V-HACD of
    the mesh (centre of mass of the mesh: ACRONYM's own ``object/com`` is not in the mesh
    frame, ``GraspObject.from_record``)."""
    from graspapp.sim.objects import (ObjectSpec, convex_decomposition, convex_parts_path, parts_center_of_mass,  # noqa: F811
                                      read_convex_parts)

    rec = read_acronym(h5)
    if not rec.mesh_path.exists():
        raise InputError(f"the mesh of '{h5}' ({rec.mesh_path}) does not exist; keep the file's folder layout "
                         "(object/file is relative to the folder above grasps/)")
    parts = convex_parts_path(rec.mesh_path)
    if parts.exists():
        com = parts_center_of_mass(read_convex_parts(parts)) * rec.scale
    else:
        com = rec.load_mesh().center_mass
    return ObjectSpec(Path(h5).stem, "dataset", "mesh", path=parts if parts.exists() else convex_decomposition(rec.mesh_path),
                      visual_path=rec.mesh_path, scale=rec.scale, mass=float(rec.mass), friction=float(rec.friction),
                      source=str(h5), com=tuple(float(c) for c in com))
