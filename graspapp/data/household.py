"""Household object families for the data engine: shapes and sizes of the objects people
pick, drawn from published catalogue facts (dimensions and masses of the YCB Object and
Model Set, Calli et al. 2015, and common retail packaging), never from their meshes.

Each family draws its proportions from ranges that span the catalogue's items of that kind
(the ranges, with the items they come from, are beside each family), and a mass range from
the same items' published masses (``MASSES``, kg), so a grasp is labelled against an object
as heavy as the real kind. All sizes in metres; each mesh stands on its base, +z up, like
``graspapp.data.objects``.

Every family also returns its exact convex decomposition, ``parts``: the boxes, cylinders
and frusta it is built of, and thin-walled solids of revolution (cups, bowls, plates) cut
into 24 sectors, so physics needs no V-HACD (which took 130-300 s on a 4 mm plate and
smeared thin walls).

Example::

    shape = FAMILIES["hammer"](np.random.default_rng(0))
    shape.mesh, shape.parts, shape.params
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import trimesh
from trimesh.transformations import rotation_matrix

_X, _Y, _Z = [1, 0, 0], [0, 1, 0], [0, 0, 1]


SECTORS = 24  # angular pieces of a thin-walled solid of revolution


@dataclass
class Shape:
    """``mesh``: the surface; ``parts``: convex pieces whose union is the solid; ``params``."""

    mesh: trimesh.Trimesh
    parts: list[trimesh.Trimesh]
    params: dict

    def apply_transform(self, T: np.ndarray) -> "Shape":
        for m in (self.mesh, *self.parts):
            m.apply_transform(T)
        return self


def _u(rng, lo, hi):
    return float(rng.uniform(lo, hi))


def _convex(parts, params) -> Shape:
    """A shape made of convex parts: the surface is their union's triangles."""
    return Shape(trimesh.util.concatenate([p.copy() for p in parts]), list(parts), params)


def _box(size, at=(0, 0, 0), rot=None):
    m = trimesh.creation.box(size)
    if rot is not None:
        m.apply_transform(rot)
    m.apply_translation(at)
    return m


def _cyl(r, h, at=(0, 0, 0), axis=None, sections=32):
    """A cylinder along z (or along ``axis``: 'x' / 'y'), centred at ``at``."""
    m = trimesh.creation.cylinder(radius=r, height=h, sections=sections)
    if axis == "x":
        m.apply_transform(rotation_matrix(np.pi / 2, _Y))
    elif axis == "y":
        m.apply_transform(rotation_matrix(np.pi / 2, _X))
    m.apply_translation(at)
    return m


def _revolve(profile, sections=48):
    return trimesh.creation.revolve(np.asarray(profile, dtype=float), sections=sections)


def _solid_of_revolution(profile, params, sections=48) -> Shape:
    """A solid of revolution of a (radius, height) profile from the axis at the bottom, up
    the outside, to the axis at the top, heights never decreasing: one convex frustum per
    profile segment."""
    parts = []
    for (r0, z0), (r1, z1) in zip(profile[:-1], profile[1:]):
        if z1 - z0 > 1e-6:  # flat steps are covered by the pieces above and below them
            quad = [(0, z0), (r0, z0), (r1, z1), (0, z1)]
            parts.append(_revolve([q for k, q in enumerate(quad) if q != quad[k - 1]], sections))
    return Shape(_revolve(profile, sections), parts, params)


def _sector(band, a, b):
    """The convex hull of a 2D (radius, height) quad swept from angle a to b."""
    pts = [(r * np.cos(t), r * np.sin(t), z) for t in (a, (a + b) / 2, b) for r, z in band]
    return trimesh.convex.convex_hull(np.array(pts))


