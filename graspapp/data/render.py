"""Single-view partial point clouds of dataset objects, with the grasps each view can see.

For each object, ``views`` cameras (a RealSense-D435-like 640 x 480 pinhole) look at the
object's centre from uniformly random directions at 0.3-1.0 m; open3d's ray casting gives
the depth, D435-like noise is added, and the depth is back-projected to points. A grasp is
*visible* in a view when observed points lie between its finger pads (the region it would
close on is seen), as a single-view generator is trained only on those.

Output: ``DIR/views/<h5 stem>.npz`` with, per view k, ``points_k`` (M, 3) in the object
(mesh) frame, ``T_obj_cam`` (V, 4, 4) and ``visible`` (V, N) bool over the file's grasps.

Example::

    render_dataset(Path("data/default"), views=10, seed=0)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from graspapp.data.acronym import read_acronym
from graspapp.geometry.gripper import gripper_regions, points_in_grasp_frames
from graspapp.geometry.se3 import look_at, transform_points
from graspapp.perception.cloud import backproject
from graspapp.robots import load_gripper
from graspapp.sim.camera import depth_noise
from graspapp.types import CameraIntrinsics

INTRINSICS = CameraIntrinsics(615.0, 615.0, 320.0, 240.0, 640, 480)
MAX_POINTS = 4096  # per view, uniformly subsampled


def render_views(mesh: trimesh.Trimesh, views: int, rng: np.random.Generator,
                 K: CameraIntrinsics = INTRINSICS, distance=(0.3, 1.0)):
    """[(T_obj_cam (4, 4), points in the object frame (M, 3))] for random views."""
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(mesh.vertices.astype(np.float32)),
                        o3d.core.Tensor(mesh.faces.astype(np.uint32)))
    centre = mesh.bounding_box.centroid
    out = []
    for _ in range(views):
        d = rng.normal(size=3)
        eye = centre + d / np.linalg.norm(d) * rng.uniform(*distance)
        T = look_at(eye, centre)  # T_obj_cam, OpenCV optical frame
        rays = o3d.t.geometry.RaycastingScene.create_rays_pinhole(
            intrinsic_matrix=o3d.core.Tensor(K.K), extrinsic_matrix=o3d.core.Tensor(np.linalg.inv(T)),
            width_px=K.width, height_px=K.height)
        t_hit = scene.cast_rays(rays)["t_hit"].numpy()
        # pinhole rays have unit z in the camera frame, so t_hit is the z-depth; misses -> 0
        z = depth_noise(np.where(np.isfinite(t_hit), t_hit, 0.0).astype(np.float32), rng)
        pix = np.argwhere(z > 0)
        if len(pix) > MAX_POINTS:
            pix = pix[np.sort(rng.choice(len(pix), MAX_POINTS, replace=False))]
        pts = transform_points(T, backproject(z, pix, K.K)) if len(pix) else np.zeros((0, 3))
        out.append((T, pts))
    return out


def visible_grasps(T_grasps: np.ndarray, points: np.ndarray, gripper, min_points: int = 5) -> np.ndarray:
    """(N,) whether at least ``min_points`` observed points lie between each grasp's pads."""
    if len(points) == 0 or len(T_grasps) == 0:
        return np.zeros(len(T_grasps), bool)
    vis = np.zeros(len(T_grasps), bool)
    for chunk in np.array_split(np.arange(len(T_grasps)), max(1, len(T_grasps) // 64)):
        local = points_in_grasp_frames(T_grasps[chunk], points)
        _, closing = gripper_regions(local, gripper, gripper.max_width)
        z = local[..., 2]
        on_pad = closing & (z > gripper.pad_z[0]) & (z < gripper.pad_z[1])
        vis[chunk] = on_pad.sum(1) >= min_points
    return vis


def render_dataset(folder: Path, views: int = 10, seed: int = 0, progress=None, shard: tuple[int, int] = (0, 1)) -> int:
    """Render every object of a dataset (skipping finished ones); returns files written.
    ``shard`` (k, n): only every n-th object from the k-th, so n processes share the work."""
    files = sorted((folder / "grasps").glob("*.h5"))
    (folder / "views").mkdir(exist_ok=True)
    written = 0
    for k, h5 in enumerate(files):
        out = folder / "views" / f"{h5.stem}.npz"
        if k % shard[1] == shard[0] and not out.exists():
            rec = read_acronym(h5)
            mesh = rec.load_mesh()
            gripper = load_gripper(rec.gripper_type if rec.gripper_type != "panda" else "franka_hand")
            rng = np.random.default_rng([seed, k])
            rendered = render_views(mesh, views, rng)
            arrays = {f"points_{i}": pts.astype(np.float32) for i, (_, pts) in enumerate(rendered)}
            arrays["T_obj_cam"] = np.stack([T for T, _ in rendered])
            arrays["visible"] = np.stack([visible_grasps(rec.transforms, pts, gripper) for _, pts in rendered])
            tmp = out.with_suffix(".tmp.npz")
            np.savez_compressed(tmp, **arrays)
            tmp.replace(out)
            written += 1
        if progress:
            progress(k + 1, len(files))
    return written
