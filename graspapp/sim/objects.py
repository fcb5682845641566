"""Objects for simulated trials: a built-in set (procedural shapes and pybullet_data meshes)
and any user mesh (OBJ, STL, PLY) or URDF (or a folder with ``model.urdf``). The object of
an ACRONYM-format grasp file (``.h5``: its mesh at its scale, mass and friction) is built
from these parts by ``data.acronym.acronym_object``.

User meshes are checked (finite, metres, non-degenerate), and convex-decomposed with
PyBullet's V-HACD in a subprocess (it can segfault) into a cache, so concave objects keep
their shape in dynamics (a single mesh is one convex hull).

Example::

    spec = resolve_object("cylinder_can")
    body = spawn_object(client, spec, T_world_obj)
"""

from __future__ import annotations

import hashlib
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as pb
import pybullet_data

from graspapp.errors import InputError, UnknownNameError
from graspapp.geometry.se3 import invert, pose_from_pos_quat, pose_to_pos_quat
from graspapp.robots import CACHE_DIR, private_tmp

MESH_SUFFIXES = (".obj", ".stl", ".ply")
OBJECT_SUFFIXES = MESH_SUFFIXES + (".urdf",)   # what resolve_object reads besides folders
DEFAULT_DENSITY = 400.0  # kg/m^3: household objects are mostly hollow or light
DEFAULT_FRICTION = 1.0


@dataclass(frozen=True)
class ObjectSpec:
    """shape: box (size = full extents), cylinder (radius, height), sphere (radius,),
    capsule (radius, length of the cylinder part), cone (radius, height), prism (circumradius,
    height, sides), mesh (collision = ``path``, a convex
    decomposition, scaled by ``scale``; None = decompose ``visual_path``, cached) or urdf
    (``path``). Metres and kilograms."""

    name: str
    category: str
    shape: str
    size: tuple[float, ...] = ()
    path: Path | None = None
    visual_path: Path | None = None
    scale: float = 1.0
    mass: float = 0.1
    friction: float = DEFAULT_FRICTION
    source: str = "procedural"
    color: tuple[float, float, float, float] = (0.85, 0.45, 0.2, 1.0)
    com: tuple[float, float, float] | None = None  # m, centre of mass in the mesh frame (None: the mesh origin)


def _pbd(rel: str) -> Path:
    return Path(pybullet_data.getDataPath()) / rel


def _builtin() -> dict[str, ObjectSpec]:
    P = "procedural"
    specs = [
        ObjectSpec("cube_5cm", "box", "box", (0.05, 0.05, 0.05), mass=0.10, source=P),
        ObjectSpec("box_small", "box", "box", (0.045, 0.065, 0.09), mass=0.15, source=P, color=(0.2, 0.5, 0.8, 1)),
        ObjectSpec("box_long", "bar", "box", (0.16, 0.04, 0.035), mass=0.12, source=P, color=(0.3, 0.7, 0.3, 1)),
        ObjectSpec("box_flat", "box", "box", (0.11, 0.07, 0.03), mass=0.10, source=P, color=(0.8, 0.7, 0.2, 1)),
        ObjectSpec("cylinder_can", "can", "cylinder", (0.033, 0.11), mass=0.18, source=P, color=(0.7, 0.1, 0.1, 1)),
        ObjectSpec("cylinder_thin", "bottle", "cylinder", (0.02, 0.14), mass=0.08, source=P, color=(0.2, 0.7, 0.7, 1)),
        ObjectSpec("sphere_6cm", "sphere", "sphere", (0.03,), mass=0.08, source=P, color=(0.8, 0.3, 0.6, 1)),
        ObjectSpec("capsule_bar", "handle", "capsule", (0.016, 0.12), mass=0.08, source=P, color=(0.5, 0.4, 0.8, 1)),
        ObjectSpec("cone", "cone", "cone", (0.035, 0.09), mass=0.08, source=P, color=(0.9, 0.6, 0.1, 1)),
        ObjectSpec("hex_prism", "prism", "prism", (0.03, 0.08, 6), mass=0.12, source=P, color=(0.4, 0.6, 0.3, 1)),
        ObjectSpec("duck", "toy", "mesh", path=_pbd("duck_vhacd.obj"), visual_path=_pbd("duck.obj"),
                   scale=0.05, mass=0.1, source="pybullet_data", color=(0.95, 0.8, 0.1, 1)),
        ObjectSpec("teddy", "toy", "mesh", path=_pbd("teddy2_VHACD_CHs.obj"), scale=0.07, mass=0.1,
                   source="pybullet_data", color=(0.6, 0.4, 0.25, 1)),
        ObjectSpec("jenga_block", "bar", "mesh", path=_pbd("jenga/jenga.obj"), mass=0.05, source="pybullet_data",
                   size=(0.15, 0.05, 0.03), color=(0.85, 0.7, 0.5, 1)),
        # pybullet_data's mug_col.obj fills the cavity: decompose the visual mesh instead.
        ObjectSpec("mug_pb", "mug", "mesh", visual_path=_pbd("objects/mug.obj"), mass=0.25, source="pybullet_data",
                   color=(0.9, 0.2, 0.2, 1)),
        ObjectSpec("blob_000", "random", "mesh", path=_pbd("random_urdfs/000/000.obj"), scale=0.012,
                   mass=0.1, source="pybullet_data", color=(0.1, 0.3, 0.9, 1)),
        ObjectSpec("blob_010", "random", "mesh", path=_pbd("random_urdfs/010/010.obj"), scale=0.011,
                   mass=0.1, source="pybullet_data", color=(0.1, 0.6, 0.4, 1)),
    ]
    return {s.name: s for s in specs}


