"""Grasp candidates on a full object mesh, for physics labelling.

- Antipodal (default 80 %): a surface point p with outward normal n; the closing direction
  d is -n tilted by a random angle inside the friction cone; a ray from p along d finds the
  opposite surface point q, which must face back along d within the cone; the grasp centre
  is midway, the approach is a random roll about d, with a random depth offset along it.
- Random (the rest): a uniformly random orientation with the grasp centre near a random
  surface point; mostly negatives (free space or collisions), as ACRONYM keeps them.

Poses are in the graspapp (ACRONYM) convention in the mesh frame, metres.

Example::

    T = sample_candidates(mesh, load_gripper("franka_hand"), 1000, np.random.default_rng(0))
"""

from __future__ import annotations

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from graspapp.robots import GripperSpec

REGIONS = ("top", "body", "bottom")


def _perpendicular(v: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A random unit vector perpendicular to each row of ``v`` (N, 3)."""
    r = rng.normal(size=v.shape)
    r -= np.einsum("ij,ij->i", r, v)[:, None] * v
    return r / np.linalg.norm(r, axis=1, keepdims=True)


def _frames(centre: np.ndarray, x: np.ndarray, a: np.ndarray, gripper: GripperSpec) -> np.ndarray:
    T = np.zeros((len(x), 4, 4))
    T[:, :3, 0], T[:, :3, 2] = x, a
    T[:, :3, 1] = np.cross(a, x)
    T[:, :3, 3] = centre - a * gripper.grasp_depth
    T[:, 3, 3] = 1.0
    return T


def raycast(mesh: trimesh.Trimesh, origins: np.ndarray, dirs: np.ndarray):
    """First hits of rays (open3d's raycasting, no extra dependency): (hit (M,) bool,
    distance (M,), triangle index (M,))."""
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(mesh.vertices.astype(np.float32)),
                        o3d.core.Tensor(mesh.faces.astype(np.uint32)))
    rays = o3d.core.Tensor(np.hstack([origins, dirs]).astype(np.float32))
    ans = scene.cast_rays(rays)
    t = ans["t_hit"].numpy().astype(np.float64)
    tri = ans["primitive_ids"].numpy().astype(np.int64)
    hit = np.isfinite(t)
    return hit, np.where(hit, t, 0.0), np.where(hit, tri, 0)


def antipodal_candidates(mesh: trimesh.Trimesh, gripper: GripperSpec, n: int, rng: np.random.Generator,
                         friction: float = 1.0, max_tries: int = 8) -> np.ndarray:
    cone = np.arctan(friction)
    out = []
    for _ in range(max_tries):
        if sum(len(o) for o in out) >= n:
            break
        m = 2 * n
        p, face = trimesh.sample.sample_surface(mesh, m, seed=int(rng.integers(2**31)))
        normal = mesh.face_normals[face]
        # closing direction: into the object, tilted uniformly within the cone
        tilt = np.arccos(1 - rng.uniform(0, 1, m) * (1 - np.cos(cone)))
        d = -normal * np.cos(tilt)[:, None] + _perpendicular(normal, rng) * np.sin(tilt)[:, None]
        hit, t_hit, tri = raycast(mesh, p + d * 1e-4, d)
        if not hit.any():
            continue
        q, d, p, nq = (p + d * t_hit[:, None])[hit], d[hit], p[hit], mesh.face_normals[tri[hit]]
        width = np.linalg.norm(q - p, axis=1)
        ok = (width < gripper.max_width - 0.002) & (np.einsum("ij,ij->i", nq, d) > np.cos(cone))
        q, d, p = q[ok], d[ok], p[ok]
        a = _perpendicular(d, rng)
        centre = (p + q) / 2 + a * rng.uniform(-0.01, 0.01, len(a))[:, None]
        out.append(_frames(centre, d, a, gripper))
    T = np.concatenate(out) if out else np.zeros((0, 4, 4))
    return T[:n]


def random_candidates(mesh: trimesh.Trimesh, gripper: GripperSpec, n: int, rng: np.random.Generator) -> np.ndarray:
    p, _ = trimesh.sample.sample_surface(mesh, n, seed=int(rng.integers(2**31)))
    R = Rotation.random(n, random_state=int(rng.integers(2**31))).as_matrix()
    centre = p + rng.normal(0, 0.01, (n, 3))
    return _frames(centre, R[:, :, 0], R[:, :, 2], gripper)


def sample_candidates(mesh: trimesh.Trimesh, gripper: GripperSpec, n: int, rng: np.random.Generator,
                      random_fraction: float = 0.2, friction: float = 1.0) -> np.ndarray:
    """(n, 4, 4) candidates: antipodal first, then random (fewer antipodal ones if the
    mesh has few antipodal pairs that fit the gripper; the rest are then random)."""
    n_anti = int(round(n * (1 - random_fraction)))
    anti = antipodal_candidates(mesh, gripper, n_anti, rng, friction)
    return np.concatenate([anti, random_candidates(mesh, gripper, n - len(anti), rng)])


def region_labels(T: np.ndarray, mesh: trimesh.Trimesh) -> np.ndarray:
    """0 top / 1 body / 2 bottom: the gripper root (base origin) above, along or below the
    upright (un-rotated) object's height range."""
    z = T[:, 2, 3]
    lo, hi = mesh.bounds[:, 2]
    return np.where(z > hi, 0, np.where(z < lo, 2, 1)).astype(np.int8)
