"""The typed values that flow forward through the pipeline (numpy only).

Each value is a frozen dataclass validated on construction, and every pose or point set
names the frame it is expressed in. Units are metres, radians, seconds, newtons.

Example::

    cloud = PointCloud(points=np.zeros((10, 3)), frame="world")
    grasps = GraspSet(poses=np.tile(np.eye(4), (5, 1, 1)), widths=np.full(5, 0.04),
                      scores=np.ones(5), frame="world", gripper="franka_hand")
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from graspapp.errors import InputError
from graspapp.geometry.se3 import check_pose, is_rigid


def _array(value, name: str, shape: tuple, dtype=np.float64) -> np.ndarray:
    """Validate an array's shape (None = any size) and finiteness."""
    arr = np.asarray(value, dtype=dtype)
    if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape)):
        want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
        raise InputError(f"{name} must have shape {want}, got {arr.shape}")
    if np.issubdtype(arr.dtype, np.floating) and not np.isfinite(arr).all():
        raise InputError(f"{name} contains NaN or infinite values; clean it before passing it on")
    return arr


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics of an OpenCV camera (x right, y down, z forward), pixels."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def __post_init__(self):
        for name in ("fx", "fy", "cx", "cy"):
            v = float(getattr(self, name))
            if not np.isfinite(v) or (name in ("fx", "fy") and v <= 0):
                raise InputError(f"intrinsics {name}={v} is invalid; focal lengths must be positive pixels")
        if int(self.width) <= 0 or int(self.height) <= 0:
            raise InputError(f"intrinsics image size {self.width}x{self.height} is invalid")

    @property
    def K(self) -> np.ndarray:
        """(3, 3) camera matrix."""
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1.0]])

    @classmethod
    def from_fov(cls, width: int, height: int, vertical_fov_deg: float) -> "CameraIntrinsics":
        fy = height / (2.0 * np.tan(np.radians(vertical_fov_deg) / 2.0))
        return cls(fx=fy, fy=fy, cx=width / 2.0, cy=height / 2.0, width=width, height=height)

    def to_dict(self) -> dict:
        return {k: getattr(self, k) for k in ("fx", "fy", "cx", "cy", "width", "height")}

    @classmethod
    def from_dict(cls, d: dict) -> "CameraIntrinsics":
        """Accepts {fx, fy, cx, cy, width, height} or {K: 3x3, width, height}."""
        try:
            if "K" in d:
                K = np.asarray(d["K"], dtype=float).reshape(3, 3)
                return cls(K[0, 0], K[1, 1], K[0, 2], K[1, 2], int(d["width"]), int(d["height"]))
            return cls(float(d["fx"]), float(d["fy"]), float(d["cx"]), float(d["cy"]),
                       int(d["width"]), int(d["height"]))
        except (KeyError, ValueError, TypeError) as e:
            raise InputError(f"intrinsics need fx, fy, cx, cy, width, height (or K, width, height): {e}") from None

    @classmethod
    def load(cls, path: str | Path) -> "CameraIntrinsics":
        try:
            return cls.from_dict(json.loads(Path(path).read_text()))
        except (OSError, json.JSONDecodeError) as e:
            raise InputError(f"cannot read intrinsics JSON '{path}': {e}") from None