def _shell_of_revolution(outer, inner, params, sections=48) -> Shape:
    """A thin-walled solid of revolution (cup, bowl, plate): a base disc from the axis to
    ``outer[0]`` / ``inner[0]``, then a wall between the ``outer`` and ``inner`` polylines
    (matched point for point), cut into ``SECTORS`` convex sectors."""
    (ro, zo), (ri, zi) = outer[0], inner[0]
    parts = [_revolve([(0, zo), (ro, zo), (ri, zi), (0, zi)], sections)]
    edges = np.linspace(0, 2 * np.pi, SECTORS + 1)
    for k in range(len(outer) - 1):
        band = [outer[k], outer[k + 1], inner[k + 1], inner[k]]
        parts += [_sector(band, a, b) for a, b in zip(edges[:-1], edges[1:])]
    profile = [(0, zo), *outer, *inner[::-1], (0, zi)]
    return Shape(_revolve(profile, sections), parts, params)


def _ring(R, r, pieces=12):
    """A torus (ring R, tube r) in the xy plane, as ``pieces`` convex chunks."""
    surface = trimesh.creation.torus(major_radius=R, minor_radius=r, major_sections=32, minor_sections=12)
    tube = [(r * np.cos(u), r * np.sin(u)) for u in np.linspace(0, 2 * np.pi, 12, endpoint=False)]
    edges = np.linspace(0, 2 * np.pi, pieces + 1)
    parts = []
    for a, b in zip(edges[:-1], edges[1:]):
        pts = [((R + dr) * np.cos(t), (R + dr) * np.sin(t), dz) for t in (a, b) for dr, dz in tube]
        parts.append(trimesh.convex.convex_hull(np.array(pts)))
    return surface, parts


def _rounded_prism(a, b, r, h):
    """A rounded rectangle a x b (corner radius r) extruded by h: the hull of four posts."""
    r = min(r, a / 2 - 1e-3, b / 2 - 1e-3)
    posts = [_cyl(r, h, (sx * (a / 2 - r), sy * (b / 2 - r), 0)) for sx in (-1, 1) for sy in (-1, 1)]
    return trimesh.convex.convex_hull(np.vstack([p.vertices for p in posts]))


# -- boxes ----------------------------------------------------------------------------
def _cuboid(s, params=None) -> Shape:
    return _convex([trimesh.creation.box(s)], params or {"size": s})


def package_box(rng):
    """Cereal, cracker, sugar and detergent boxes: thin side 3.5-9 cm, wide side 8-18 cm,
    tall 14-25 cm (YCB cracker box 6 x 16 x 21 cm, sugar box 3.8 x 8.9 x 17.5 cm): larger
    than a hand's opening on two sides."""
    return _cuboid([_u(rng, 0.035, 0.09), _u(rng, 0.08, 0.18), _u(rng, 0.14, 0.25)])


def small_box(rng):
    """Gelatin, pudding, tea and medicine boxes, dice and blocks: 2-4 x 5-11 x 5-9 cm (YCB
    gelatin box 2.8 x 8.5 x 7.3 cm, pudding box 3.5 x 11 x 8.9 cm, dice 1.6 cm)."""
    if rng.uniform() < 0.2:
        a = _u(rng, 0.02, 0.035)
        return _cuboid([a, a, a])
    return _cuboid([_u(rng, 0.02, 0.04), _u(rng, 0.05, 0.11), _u(rng, 0.05, 0.09)])


def block(rng):
    """Wood blocks and foam bricks: 5-9 x 5-9 x 5-20 cm (YCB wood block 8.5 x 8.5 x 20 cm,
    foam brick 5 x 7.5 x 5 cm)."""
    return _cuboid([_u(rng, 0.05, 0.09), _u(rng, 0.05, 0.09), _u(rng, 0.05, 0.2)])


def slab(rng):
    """Books, phones, sponges, cutting boards, DVD cases: 1-3.5 cm thick, 7-25 cm sides
    (YCB sponge 7.2 x 11.4 x 1.4 cm)."""
    return _cuboid([_u(rng, 0.07, 0.25), _u(rng, 0.07, 0.2), _u(rng, 0.01, 0.035)])