BUILTIN = _builtin()


def list_objects() -> list[str]:
    return sorted(BUILTIN)


def resolve_object(name_or_path: str) -> ObjectSpec:
    """A built-in name, a URDF, a folder with model.urdf or a mesh file (OBJ/STL/PLY). An
    ACRONYM-format grasp file's object: ``data.acronym.acronym_object``."""
    if name_or_path in BUILTIN:
        return BUILTIN[name_or_path]
    path = Path(name_or_path).expanduser()
    if not path.exists():
        if any(c in name_or_path for c in "/\\.") :
            raise InputError(f"object file '{name_or_path}' does not exist")
        raise UnknownNameError("object", name_or_path, list_objects())
    if path.is_dir():
        if (path / "model.urdf").exists():
            return ObjectSpec(path.name, "user", "urdf", path=path / "model.urdf", source=str(path))
        raise InputError(f"folder '{path}' has no model.urdf; pass a URDF or a mesh file")
    suffix = path.suffix.lower()
    if suffix == ".urdf":
        return ObjectSpec(path.stem, "user", "urdf", path=path, source=str(path))
    if suffix in MESH_SUFFIXES:
        return mesh_object(path)
    raise InputError(f"'{path}' is not a mesh or URDF (expected {', '.join(OBJECT_SUFFIXES)} "
                     "or a folder)")


def mesh_object(path: Path, scale: float = 1.0, density: float = DEFAULT_DENSITY,
                friction: float = DEFAULT_FRICTION) -> ObjectSpec:
    """Check a user mesh and convex-decompose it (cached) for dynamics."""
    import trimesh

    try:
        mesh = trimesh.load(path, force="mesh")
    except Exception as e:  # trimesh raises many types on bad files
        raise InputError(f"cannot read mesh '{path}': {e}") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise InputError(f"'{path}' contains no triangles")
    if not np.isfinite(mesh.vertices).all():
        raise InputError(f"mesh '{path}' has NaN or infinite vertices")
    ext = mesh.extents * scale
    if ext.max() > 1.0:
        raise InputError(f"mesh '{path}' is {ext.max():.1f} units across: graspapp works in metres; "
                         "it looks like millimetres or centimetres, rescale the file")
    if ext.min() < 0.003:
        raise InputError(f"mesh '{path}' is flat or tiny ({ext.round(4).tolist()} m); graspable objects are >= 3 mm thick")
    volume = mesh.volume if mesh.is_watertight else mesh.convex_hull.volume
    mass = float(np.clip(density * abs(volume) * scale**3, 0.02, 2.0))
    return ObjectSpec(path.stem, "user", "mesh", path=convex_decomposition(path), visual_path=path,
                      scale=scale, mass=mass, friction=friction, source=str(path))