@dataclass(frozen=True)
class Observation:
    """One masked RGB-D capture.

    depth: (H, W) float32 metric z-depth in metres (0 = no reading).
    mask: (H, W) bool, True on the object to grasp.
    T_world_cam: (4, 4) camera (OpenCV optical frame) in the world (or robot base) frame.
    rgb: optional (H, W, 3) uint8.
    """

    depth: np.ndarray
    mask: np.ndarray
    intrinsics: CameraIntrinsics
    T_world_cam: np.ndarray = field(default_factory=lambda: np.eye(4))
    rgb: np.ndarray | None = None

    def __post_init__(self):
        depth = np.asarray(self.depth)
        if depth.ndim != 2:
            raise InputError(f"depth must be a (H, W) image, got shape {depth.shape}")
        mask = np.asarray(self.mask)
        if mask.shape != depth.shape:
            raise InputError(f"mask shape {mask.shape} does not match depth shape {depth.shape}; "
                             "use a mask from the same (aligned) camera frame")
        H, W = depth.shape
        if (self.intrinsics.width, self.intrinsics.height) != (W, H):
            raise InputError(f"intrinsics are for {self.intrinsics.width}x{self.intrinsics.height} "
                             f"but the depth image is {W}x{H}")
        if self.rgb is not None and np.asarray(self.rgb).shape[:2] != depth.shape:
            raise InputError(f"rgb shape {np.asarray(self.rgb).shape} does not match depth {depth.shape}")
        object.__setattr__(self, "depth", depth.astype(np.float32))
        object.__setattr__(self, "mask", mask.astype(bool))
        object.__setattr__(self, "T_world_cam", check_pose(self.T_world_cam, "T_world_cam"))

    def save(self, path: str | Path, **extra: np.ndarray) -> None:
        """Write as NPZ (depth, mask, rgb, K, width, height, T_world_cam and any extra arrays)."""
        arrays = dict(depth=self.depth, mask=self.mask, K=self.intrinsics.K,
                      image_size=np.array([self.intrinsics.width, self.intrinsics.height]),
                      T_world_cam=self.T_world_cam, **extra)
        if self.rgb is not None:
            arrays["rgb"] = self.rgb
        np.savez_compressed(path, **arrays)

    @classmethod
    def load(cls, path: str | Path) -> "Observation":
        try:
            d = np.load(path)
            W, H = (int(v) for v in d["image_size"])
            K = d["K"]
            return cls(depth=d["depth"], mask=d["mask"], T_world_cam=d["T_world_cam"],
                       intrinsics=CameraIntrinsics(K[0, 0], K[1, 1], K[0, 2], K[1, 2], W, H),
                       rgb=d["rgb"] if "rgb" in d else None)
        except (OSError, KeyError, ValueError) as e:
            raise InputError(f"cannot read observation NPZ '{path}': {e}") from None


@dataclass(frozen=True)
class RGBDFrame:
    """rgb (H, W, 3) uint8, depth (H, W) float32 metres (0 = no reading), the camera's
    intrinsics and T_world_cam (OpenCV optical frame in the robot base frame). ``labels``
    (H, W) int is a segmentation a simulator can provide; real cameras leave it None."""

    rgb: np.ndarray
    depth: np.ndarray
    intrinsics: CameraIntrinsics
    T_world_cam: np.ndarray
    labels: np.ndarray | None = None


@dataclass(frozen=True)
class PointCloud:
    """points: (N, 3) metres in ``frame``; normals: optional (N, 3) unit vectors;
    viewpoint: optional (3,) metres in ``frame``, the sensor origin of a cloud that is one
    view (the camera frame's origin for a depth image; unknown: None)."""

    points: np.ndarray
    frame: str
    normals: np.ndarray | None = None
    viewpoint: np.ndarray | None = None

    def __post_init__(self):
        object.__setattr__(self, "points", _array(self.points, "points", (None, 3)))
        if self.normals is not None:
            n = _array(self.normals, "normals", (len(self.points), 3))
            object.__setattr__(self, "normals", n)
        if self.viewpoint is not None:
            object.__setattr__(self, "viewpoint", _array(self.viewpoint, "viewpoint", (3,)))

    def __len__(self) -> int:
        return len(self.points)

    @property
    def centroid(self) -> np.ndarray:
        return self.points.mean(axis=0)

    def transformed(self, T_new_old: np.ndarray, frame: str) -> "PointCloud":
        """Express in ``frame``, given T_new_old mapping the current frame into it."""
        R, t = T_new_old[:3, :3], T_new_old[:3, 3]
        normals = None if self.normals is None else self.normals @ R.T
        viewpoint = None if self.viewpoint is None else R @ self.viewpoint + t
        return PointCloud(self.points @ R.T + t, frame, normals, viewpoint)