# -- cans, bottles, jars, cups --------------------------------------------------------
def food_can(rng):
    """Food and drink cans, 4-11 cm across, 3-16 cm tall (YCB tuna can 8.5 x 3.3 cm, soup can
    6.6 x 10.1 cm, coffee can 10.2 x 13.9 cm, drink can 6.6 x 12.2 cm)."""
    r, h, lip = _u(rng, 0.02, 0.055), _u(rng, 0.03, 0.16), 0.003
    prof = [(0, 0), (r - lip, 0), (r, lip), (r, h - lip), (r - lip, h), (0, h)]
    return _solid_of_revolution(prof, {"radius": r, "height": h})


def rect_can(rng):
    """Rounded-rectangle cans and tins (YCB potted meat can 5 x 9.7 x 8.2 cm, sardine and
    mint tins): 2-6 x 6-12 cm, 2-10 cm tall."""
    a, b, h = _u(rng, 0.02, 0.06), _u(rng, 0.06, 0.12), _u(rng, 0.02, 0.1)
    return _convex([_rounded_prism(a, b, _u(rng, 0.004, 0.015), h)], {"size": [a, b, h]})


def capped_bottle(rng):
    """Bottles 4-11 cm across with a shoulder, a neck and a cap (YCB mustard 5 x 8.5 x 17.5
    cm, bleach cleanser 6.5 x 9.8 x 25 cm, Windex 8 x 10.5 x 27 cm), round or oval."""
    r, h = _u(rng, 0.02, 0.055), _u(rng, 0.12, 0.27)
    neck_r = _u(rng, 0.009, min(0.02, 0.6 * r))
    body = _u(rng, 0.55, 0.75) * h
    shoulder = body + _u(rng, 0.06, 0.15) * h
    cap_r, cap_h = neck_r + _u(rng, 0.001, 0.005), _u(rng, 0.015, 0.03)
    neck_top = h - cap_h
    prof = [(0, 0), (r, 0), (r, body), (neck_r, shoulder), (neck_r, neck_top), (cap_r, neck_top), (cap_r, h), (0, h)]
    oval = _u(rng, 0.55, 1.0) if rng.uniform() < 0.5 else 1.0
    shape = _solid_of_revolution(prof, {"radius": r, "height": h, "neck_radius": neck_r, "oval": oval})
    return shape.apply_transform(np.diag([1.0, oval, 1.0, 1.0]))


def jar(rng):
    """Jars and tubs with a lid (jam jar 6.5 x 9 cm, peanut butter 9 x 12 cm, yoghurt tub)."""
    r, h = _u(rng, 0.03, 0.055), _u(rng, 0.05, 0.14)
    lid_r, lid_h = r + _u(rng, 0.0, 0.004), _u(rng, 0.01, 0.025)
    prof = [(0, 0), (r, 0), (r, h - lid_h), (lid_r, h - lid_h), (lid_r, h), (0, h)]
    return _solid_of_revolution(prof, {"radius": r, "height": h})


def _with_handle(cup: Shape, parts: list, surfaces: list) -> Shape:
    return Shape(trimesh.util.concatenate([cup.mesh, *surfaces]), cup.parts + parts, cup.params)


def jug(rng):
    """Pitchers, jugs and watering cans with a handle (YCB pitcher base 10.8 x 23.5 cm): a
    thin-walled body 4-6.5 cm in radius, a handle loop on the side."""
    r, h, t = _u(rng, 0.04, 0.065), _u(rng, 0.12, 0.24), 0.004
    top_r = r * _u(rng, 0.7, 1.0)
    body = _shell_of_revolution([(r, 0), (r, 0.6 * h), (top_r, h)], [(r - t, t), (r - t, 0.6 * h), (top_r - t, h)],
                                {"radius": r, "height": h})
    bar_r, reach = _u(rng, 0.007, 0.012), _u(rng, 0.03, 0.05)
    z0, z1 = _u(rng, 0.15, 0.35) * h, _u(rng, 0.7, 0.9) * h
    handle = [_cyl(bar_r, z1 - z0 + 2 * bar_r, (r + reach, 0, (z0 + z1) / 2))]
    handle += [_cyl(bar_r, reach + 0.01, (r + reach / 2, 0, z), axis="x") for z in (z0, z1)]
    body.params["handle_reach"] = reach
    return _with_handle(body, handle, [m.copy() for m in handle])


