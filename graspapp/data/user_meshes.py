"""User meshes for the data engine: OBJ, STL, PLY or URDF files, or folders of them.

Each file is checked before any labelling starts, so a bad one stops the job at once with
the reason and the fix: units (``mesh_units``: the file's unit, converted to metres; an
object must measure 1 cm-50 cm), watertightness (holes are filled and normals fixed with
trimesh; a mesh still open is refused, or replaced by its convex hull with
``mesh_repair = "hull"``). Mass comes from the preset's density, the convex decomposition
for simulation is made (and cached) by the grasp test like any other object, and the
preset's friction applies. A file's category is its folder's name.

Example::

    files = find_meshes(["~/objects"])
    obj = load_user_object(files[0], index=0, units="mm")
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import trimesh

from graspapp.data.objects import ProceduralObject, on_base
from graspapp.errors import InputError

SUFFIXES = (".obj", ".stl", ".ply", ".urdf")
UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}
MIN_EXTENT, MAX_EXTENT = 0.01, 0.5  # m


def find_meshes(paths) -> list[Path]:
    """Every mesh file named or inside the folders named, sorted (a stable object order)."""
    files: list[Path] = []
    for p in paths:
        p = Path(p).expanduser()
        if p.is_dir():
            files += sorted(f for f in p.rglob("*") if f.suffix.lower() in SUFFIXES)
        elif p.is_file() and p.suffix.lower() in SUFFIXES:
            files.append(p)
        else:
            raise InputError(f"mesh path '{p}' is not a folder or a {'/'.join(SUFFIXES)} file")
    return files


def _urdf_mesh(path: Path) -> tuple[Path, np.ndarray]:
    """The first collision (else visual) mesh of a URDF and its scale."""
    root = ET.parse(path).getroot()
    for tag in ("collision", "visual"):
        for m in root.iter(tag):
            mesh = m.find("geometry/mesh")
            if mesh is not None:
                fname = mesh.get("filename", "").removeprefix("package://").removeprefix("file://")
                scale = np.array([float(x) for x in mesh.get("scale", "1 1 1").split()])
                return (path.parent / fname).resolve(), scale
    raise InputError(f"URDF '{path}' has no <mesh> in a collision or visual element")


def load_user_mesh(path: Path, units: str = "m", repair: str = "fix") -> trimesh.Trimesh:
    if units not in UNITS:
        raise InputError(f"mesh_units must be one of {', '.join(UNITS)}, got '{units}'")
    scale = np.ones(3)
    src = path
    if path.suffix.lower() == ".urdf":
        src, scale = _urdf_mesh(path)
    try:
        mesh = trimesh.load(src, force="mesh")
    except Exception as e:  # trimesh raises many types for bad files
        raise InputError(f"cannot read mesh '{src}': {e}") from None
    if len(mesh.faces) == 0:
        raise InputError(f"mesh '{src}' has no faces")
    mesh.apply_transform(np.diag([*(scale * UNITS[units]), 1.0]))
    ext = float(mesh.extents.max())
    if ext > MAX_EXTENT:
        raise InputError(f"'{path}' is {ext:.3g} m across (after mesh_units = \"{units}\"); an object to grasp is "
                         f"at most {MAX_EXTENT} m: if the file is in millimetres or centimetres set mesh_units")
    if ext < MIN_EXTENT:
        raise InputError(f"'{path}' is {ext:.3g} m across (after mesh_units = \"{units}\"); under {MIN_EXTENT} m "
                         "is too small to grasp: check mesh_units")
    if not mesh.is_watertight:
        mesh.merge_vertices()
        trimesh.repair.fill_holes(mesh)
        trimesh.repair.fix_normals(mesh)
    if not mesh.is_watertight:
        if repair != "hull":
            raise InputError(f"'{path}' is not watertight and hole filling did not close it; close it in a mesh "
                             "tool, or set mesh_repair = \"hull\" to use its convex hull")
        mesh = mesh.convex_hull
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def load_user_object(path: Path, index: int, units: str = "m", repair: str = "fix") -> ProceduralObject:
    mesh = on_base(load_user_mesh(path, units, repair))
    return ProceduralObject(f"user_{index:04d}", path.parent.name or "user", mesh,
                            {"source": str(path), "units": units})