_VHACD_SCRIPT = """
import sys, pybullet as p
p.connect(p.DIRECT)
p.vhacd(sys.argv[1], sys.argv[2], sys.argv[3], resolution=int(sys.argv[4]))
"""


def _digest(path: Path, salt: str = "") -> str:
    return hashlib.sha1(path.read_bytes() + salt.encode()).hexdigest()[:16]


def merged_mesh(path: Path) -> Path:
    """``path`` as one merged triangle mesh OBJ (cached): V-HACD and PyBullet's concave
    meshes read only one object per file."""
    import trimesh

    out = CACHE_DIR / "meshes" / f"{_digest(path)}.obj"
    if not out.exists():
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = private_tmp(out)
        trimesh.load(path, force="mesh").export(tmp)
        tmp.replace(out)
    return out


def convex_decomposition(path: Path, resolution: int = 50_000) -> Path:
    """V-HACD compound (OBJ of convex parts) for ``path``, cached by content."""
    out = CACHE_DIR / "vhacd" / f"{_digest(path, str(resolution))}.obj"
    if out.exists():
        return out
    out.parent.mkdir(parents=True, exist_ok=True)
    src = merged_mesh(path)
    tmp = private_tmp(out)
    r = subprocess.run([sys.executable, "-c", _VHACD_SCRIPT, str(src), str(tmp), str(out.with_suffix(".log")),
                        str(resolution)], capture_output=True, timeout=300)
    if r.returncode != 0 or not tmp.exists():
        raise InputError(f"convex decomposition of '{path}' failed (V-HACD exit {r.returncode}); "
                         "repair the mesh (watertight, one object) and retry")
    tmp.replace(out)
    return out


def spawn_object(client: int, spec: ObjectSpec, T_world_obj: np.ndarray) -> int:
    """Create the object as a dynamic body; returns its PyBullet id."""
    pos, quat = pose_to_pos_quat(T_world_obj)
    if spec.shape == "urdf":
        body = pb.loadURDF(str(spec.path), pos, quat, physicsClientId=client)
    else:
        col, vis = _shapes(client, spec)
        body = pb.createMultiBody(spec.mass, col, vis, pos, quat, physicsClientId=client,
                                  baseInertialFramePosition=list(spec.com or (0.0, 0.0, 0.0)))
    pb.changeDynamics(body, -1, lateralFriction=spec.friction, rollingFriction=2e-3, spinningFriction=2e-3,
                      physicsClientId=client)
    return body


def com_link_pose(client: int, body: int) -> np.ndarray:
    """T_com_link: the body's base link (mesh) frame in its centre-of-mass frame, which
    PyBullet reports poses in (``ObjectSpec.com`` or a URDF's ``<inertial><origin>``)."""
    info = pb.getDynamicsInfo(body, -1, physicsClientId=client)
    return invert(pose_from_pos_quat(info[3], info[4]))


def visual_shapes(client: int, body: int) -> tuple:
    """The body's base visual shapes as (PyBullet geometry type, dimensions (3,), mesh file,
    T_com_shape (4, 4)): what a viewer needs to draw it at its centre-of-mass pose.
    Dimensions: box extents; sphere (radius, ...); cylinder and capsule (length, radius, 0);
    mesh scale."""
    T_com_link = com_link_pose(client, body)
    return tuple((int(d[2]), tuple(float(v) for v in d[3][:3]), d[4].decode(),
                  T_com_link @ pose_from_pos_quat(d[5], d[6]))
                 for d in pb.getVisualShapeData(body, physicsClientId=client) if d[1] == -1)