def mug_handled(rng):
    """Mugs and cups with handles (YCB mug 8 cm across, 8.2 cm tall; travel mugs to 9 cm):
    radius 3.5-4.5 cm, a ring handle."""
    r, h, t = _u(rng, 0.035, 0.045), _u(rng, 0.07, 0.12), _u(rng, 0.003, 0.006)
    cup = _shell_of_revolution([(r, 0), (r, h)], [(r - t, t), (r - t, h)], {"radius": r, "height": h})
    ring = _u(rng, 0.02, 0.032)
    surface, parts = _ring(ring, _u(rng, 0.005, 0.008))
    T = np.diag([1.0, 1.0, _u(rng, 1.0, 1.5), 1.0]) @ rotation_matrix(np.pi / 2, _X)
    T[:3, 3] = [r + ring * 0.5, 0, h * 0.5]
    for m in (surface, *parts):
        m.apply_transform(T)
    cup.params["handle"] = ring
    return _with_handle(cup, parts, [surface])


def wide_bowl(rng):
    """Bowls (YCB bowl 15.9 x 5.3 cm, cereal bowls 12-17 cm): radius 5.5-9 cm."""
    r, h, t = _u(rng, 0.055, 0.09), _u(rng, 0.035, 0.075), _u(rng, 0.003, 0.007)
    foot = _u(rng, 0.35, 0.6) * r
    return _shell_of_revolution([(foot, 0), (r, h)], [(foot - t, t), (r - t, h)], {"radius": r, "height": h, "wall": t})


def plate(rng):
    """Plates and lids (YCB plate 25.8 x 2.4 cm, skillet lid): a disc 7-13 cm in radius with
    a raised rim."""
    r, h, t = _u(rng, 0.07, 0.13), _u(rng, 0.012, 0.03), 0.004
    well = _u(rng, 0.5, 0.75) * r
    return _shell_of_revolution([(well, 0), (r, h)], [(well, t), (r - t, h)], {"radius": r, "height": h})


# -- tools ----------------------------------------------------------------------------
def hammer(rng):
    """Hammers and mallets (YCB hammer 33 cm, claw hammers 28-34 cm): a handle 1-1.8 cm in
    radius, 20-33 cm long, a head 2.2-3.5 cm thick and 8-14 cm long across its end."""
    L, hr = _u(rng, 0.2, 0.33), _u(rng, 0.01, 0.018)
    hl, hw = _u(rng, 0.08, 0.14), _u(rng, 0.022, 0.035)
    head = (_box([hw, hl, hw], at=(L / 2, 0, 0)) if rng.uniform() < 0.7 else
            _cyl(hw / 2 + 0.005, hl, (L / 2, 0, 0), axis="y"))
    return _convex([_cyl(hr, L, axis="x"), head], {"length": L, "handle_radius": hr, "head_length": hl})


