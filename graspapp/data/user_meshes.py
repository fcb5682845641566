"""User meshes for the data engine: OBJ, STL, PLY or URDF files, or folders of them, as
they come: scans that are not watertight, and URDFs whose convex decomposition is several
``<collision>`` meshes (or boxes, cylinders, spheres), the standard way to give one.

- Physics uses the collision geometry: a URDF's collision elements, every one with its
  origin and scale (each mesh file's objects as PyBullet reads them, one convex hull
  each); a bare mesh file is convex-decomposed with V-HACD by the labeller.
- Grasps are sampled on the visual surface: a URDF's visual meshes (else its collision
  geometry), or the file itself. A scan with holes is used as it is.
- Mass: a URDF's ``<inertial><mass>`` when it gives one, else the preset's density times
  a robust volume: the closed volume of a watertight surface, else the filled voxel volume
  of the scan, kept within 30-100 % of its convex hull's.

Refused, with the reason: unreadable files, no triangles, NaN vertices, sizes outside
1-50 cm after ``mesh_units``, a URDF with no geometry. Objects are named by a hash of their
content, so adding files to a folder never renames (and never reuses the labels of) another.

Example::

    files = find_meshes(["~/objects"])
    obj = load_user_object(files[0], units="m")
"""

from __future__ import annotations

import hashlib
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from graspapp.data.objects import ProceduralObject
from graspapp.errors import InputError

SUFFIXES = (".obj", ".stl", ".ply", ".urdf")
UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}
MIN_EXTENT, MAX_EXTENT = 0.01, 0.5  # m


def find_meshes(paths) -> list[Path]:
    """Every mesh file named or inside the folders named, sorted. A folder holding a URDF
    is one object: its other mesh files are that URDF's parts."""
    files: list[Path] = []
    for p in paths:
        p = Path(p).expanduser()
        if p.is_dir():
            urdf_dirs = {f.parent for f in p.rglob("*.urdf")}
            files += sorted(f for f in p.rglob("*") if f.suffix.lower() in SUFFIXES
                            and (f.suffix.lower() == ".urdf" or not any(d in urdf_dirs for d in (f.parent, *f.parents))))
        elif p.is_file() and p.suffix.lower() in SUFFIXES:
            files.append(p)
        else:
            raise InputError(f"mesh path '{p}' is not a folder or a {'/'.join(SUFFIXES)} file")
    return files


def _obj_objects(path: Path) -> list[trimesh.Trimesh] | None:
    """The ``o`` / ``g`` objects of an OBJ file, as PyBullet reads them (each a convex hull
    in a collision shape), or None when it has at most one. trimesh merges them."""
    verts, groups, current = [], {}, None
    for line in path.read_text(errors="replace").splitlines():
        tag, _, rest = line.strip().partition(" ")
        if tag == "v":
            verts.append([float(x) for x in rest.split()[:3]])
        elif tag in ("o", "g"):
            current = rest or f"group_{len(groups)}"
        elif tag == "f":
            idx = [int(t.split("/")[0]) for t in rest.split()]
            idx = [i - 1 if i > 0 else len(verts) + i for i in idx]
            groups.setdefault(current, []).extend([idx[0], idx[k], idx[k + 1]] for k in range(1, len(idx) - 1))
    if len(groups) < 2:
        return None
    v = np.array(verts)
    return [trimesh.Trimesh(v, np.array(f), process=True) for f in groups.values()]


def _read(path: Path, split: bool = False) -> list[trimesh.Trimesh]:
    """The meshes of a file: one, or with ``split`` an OBJ's objects one by one."""
    try:
        objects = _obj_objects(path) if split and path.suffix.lower() == ".obj" else None
        loaded = objects or trimesh.load(path, force="mesh")
    except Exception as e:  # trimesh raises many types for bad files
        raise InputError(f"cannot read mesh '{path}': {e}") from None
    meshes = [m for m in (loaded if isinstance(loaded, list) else [loaded])
              if isinstance(m, trimesh.Trimesh) and len(m.faces)]
    if not meshes:
        raise InputError(f"mesh '{path}' has no faces")
    return meshes


def _origin(el) -> np.ndarray:
    T = np.eye(4)
    o = el.find("origin")
    if o is not None:
        T[:3, 3] = [float(x) for x in o.get("xyz", "0 0 0").split()]
        T[:3, :3] = Rotation.from_euler("xyz", [float(x) for x in o.get("rpy", "0 0 0").split()]).as_matrix()
    return T


def _geometry(el, urdf: Path, hulls: bool) -> list[trimesh.Trimesh]:
    """The meshes of one <visual> or <collision> element, in the link frame, metres of the
    file (before mesh_units). ``hulls``: each mesh object as the convex hull PyBullet uses."""
    g = el.find("geometry")
    if g is None or not len(g):
        return []
    shape = g[0]
    if shape.tag == "mesh":
        fname = shape.get("filename", "").removeprefix("package://").removeprefix("file://")
        path = (urdf.parent / fname).resolve()
        if not path.exists():
            raise InputError(f"URDF '{urdf}' names mesh '{fname}', which does not exist")
        scale = [float(x) for x in shape.get("scale", "1 1 1").split()]
        meshes = [m.convex_hull for m in _read(path, split=True)] if hulls else _read(path)
        for m in meshes:
            m.apply_scale(scale)
    elif shape.tag == "box":
        meshes = [trimesh.creation.box([float(x) for x in shape.get("size").split()])]
    elif shape.tag == "cylinder":
        meshes = [trimesh.creation.cylinder(radius=float(shape.get("radius")), height=float(shape.get("length")))]
    elif shape.tag == "sphere":
        meshes = [trimesh.creation.icosphere(subdivisions=3, radius=float(shape.get("radius")))]
    else:
        raise InputError(f"URDF '{urdf}' has a <{shape.tag}> geometry; graspapp reads mesh, box, cylinder, sphere")
    T = _origin(el)
    for m in meshes:
        m.apply_transform(T)
    return meshes