@dataclass(frozen=True)
class GraspSet:
    """Grasps in the ACRONYM gripper convention (origin at the hand base, +z approach,
    +x closing); see ``graspapp.geometry.gripper``.

    poses: (N, 4, 4) T_frame_grasp; widths: (N,) finger opening in metres; scores: (N,)
    higher is better (a probability where a classifier produced it); gripper: the name of
    the gripper whose base the poses locate (its grasp-centre depth differs per gripper).
    """

    poses: np.ndarray
    widths: np.ndarray
    scores: np.ndarray
    frame: str
    gripper: str = "franka_hand"

    def __post_init__(self):
        poses = _array(self.poses, "poses", (None, 4, 4))
        n = len(poses)
        widths = _array(self.widths, "widths", (n,))
        scores = _array(self.scores, "scores", (n,))
        if n and not is_rigid(poses).all():
            raise InputError(f"{int((~is_rigid(poses)).sum())} of {n} grasp poses are not rigid transforms")
        if (widths < 0).any():
            raise InputError(f"grasp widths must be >= 0 m, got min {widths.min():.4f}")
        object.__setattr__(self, "poses", poses)
        object.__setattr__(self, "widths", widths)
        object.__setattr__(self, "scores", scores)

    def __len__(self) -> int:
        return len(self.poses)

    def select(self, idx) -> "GraspSet":
        idx = np.asarray(idx)
        return replace(self, poses=self.poses[idx], widths=self.widths[idx], scores=self.scores[idx])

    def sorted(self) -> "GraspSet":
        """Highest score first (stable, so ties keep their order)."""
        return self.select(np.argsort(-self.scores, kind="stable"))

    def with_scores(self, scores: np.ndarray) -> "GraspSet":
        return replace(self, scores=scores)

    def transformed(self, T_new_old: np.ndarray, frame: str) -> "GraspSet":
        return replace(self, poses=np.einsum("ij,njk->nik", T_new_old, self.poses), frame=frame)

    @classmethod
    def empty(cls, frame: str, gripper: str = "franka_hand") -> "GraspSet":
        return cls(np.zeros((0, 4, 4)), np.zeros(0), np.zeros(0), frame, gripper)

    def save(self, path: str | Path, **extra: Any) -> None:
        np.savez(path, poses=self.poses, widths=self.widths, scores=self.scores,
                 frame=np.array(self.frame), gripper=np.array(self.gripper), **extra)


@dataclass(frozen=True)
class JointTrajectory:
    """Dense time-parameterised joint trajectory sampled every ``dt`` seconds.

    positions/velocities/accelerations: (M, D) in rad, rad/s, rad/s^2 for ``joint_names``.
    """

    joint_names: tuple[str, ...]
    dt: float
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray

    def __post_init__(self):
        D = len(self.joint_names)
        for name in ("positions", "velocities", "accelerations"):
            object.__setattr__(self, name, _array(getattr(self, name), name, (None, D)))
        if not (len(self.positions) == len(self.velocities) == len(self.accelerations) >= 1):
            raise InputError("trajectory arrays must have the same number (>= 1) of samples")

    @property
    def duration(self) -> float:
        return (len(self.positions) - 1) * self.dt

    def concatenate(self, other: "JointTrajectory") -> "JointTrajectory":
        if other.joint_names != self.joint_names or other.dt != self.dt:
            raise InputError("cannot join trajectories with different joints or sample times")
        return replace(self, positions=np.vstack([self.positions, other.positions[1:]]),
                       velocities=np.vstack([self.velocities, other.velocities[1:]]),
                       accelerations=np.vstack([self.accelerations, other.accelerations[1:]]))


@dataclass(frozen=True)
class StageResult:
    """One pipeline stage: status "ok" or a failure reason; wall-clock seconds; details."""

    name: str
    status: str
    seconds: float
    detail: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == "ok"