def wrench(rng):
    """Spanners and adjustable wrenches (YCB adjustable wrench 20.5 x 5.5 x 0.5 cm): a flat bar
    0.5-1 cm thick, 1.5-2.5 cm wide, 12-25 cm long, an open jaw at one or both ends."""
    L, w, t = _u(rng, 0.12, 0.25), _u(rng, 0.015, 0.025), _u(rng, 0.005, 0.01)
    parts = [_box([L, w, t])]
    jaw, prong = _u(rng, 0.012, 0.025), _u(rng, 0.008, 0.014)
    ends = (1,) if rng.uniform() < 0.5 else (-1, 1)
    for s in ends:
        x = s * (L / 2 + prong / 2)
        parts.append(_box([prong * 2, jaw + 2 * prong, t], at=(x, 0, 0)))  # the jaw's bridge
        parts += [_box([jaw, prong, t], at=(x + s * (prong + jaw / 2), side * (jaw + prong) / 2, 0)) for side in (-1, 1)]
    return _convex(parts, {"length": L, "width": w, "thickness": t, "ends": len(ends)})


def screwdriver(rng):
    """Screwdrivers and markers (YCB screwdrivers 3.1 x 21.5 cm, large marker 1.8 x 12.1 cm):
    a handle 0.8-1.8 cm in radius and 8-13 cm long, a shaft 2-4 mm in radius, or none."""
    hr, hl = _u(rng, 0.008, 0.018), _u(rng, 0.08, 0.13)
    sl = _u(rng, 0.0, 0.14) if rng.uniform() < 0.7 else 0.0
    parts = [_cyl(hr, hl, axis="x", sections=6 if rng.uniform() < 0.3 else 32)]
    if sl > 0.01:
        parts.append(_cyl(_u(rng, 0.002, 0.004), sl, (hl / 2 + sl / 2, 0, 0), axis="x", sections=12))
    return _convex(parts, {"handle_radius": hr, "handle_length": hl, "shaft": sl})


def spatula(rng):
    """Spatulas, ladles, spoons, brushes (YCB spatula 35 x 8.3 cm, spoon 19.5 cm): a handle
    0.5-1.2 cm in radius, 12-25 cm long, a flat head 4-9 cm wide at its end."""
    L, hr = _u(rng, 0.12, 0.25), _u(rng, 0.005, 0.012)
    hl, hw, ht = _u(rng, 0.05, 0.1), _u(rng, 0.04, 0.09), _u(rng, 0.003, 0.01)
    return _convex([_cyl(hr, L, axis="x"), _box([hl, hw, ht], at=(L / 2 + hl / 2 - 0.005, 0, 0))],
                   {"length": L, "handle_radius": hr, "head": [hl, hw]})


def power_drill(rng):
    """Power drills and glue guns (YCB power drill 18.4 x 18.7 x 5.7 cm): a body 4.5-7 cm
    across and 14-20 cm long, a pistol grip 3-4.5 cm thick below it, a battery base."""
    bl, br = _u(rng, 0.14, 0.2), _u(rng, 0.022, 0.035)
    gh, gt, gw = _u(rng, 0.08, 0.12), _u(rng, 0.03, 0.045), _u(rng, 0.04, 0.055)
    tilt = rotation_matrix(_u(rng, -0.3, 0.0), _Y)
    parts = [_cyl(br, bl, (0, 0, gh + br), axis="x"), _box([gt, gw, gh + br], at=(-bl * 0.2, 0, (gh + br) / 2), rot=tilt)]
    if rng.uniform() < 0.7:
        parts.append(_box([_u(rng, 0.07, 0.11), _u(rng, 0.06, 0.09), _u(rng, 0.03, 0.05)], at=(-bl * 0.2, 0, 0)))
    return _convex(parts, {"body_length": bl, "body_radius": br, "grip_height": gh})


def clamp(rng):
    """Spring clamps (YCB clamps 9-16.5 x 11.5-21.3 x 2.7-3.7 cm): two handles 1.5-3 cm wide in
    a V, joined at the hinge, with jaws beyond it."""
    L, w, t = _u(rng, 0.08, 0.18), _u(rng, 0.015, 0.03), _u(rng, 0.012, 0.03)
    a, jaw = _u(rng, 0.12, 0.3), _u(rng, 0.03, 0.06)
    parts = [_cyl(_u(rng, 0.008, 0.014), w + 0.01, axis="y")]
    for s in (-1, 1):
        R = rotation_matrix(s * a, _Y)
        parts.append(_box([L, w, t], at=(R[:3, :3] @ [-L / 2, 0, 0]), rot=R))
        parts.append(_box([jaw, w, t * 0.8], at=(R[:3, :3] @ [jaw / 2, 0, -s * t * 0.3]), rot=R))
    return _convex(parts, {"length": L, "width": w, "angle": a})