def _shapes(client: int, spec: ObjectSpec) -> tuple[int, int]:
    kw = dict(physicsClientId=client)
    c = spec.color
    if spec.shape == "box":
        half = [s / 2 for s in spec.size]
        return (pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, **kw),
                pb.createVisualShape(pb.GEOM_BOX, halfExtents=half, rgbaColor=c, **kw))
    if spec.shape == "cylinder":
        r, h = spec.size
        return (pb.createCollisionShape(pb.GEOM_CYLINDER, radius=r, height=h, **kw),
                pb.createVisualShape(pb.GEOM_CYLINDER, radius=r, length=h, rgbaColor=c, **kw))
    if spec.shape == "sphere":
        (r,) = spec.size
        return (pb.createCollisionShape(pb.GEOM_SPHERE, radius=r, **kw),
                pb.createVisualShape(pb.GEOM_SPHERE, radius=r, rgbaColor=c, **kw))
    if spec.shape == "capsule":
        r, h = spec.size
        return (pb.createCollisionShape(pb.GEOM_CAPSULE, radius=r, height=h, **kw),
                pb.createVisualShape(pb.GEOM_CAPSULE, radius=r, length=h, rgbaColor=c, **kw))
    if spec.shape in ("cone", "prism"):  # convex: one hull is exact
        path = _convex_primitive(spec)
        return (pb.createCollisionShape(pb.GEOM_MESH, fileName=str(path), **kw),
                pb.createVisualShape(pb.GEOM_MESH, fileName=str(path), rgbaColor=c, **kw))
    if spec.shape == "mesh":
        collision = spec.path or convex_decomposition(spec.visual_path)  # cached after the first time
        scale = [spec.scale] * 3
        if spec.size:  # a unit mesh stretched to size (jenga.obj is a unit box)
            scale = list(spec.size)
        col = pb.createCollisionShape(pb.GEOM_MESH, fileName=str(collision), meshScale=scale, **kw)
        vis = pb.createVisualShape(pb.GEOM_MESH, fileName=str(spec.visual_path or collision), meshScale=scale,
                                   rgbaColor=c, **kw)
        return col, vis
    raise InputError(f"unknown object shape '{spec.shape}'")


def _convex_primitive(spec: ObjectSpec) -> Path:
    """OBJ of a cone or prism (centred on its centroid), generated once into the cache."""
    import trimesh

    key = f"{spec.shape}-" + "-".join(f"{v:g}" for v in spec.size)
    out = CACHE_DIR / "primitives" / f"{key}.obj"
    if not out.exists():
        out.parent.mkdir(parents=True, exist_ok=True)
        if spec.shape == "cone":
            mesh = trimesh.creation.cone(radius=spec.size[0], height=spec.size[1], sections=48)
        else:
            r, h, n = spec.size
            mesh = trimesh.creation.cylinder(radius=r, height=h, sections=int(n))
        mesh.apply_translation(-mesh.center_mass)
        tmp = private_tmp(out)
        mesh.export(tmp)
        tmp.replace(out)
    return out


def convex_parts_path(mesh: Path) -> Path:
    """Where the data engine keeps a mesh's exact convex parts: ``<name>.parts.obj`` beside it."""
    return Path(mesh).with_suffix(".parts.obj")


def parts_center_of_mass(parts) -> np.ndarray:
    """Centre of mass of convex parts (trimesh meshes) at uniform density."""
    vol = np.array([abs(m.volume) for m in parts])
    return (np.array([m.center_mass for m in parts]) * vol[:, None]).sum(0) / vol.sum()


def read_convex_parts(path: Path) -> list:
    """The parts of a ``write_convex_parts`` OBJ (each part has its own vertices, so they are
    the unmerged mesh's connected pieces)."""
    import trimesh
    return trimesh.load(path, force="mesh", process=False).split(only_watertight=False)


def write_convex_parts(parts, path: Path) -> Path:
    """Write convex meshes as one OBJ with an ``o`` object per part (atomically): PyBullet
    makes a compound of one convex hull per object, like a V-HACD result."""
    lines, offset = [], 1
    for k, m in enumerate(parts):
        lines.append(f"o part_{k}")
        lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in m.vertices]
        lines += [f"f {a + offset} {b + offset} {c + offset}" for a, b, c in m.faces]
        offset += len(m.vertices)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = private_tmp(path)
    tmp.write_text("\n".join(lines) + "\n")
    tmp.replace(path)
    return path
