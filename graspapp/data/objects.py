"""The built-in, licence-clean object set of the data engine: procedural families with
randomised proportions in graspable size ranges, each with a category label.

Every mesh is made from a seed (so the whole set regenerates from scratch), in metres, with
its frame at the centre of its base and +z up in the upright ("un-rotated") pose that the
top / body / bottom region labels refer to. Revolved families (mugs, bottles, bowls, cans,
cups, vases) are watertight solids of revolution; composites (mugs' handles, L- and
T-shapes, convex compositions) are unions of overlapping watertight parts.

Example::

    spec = make_object("mug", np.random.default_rng(3))
    spec.mesh.export("mug_3.obj"); spec.category  # "mug"
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import trimesh

from graspapp.data import household
from graspapp.errors import UnknownNameError


@dataclass
class ProceduralObject:
    """``mesh``: the surface (grasps are sampled on it, views rendered from it); physics
    uses ``parts`` (convex meshes in the same frame), else a V-HACD decomposition of
    ``mesh``; ``mass`` kg (None: the preset's density times the mesh's volume)."""

    name: str
    category: str
    mesh: trimesh.Trimesh
    params: dict
    parts: list[trimesh.Trimesh] | None = None   # convex pieces: a family's exact ones, a URDF's collision
    mass: float | None = None


def _u(rng, lo, hi):
    return float(rng.uniform(lo, hi))


def _revolve(profile: list[tuple[float, float]], sections: int = 48) -> trimesh.Trimesh:
    """Solid of revolution of a (radius, height) polyline running from the axis at the bottom
    round the outside and back to the axis at the top (or bottom, for shells)."""
    return trimesh.creation.revolve(np.asarray(profile, dtype=float), sections=sections)


def on_base(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """Frame at the centre of the base: bbox centre in x, y; min z = 0."""
    lo, hi = mesh.bounds
    mesh.apply_translation([-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]])
    return mesh


def _union(parts: list[trimesh.Trimesh]) -> trimesh.Trimesh:
    return trimesh.util.concatenate(parts)


def box(rng):
    s = [_u(rng, 0.03, 0.07), _u(rng, 0.04, 0.12), _u(rng, 0.04, 0.14)]
    return trimesh.creation.box(s), {"size": s}


def cube(rng):
    a = _u(rng, 0.03, 0.065)
    return trimesh.creation.box([a, a, a]), {"size": a}


def flat_box(rng):
    s = [_u(rng, 0.05, 0.12), _u(rng, 0.04, 0.075), _u(rng, 0.015, 0.035)]
    return trimesh.creation.box(s), {"size": s}


def bar(rng):
    s = [_u(rng, 0.12, 0.22), _u(rng, 0.015, 0.04), _u(rng, 0.015, 0.04)]
    return trimesh.creation.box(s), {"size": s}


def cylinder(rng):
    r, h = _u(rng, 0.02, 0.035), _u(rng, 0.05, 0.15)
    return trimesh.creation.cylinder(radius=r, height=h, sections=48), {"radius": r, "height": h}


def thin_cylinder(rng):
    r, h = _u(rng, 0.008, 0.018), _u(rng, 0.08, 0.2)
    return trimesh.creation.cylinder(radius=r, height=h, sections=32), {"radius": r, "height": h}


def sphere(rng):
    r = _u(rng, 0.02, 0.037)
    return trimesh.creation.icosphere(subdivisions=3, radius=r), {"radius": r}


def ellipsoid(rng):
    m = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    s = [_u(rng, 0.02, 0.035), _u(rng, 0.025, 0.06), _u(rng, 0.02, 0.05)]
    m.apply_scale(s)
    return m, {"radii": s}


def capsule(rng):
    r, h = _u(rng, 0.012, 0.03), _u(rng, 0.04, 0.14)
    return trimesh.creation.capsule(height=h, radius=r, count=[24, 24]), {"radius": r, "length": h}


def cone(rng):
    r, h = _u(rng, 0.025, 0.045), _u(rng, 0.05, 0.12)
    return trimesh.creation.cone(radius=r, height=h, sections=48), {"radius": r, "height": h}


def truncated_cone(rng):
    r0, r1, h = _u(rng, 0.025, 0.04), _u(rng, 0.012, 0.025), _u(rng, 0.05, 0.13)
    return _revolve([(0, 0), (r0, 0), (r1, h), (0, h)]), {"r_bottom": r0, "r_top": r1, "height": h}


def prism(rng):
    n, r, h = int(rng.integers(3, 9)), _u(rng, 0.02, 0.04), _u(rng, 0.04, 0.14)
    return trimesh.creation.cylinder(radius=r, height=h, sections=n), {"sides": n, "radius": r, "height": h}


def can(rng):
    r, h, lip = _u(rng, 0.026, 0.036), _u(rng, 0.07, 0.13), 0.004
    prof = [(0, 0), (r - lip, 0), (r, lip), (r, h - lip), (r - lip, h), (0, h)]
    return _revolve(prof), {"radius": r, "height": h}


def cup(rng):
    r, h, t = _u(rng, 0.028, 0.04), _u(rng, 0.06, 0.12), _u(rng, 0.003, 0.006)
    taper = _u(rng, 0.0, 0.01)
    prof = [(0, 0), (r - taper, 0), (r, h), (r - t, h), (r - taper - t, t), (0, t)]
    return _revolve(prof), {"radius": r, "height": h, "wall": t}


def mug(rng):
    m, p = cup(rng)
    r, h = p["radius"], p["height"]
    ring = _u(rng, 0.018, 0.03)
    handle = trimesh.creation.torus(major_radius=ring, minor_radius=_u(rng, 0.004, 0.007), major_sections=32,
                                    minor_sections=12)
    handle.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    handle.apply_translation([r + ring * 0.55, 0, h * 0.55])
    return _union([m, handle]), {**p, "handle": ring}


def bottle(rng):
    r, h = _u(rng, 0.025, 0.038), _u(rng, 0.14, 0.24)
    neck_r, body = _u(rng, 0.01, 0.016), _u(rng, 0.55, 0.7) * h
    shoulder = body + _u(rng, 0.12, 0.2) * h
    prof = [(0, 0), (r, 0), (r, body), (neck_r, shoulder), (neck_r, h), (0, h)]
    return _revolve(prof), {"radius": r, "height": h, "neck_radius": neck_r}


def bowl(rng):
    r, h, t = _u(rng, 0.05, 0.08), _u(rng, 0.035, 0.06), _u(rng, 0.003, 0.006)
    foot = _u(rng, 0.4, 0.6) * r
    prof = [(0, 0), (foot, 0), (r, h), (r - t, h), (foot - t, t), (0, t)]
    return _revolve(prof), {"radius": r, "height": h, "wall": t}


def vase(rng):
    r, h = _u(rng, 0.03, 0.045), _u(rng, 0.12, 0.22)
    waist, t = _u(rng, 0.5, 0.75) * r, 0.004
    prof = [(0, 0), (r * 0.8, 0), (r, 0.35 * h), (waist, 0.75 * h), (r * 0.8, h), (r * 0.8 - t, h),
            (waist - t, 0.75 * h), (r - t, 0.35 * h), (r * 0.8 - t, t), (0, t)]
    return _revolve(prof), {"radius": r, "height": h}


def l_shape(rng):
    a, b, w, t = _u(rng, 0.06, 0.12), _u(rng, 0.04, 0.09), _u(rng, 0.02, 0.04), _u(rng, 0.015, 0.03)
    p1 = trimesh.creation.box([a, w, t])
    p2 = trimesh.creation.box([t, w, b])
    p2.apply_translation([a / 2 - t / 2, 0, b / 2 - t / 2])
    return _union([p1, p2]), {"a": a, "b": b, "width": w, "thickness": t}


def t_shape(rng):
    a, b, w, t = _u(rng, 0.08, 0.14), _u(rng, 0.05, 0.1), _u(rng, 0.02, 0.035), _u(rng, 0.015, 0.03)
    top = trimesh.creation.box([a, w, t])
    top.apply_translation([0, 0, b / 2])
    stem = trimesh.creation.box([t, w, b])
    return _union([top, stem]), {"a": a, "b": b, "width": w, "thickness": t}


def handle(rng):
    """A bar with two posts, like a drawer handle."""
    L, r, post = _u(rng, 0.1, 0.18), _u(rng, 0.007, 0.014), _u(rng, 0.025, 0.04)
    grip = trimesh.creation.cylinder(radius=r, height=L, sections=24)
    grip.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    grip.apply_translation([0, 0, post])
    posts = [trimesh.creation.box([2 * r, 2 * r, post]) for _ in range(2)]
    for s, p in zip((-1, 1), posts):
        p.apply_translation([s * (L / 2 - r), 0, post / 2])
    return _union([grip, *posts]), {"length": L, "radius": r, "post": post}


def convex_blob(rng):
    pts = rng.normal(size=(int(rng.integers(8, 20)), 3)) * np.array([_u(rng, 0.012, 0.022), _u(rng, 0.015, 0.035),
                                                                     _u(rng, 0.012, 0.03)])
    return trimesh.convex.convex_hull(pts), {"points": len(pts)}


def composite(rng):
    parts = []
    for _ in range(int(rng.integers(2, 4))):
        m, _ = convex_blob(rng)
        m.apply_translation(rng.normal(0, 0.01, 3))
        parts.append(m)
    return _union(parts), {"parts": len(parts)}


MAX_EXTENT = 0.2  # m, the primitive families
HOUSEHOLD_MAX_EXTENT = 0.36  # m: hammers, spatulas and bottles as long as the catalogue's

PRIMITIVES: dict[str, Callable] = {f.__name__: f for f in (
    box, cube, flat_box, bar, cylinder, thin_cylinder, sphere, ellipsoid, capsule, cone, truncated_cone, prism,
    can, cup, mug, bottle, bowl, vase, l_shape, t_shape, handle, convex_blob, composite)}
FAMILIES: dict[str, Callable] = {**PRIMITIVES, **household.FAMILIES}
HOUSEHOLD = tuple(household.FAMILIES)


RANDOM_URDF = "random_urdf"  # pybullet_data's 1000 random_urdfs meshes (zlib licence, as Bullet)


def _random_urdf(rng: np.random.Generator, index: int):
    import pybullet_data

    k = index % 1000
    path = f"{pybullet_data.getDataPath()}/random_urdfs/{k:03d}/{k:03d}.obj"
    mesh = trimesh.load(path, force="mesh")
    size = _u(rng, 0.06, 0.14)
    mesh.apply_scale(size / mesh.extents.max())
    if not mesh.is_watertight:
        mesh = mesh.convex_hull  # the blobs are nearly convex; a hull is a safe solid
    return mesh, {"source": f"pybullet_data/random_urdfs/{k:03d}", "size": size}


def make_object(family: str, rng: np.random.Generator, index: int = 0) -> ProceduralObject:
    """One random member of ``family`` (its category), standing on its base; the family
    ``random_urdf`` takes pybullet_data's random_urdfs mesh number ``index % 1000``."""
    if family != RANDOM_URDF and family not in FAMILIES:
        raise UnknownNameError("object family", family, list(FAMILIES) + [RANDOM_URDF])
    name = f"{family}_{index:04d}"
    if family in household.FAMILIES:
        shape = household.FAMILIES[family](rng)
        scale = min(1.0, HOUSEHOLD_MAX_EXTENT / shape.mesh.extents.max())  # within reach of a hand
        T = np.diag([scale, scale, scale, 1.0])
        lo, hi = shape.mesh.bounds * scale
        T[:3, 3] = [-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]]  # on its base
        shape.apply_transform(T)
        params = shape.params | ({"rescaled_to": HOUSEHOLD_MAX_EXTENT} if scale < 1.0 else {})
        # the mass from its own stream, so the shape's and the candidates' draws stay as they are
        mass = float(np.random.default_rng([index, 7]).uniform(*household.MASSES[family]))
        return ProceduralObject(name, family, shape.mesh, params, parts=shape.parts, mass=mass)
    mesh, params = _random_urdf(rng, index) if family == RANDOM_URDF else FAMILIES[family](rng)
    if mesh.extents.max() > MAX_EXTENT:  # keep every object within a hand's span
        mesh.apply_scale(MAX_EXTENT / mesh.extents.max())
        params = {**params, "rescaled_to": MAX_EXTENT}
    return ProceduralObject(name, family, on_base(mesh), params)