def scissors(rng):
    """Scissors (YCB scissors 8.7 x 20 x 1.4 cm): two blades and two finger loops, flat."""
    bl, t, R = _u(rng, 0.06, 0.11), _u(rng, 0.005, 0.012), _u(rng, 0.012, 0.02)
    w = _u(rng, 0.008, 0.015)
    parts = [_box([bl + 0.01, w, t], at=(bl / 2 - 0.005, s * 0.004, 0)) for s in (-1, 1)]
    surfaces = [p.copy() for p in parts]
    for s in (-1, 1):  # the loops overlap the blades' ends: one rigid piece
        surface, pieces = _ring(R, t / 2, pieces=10)
        for m in (surface, *pieces):
            m.apply_translation([-R, s * R * 0.8, 0])
        parts += pieces
        surfaces.append(surface)
    return Shape(trimesh.util.concatenate(surfaces), parts, {"blade": bl, "thickness": t})


# -- fruit, balls, toys ---------------------------------------------------------------
def _lumpy(radii, rng, amp=0.08) -> trimesh.Trimesh:
    """A convex ellipsoid-like blob with low-frequency radial bumps, scaled to ``radii``."""
    m = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    v = m.vertices
    k = rng.normal(size=(2, 3))
    bump = 1 + amp * np.tanh(np.sin(v @ k[0] * 2.0) + 0.5 * np.sin(v @ k[1] * 3.0))
    return trimesh.convex.convex_hull(v * bump[:, None] * np.asarray(radii))


def fruit(rng):
    """Apples, oranges, peaches, lemons, plums, potatoes (YCB apple 7.5 cm, orange 7.3 cm,
    peach 5.9 cm, lemon 5.4 x 6.8 cm, plum 5.2 cm): lumpy ellipsoids 2.4-4 cm in radius."""
    r = _u(rng, 0.024, 0.04)
    radii = [r * _u(rng, 0.85, 1.15), r * _u(rng, 0.85, 1.15), r * _u(rng, 0.8, 1.3)]
    return _convex([_lumpy(radii, rng)], {"radii": radii})


def pear_like(rng):
    """Pears, gourds, bulbs (YCB pear 6.6 x 10 cm): a wide bottom, a narrower top."""
    r0, h = _u(rng, 0.028, 0.04), _u(rng, 0.08, 0.12)
    r1 = r0 * _u(rng, 0.45, 0.7)
    prof = [(0, 0), (r0 * 0.7, 0.005), (r0, 0.3 * h), (r0 * 0.85, 0.55 * h), (r1, 0.8 * h), (r1 * 0.5, h), (0, h)]
    return _solid_of_revolution(prof, {"r_bottom": r0, "r_top": r1, "height": h}, sections=32)


def banana(rng):
    """Bananas, cucumbers, carrots (YCB banana 3.6 x 19 cm): a curved tube 1.3-2.2 cm in radius,
    14-22 cm long, as a chain of convex links."""
    L, r, bend = _u(rng, 0.14, 0.22), _u(rng, 0.013, 0.022), _u(rng, 0.0, 0.9)
    s = np.linspace(-0.5, 0.5, 12)
    balls = [trimesh.creation.icosphere(subdivisions=2, radius=r * (1 - 0.5 * abs(2 * si) ** 3)) for si in s]
    for b, si in zip(balls, s):
        b.apply_translation([si * L, 0, bend * L * 0.25 * (1 - (2 * si) ** 2)])
    links = [trimesh.convex.convex_hull(np.vstack([a.vertices, b.vertices])) for a, b in zip(balls, balls[1:])]
    return _convex(links, {"length": L, "radius": r, "bend": bend})