@dataclass(frozen=True)
class SceneRecord:
    """What ``graspapp view`` shows of one trial or grasp request, saved beside its results.

    frame: the frame of everything below ("world" = robot base, or "camera").
    cloud: (N, 3) observed object points; grasps: the ranked grasps; chosen: index into
    them (-1: none). planned / executed: (M, D + 1) arm joints (rad) then gripper width
    (m), sampled every ``planned_dt`` / ``executed_dt`` s; ``planned_phase`` (M,) indexes
    ``PHASES``. ``object_track`` (K, 7): the object's centre-of-mass pose (x, y, z, qx,
    qy, qz, qw) at each executed sample. ``object_shapes``: the object's visual shapes, in
    its centre-of-mass frame, as (PyBullet geometry type, dimensions (3,), mesh file,
    T_com_shape (4, 4)); ``T_world_object``: its true centre-of-mass pose before the pick.
    """

    PHASES = ("to pre-grasp", "approach", "lift", "transfer")

    robot: str
    frame: str
    cloud: np.ndarray
    grasps: GraspSet
    chosen: int = -1
    T_world_cam: np.ndarray | None = None
    planned: np.ndarray | None = None
    planned_dt: float = 0.0
    planned_phase: np.ndarray | None = None
    executed: np.ndarray | None = None
    executed_dt: float = 0.0
    object_track: np.ndarray | None = None
    object_name: str = ""
    object_shapes: tuple = ()
    T_world_object: np.ndarray | None = None
    outcome: str = ""

    def __post_init__(self):
        object.__setattr__(self, "cloud", _array(self.cloud, "cloud", (None, 3)))
        if self.grasps.frame != self.frame:
            raise InputError(f"scene grasps are in frame '{self.grasps.frame}', the scene in '{self.frame}'")
        if not -1 <= self.chosen < len(self.grasps):
            raise InputError(f"chosen grasp {self.chosen} is not one of the {len(self.grasps)} grasps")
        for name in ("planned", "executed"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, _array(getattr(self, name), name, (None, None)))
        if self.object_track is not None and (self.executed is None or len(self.object_track) != len(self.executed)):
            raise InputError("object_track needs one pose per executed sample")

    def save(self, path: str | Path) -> None:
        a: dict[str, Any] = dict(robot=np.array(self.robot), frame=np.array(self.frame),
                                 cloud=self.cloud.astype(np.float32), grasp_poses=self.grasps.poses,
                                 grasp_widths=self.grasps.widths, grasp_scores=self.grasps.scores,
                                 gripper=np.array(self.grasps.gripper), chosen=np.array(self.chosen),
                                 object_name=np.array(self.object_name), outcome=np.array(self.outcome),
                                 planned_dt=np.array(self.planned_dt), executed_dt=np.array(self.executed_dt))
        for name in ("T_world_cam", "planned", "planned_phase", "executed", "object_track", "T_world_object"):
            v = getattr(self, name)
            if v is not None:
                a[name] = v.astype(np.float32) if name in ("planned", "executed", "object_track") else v
        if self.object_shapes:
            a["shape_types"] = np.array([s[0] for s in self.object_shapes])
            a["shape_dims"] = np.array([s[1] for s in self.object_shapes], dtype=float)
            a["shape_files"] = np.array([s[2] for s in self.object_shapes])
            a["shape_T"] = np.array([s[3] for s in self.object_shapes])
        np.savez_compressed(path, **a)

    @classmethod
    def load(cls, path: str | Path) -> "SceneRecord":
        try:
            d = np.load(path, allow_pickle=False)
            opt = {k: d[k] for k in ("T_world_cam", "planned", "planned_phase", "executed", "object_track",
                                     "T_world_object") if k in d}
            shapes = tuple(zip(d["shape_types"].tolist(), d["shape_dims"], d["shape_files"].tolist(), d["shape_T"])) \
                if "shape_types" in d else ()
            frame = str(d["frame"])
            return cls(robot=str(d["robot"]), frame=frame, cloud=d["cloud"],
                       grasps=GraspSet(d["grasp_poses"], d["grasp_widths"], d["grasp_scores"], frame, str(d["gripper"])),
                       chosen=int(d["chosen"]), planned_dt=float(d["planned_dt"]), executed_dt=float(d["executed_dt"]),
                       object_name=str(d["object_name"]), object_shapes=shapes, outcome=str(d["outcome"]), **opt)
        except (OSError, KeyError, ValueError) as e:
            raise InputError(f"cannot read scene NPZ '{path}': {e} (write one with graspapp trial --out DIR)") from None