def _urdf(path: Path) -> tuple[trimesh.Trimesh, list[trimesh.Trimesh], float | None]:
    """(visual surface, convex collision parts, mass or None) of a one-link URDF object; no
    collision geometry: no parts (the labeller decomposes the surface)."""
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as e:
        raise InputError(f"URDF '{path}' is not valid XML: {e}") from None
    links = root.findall("link")
    if len(links) != 1:
        raise InputError(f"URDF '{path}' has {len(links)} links; an object to grasp is one rigid link")
    link = links[0]
    parts = [m for c in link.findall("collision") for m in _geometry(c, path, hulls=True)]
    visual = [m for v in link.findall("visual") for m in _geometry(v, path, hulls=False)]
    if not parts and not visual:
        raise InputError(f"URDF '{path}' has no <collision> or <visual> geometry")
    mass_el = link.find("inertial/mass")
    mass = float(mass_el.get("value")) if mass_el is not None else None
    surface = trimesh.util.concatenate(visual or parts)
    return surface, parts, mass if mass and mass > 0 else None


def robust_volume(mesh: trimesh.Trimesh) -> float:
    """m^3 of a surface that may have holes: its closed volume if watertight, else its
    filled voxel volume (pitch 1/64 of its size), within 30-100 % of its hull's."""
    hull = float(mesh.convex_hull.volume)
    if mesh.is_watertight:
        return abs(float(mesh.volume))
    vox = float(mesh.voxelized(pitch=mesh.extents.max() / 64).fill().volume)
    return float(np.clip(vox, 0.3 * hull, hull))


def object_name(path: Path) -> str:
    """``user_<hash>``: a hash of the file's bytes and, for a URDF, of the mesh files it names."""
    h = hashlib.sha256(path.read_bytes())
    if path.suffix.lower() == ".urdf":
        try:
            meshes = {m.get("filename", "") for m in ET.parse(path).getroot().iter("mesh")}
        except ET.ParseError as e:
            raise InputError(f"URDF '{path}' is not valid XML: {e}") from None
        for name in sorted(meshes):
            f = (path.parent / name.removeprefix("package://").removeprefix("file://")).resolve()
            if f.is_file():
                h.update(name.encode() + f.read_bytes())
    return f"user_{h.hexdigest()[:12]}"


def load_user_object(path: Path, units: str = "m", repair: str = "fix", density: float = 150.0) -> ProceduralObject:
    """The object of one user file, standing on its base (frame at the centre of the base),
    metres; ``repair`` "hull" replaces surface and physics by the convex hull."""
    if units not in UNITS:
        raise InputError(f"mesh_units must be one of {', '.join(UNITS)}, got '{units}'")
    if repair not in ("fix", "hull"):
        raise InputError(f"mesh_repair must be 'fix' or 'hull', got '{repair}'")
    if path.suffix.lower() == ".urdf":
        surface, parts, mass = _urdf(path)
    else:
        surface, parts, mass = trimesh.util.concatenate(_read(path)), [], None
    if not np.isfinite(surface.vertices).all() or any(not np.isfinite(p.vertices).all() for p in parts):
        raise InputError(f"mesh '{path}' has NaN or infinite vertices")
    s = UNITS[units]
    ext = float(surface.extents.max()) * s
    if ext > MAX_EXTENT:
        raise InputError(f"'{path}' is {ext:.3g} m across (after mesh_units = \"{units}\"); an object to grasp is "
                         f"at most {MAX_EXTENT} m: if the file is in millimetres or centimetres set mesh_units")
    if ext < MIN_EXTENT:
        raise InputError(f"'{path}' is {ext:.3g} m across (after mesh_units = \"{units}\"); under {MIN_EXTENT} m "
                         "is too small to grasp: check mesh_units")
    surface.merge_vertices()
    if not surface.is_watertight:
        trimesh.repair.fill_holes(surface)
        trimesh.repair.fix_normals(surface)
    if repair == "hull":
        surface, parts = surface.convex_hull, [surface.convex_hull]
    lo, hi = surface.bounds * s
    T = np.diag([s, s, s, 1.0])
    T[:3, 3] = [-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]]  # on its base
    for m in (surface, *parts):
        m.apply_transform(T)
    if mass is None:
        mass = max(density * robust_volume(surface), 0.005)
    return ProceduralObject(object_name(path), path.parent.name or "user", surface,
                            {"source": str(path), "units": units, "watertight": bool(surface.is_watertight),
                             "collision_parts": len(parts)}, parts=parts or None, mass=mass)