def ball(rng):
    """Balls (YCB golf 4.3 cm, racquetball 5.5, tennis 6.5, baseball 7.5, softball 9.6, mini
    soccer ball 14 cm): radius 2.1-7 cm, log-uniform, some wider than the hand's opening."""
    r = float(np.exp(rng.uniform(np.log(0.021), np.log(0.07))))
    return _convex([trimesh.creation.icosphere(subdivisions=3, radius=r)], {"radius": r})


def toy_figure(rng):
    """Toy figures and plush shapes (duck-, bear-like): a body blob, a head, limbs."""
    body = _lumpy([_u(rng, 0.02, 0.04), _u(rng, 0.02, 0.035), _u(rng, 0.025, 0.045)], rng, amp=0.05)
    hr = _u(rng, 0.012, 0.025)
    head = trimesh.creation.icosphere(subdivisions=2, radius=hr)
    head.apply_translation([_u(rng, -0.01, 0.01), 0, body.bounds[1][2] + hr * 0.6])
    parts = [body, head]
    for _ in range(int(rng.integers(0, 4))):
        limb = trimesh.creation.capsule(height=_u(rng, 0.01, 0.03), radius=_u(rng, 0.006, 0.012), count=[12, 12])
        limb.apply_transform(rotation_matrix(_u(rng, 0, np.pi), rng.normal(size=3)))
        limb.apply_translation(body.vertices[rng.integers(len(body.vertices))] * 0.9)
        parts.append(limb)
    return _convex(parts, {"head_radius": hr, "parts": len(parts)})


FAMILIES: dict[str, Callable[[np.random.Generator], Shape]] = {f.__name__: f for f in (
    package_box, small_box, block, slab, food_can, rect_can, capped_bottle, jar, jug, mug_handled, wide_bowl,
    plate, hammer, wrench, screwdriver, spatula, power_drill, clamp, scissors, fruit, pear_like, banana, ball,
    toy_figure)}

# Mass ranges (kg) from the same catalogue items' published masses (YCB: cracker box 0.41,
# sugar 0.51, gelatin 0.10, pudding 0.19, wood block 0.73, foam brick 0.03, tuna 0.17, soup
# 0.35, coffee can 0.41, potted meat 0.37, mustard 0.60, bleach 1.13, pitcher 0.18, mug
# 0.12, bowl 0.15, plate 0.28, hammer 0.67, wrench 0.25, screwdrivers 0.1, spatula 0.05,
# power drill 0.90, clamps 0.10-0.20, scissors 0.08, apple 0.07, orange 0.05, banana 0.07,
# pear 0.05, tennis ball 0.06, softball 0.19, mini soccer ball 0.12).
MASSES: dict[str, tuple[float, float]] = {
    "package_box": (0.1, 0.6), "small_box": (0.02, 0.2), "block": (0.03, 0.75), "slab": (0.03, 0.5),
    "food_can": (0.05, 0.45), "rect_can": (0.05, 0.4), "capped_bottle": (0.1, 1.0), "jar": (0.1, 0.6),
    "jug": (0.15, 0.5), "mug_handled": (0.1, 0.35), "wide_bowl": (0.1, 0.4), "plate": (0.1, 0.4),
    "hammer": (0.3, 0.7), "wrench": (0.1, 0.3), "screwdriver": (0.03, 0.15), "spatula": (0.03, 0.12),
    "power_drill": (0.5, 1.0), "clamp": (0.05, 0.2), "scissors": (0.04, 0.1), "fruit": (0.04, 0.2),
    "pear_like": (0.05, 0.2), "banana": (0.05, 0.2), "ball": (0.03, 0.2), "toy_figure": (0.02, 0.15),
}
