"""Robot and gripper descriptions, loaded from the top-level ``robots/`` folder.

Each robot is ``robots/<name>.toml`` (joints, limits, home, tool and camera frames, camera,
observation geometry, workcell layout) beside its URDF and SRDF; each gripper is
``robots/grippers/<name>.toml``. Set ``GRASPAPP_ROBOTS`` to use another folder.

Example::

    robot = load_robot("fr3")
    robot.gripper.max_width  # 0.08
"""

from __future__ import annotations

import functools
import hashlib
import os
import re
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from graspapp.config import from_dict, read_toml
from graspapp.errors import GraspAppError, UnknownNameError
from graspapp.geometry.gripper import GripperSpec
from graspapp.types import CameraIntrinsics

CACHE_DIR = Path(os.environ.get("GRASPAPP_CACHE", Path.home() / ".cache" / "graspapp"))


def _installed(name: str) -> Path:
    """``robots`` or ``configs``: inside the package when installed from a wheel
    (``graspapp/_robots``), else the repository's top-level folder (a source checkout)."""
    here = Path(__file__).resolve().parent
    packaged = here / f"_{name}"
    return packaged if packaged.is_dir() else here.parent / name


def robots_dir() -> Path:
    """The robot and gripper descriptions; ``GRASPAPP_ROBOTS`` points to another folder."""
    env = os.environ.get("GRASPAPP_ROBOTS")
    return Path(env) if env else _installed("robots")


def configs_dir() -> Path:
    """The shipped pipeline, dataset and training presets (not moved by ``GRASPAPP_ROBOTS``)."""
    return _installed("configs")


@dataclass(frozen=True)
class CameraSpec:
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    near: float
    far: float

    @property
    def intrinsics(self) -> CameraIntrinsics:
        return CameraIntrinsics(self.fx, self.fy, self.cx, self.cy, self.width, self.height)


@dataclass(frozen=True)
class ObservationSpec:
    distance: float
    elevation_deg: float
    azimuth_deg: float


@dataclass(frozen=True)
class KeepOutSpec:
    """A box the arm must never enter (a wall, a fixture, a person's side of the bench)."""

    name: str
    center: tuple[float, float, float]
    size: tuple[float, float, float]


BIN_WALL = 0.01  # m: the bin's wall and floor thickness


@dataclass(frozen=True)
class WorkcellSpec:
    support_xy: tuple[float, float]
    support_size: tuple[float, float, float]
    bin_xy: tuple[float, float]
    bin_size: tuple[float, float, float]
    keep_out: tuple[KeepOutSpec, ...] = ()

    @property
    def support_top(self) -> float:
        return float(self.support_size[2])

    @property
    def support_bounds(self) -> tuple[np.ndarray, np.ndarray, float]:
        """The support's (2,) lower and upper xy corners and its top z (m, robot base frame)."""
        half = np.asarray(self.support_size[:2]) / 2
        return np.asarray(self.support_xy) - half, np.asarray(self.support_xy) + half, self.support_top

    @property
    def support_center(self) -> np.ndarray:
        """The centre of the support's top face (m, robot base frame)."""
        return np.array([*self.support_xy, self.support_top])

    @property
    def bin_inside(self) -> tuple[np.ndarray, np.ndarray, float, float]:
        """The space inside the bin's walls: its (2,) lower and upper xy corners, the floor's
        top z and the walls' top z (m, robot base frame)."""
        bl, bw, bh = self.bin_size
        half = np.array([bl, bw]) / 2 - BIN_WALL
        return np.asarray(self.bin_xy) - half, np.asarray(self.bin_xy) + half, BIN_WALL, float(bh)

    @property
    def place_position(self) -> np.ndarray:
        """Where the gripper's grasp centre releases, pointing down, an object that does not
        fit inside the bin's walls (``PickPlanner.place_poses``): 18 cm above them, over the
        bin's centre."""
        return np.array([*self.bin_xy, self.bin_size[2] + 0.18])


@dataclass(frozen=True)
class Box:
    """A static box of the cell: full extents ``size`` (3,) m, centre pose T_world_box."""

    name: str
    T_world_box: np.ndarray
    size: tuple[float, float, float]


def workcell_boxes(workcell: WorkcellSpec) -> list[Box]:
    """The cell's static boxes in the robot base frame: table (top at z = 0), support, bin."""
    def at(x, y, z):
        T = np.eye(4)
        T[:3, 3] = [x, y, z]
        return T

    sx, sy = workcell.support_xy
    ss = workcell.support_size
    bx, by = workcell.bin_xy
    bl, bw, bh = workcell.bin_size
    t = BIN_WALL
    return [
        Box("table", at(0.45, 0.0, -0.02), (2.2, 2.2, 0.04)),
        Box("support", at(sx, sy, ss[2] / 2), tuple(ss)),
        Box("bin_floor", at(bx, by, t / 2), (bl, bw, t)),
        Box("bin_wall_x0", at(bx - bl / 2 + t / 2, by, bh / 2), (t, bw, bh)),
        Box("bin_wall_x1", at(bx + bl / 2 - t / 2, by, bh / 2), (t, bw, bh)),
        Box("bin_wall_y0", at(bx, by - bw / 2 + t / 2, bh / 2), (bl, t, bh)),
        Box("bin_wall_y1", at(bx, by + bw / 2 - t / 2, bh / 2), (bl, t, bh)),
    ]


@dataclass(frozen=True)
class HandEyeSpec:
    """The calibrated camera mount (``graspapp calibrate hand-eye``): the camera's optical
    frame in ``frame`` (a URDF link of the arm), with the calibration's residuals."""

    frame: str
    T: tuple[tuple[float, ...], ...]
    views: int = 0
    board_spread_mm_rms: float = 0.0
    board_spread_mm_max: float = 0.0
    board_spread_deg_max: float = 0.0

    @property
    def T_frame_cam(self) -> np.ndarray:
        return np.asarray(self.T, dtype=float)


@dataclass(frozen=True)
class _RobotFile:
    name: str
    urdf: str
    srdf: str
    gripper: str
    base_link: str
    tool_frame: str
    camera_frame: str
    arm_joints: tuple[str, ...]
    finger_joints: tuple[str, ...]
    home: tuple[float, ...]
    velocity_limits: tuple[float, ...]
    acceleration_limits: tuple[float, ...]
    jerk_limits: tuple[float, ...]
    velocity_scale: float
    acceleration_scale: float
    jerk_scale: float
    max_reach: float
    camera: CameraSpec
    observation: ObservationSpec
    workcell: WorkcellSpec
    planning_lower: tuple[float, ...] | None = None
    planning_upper: tuple[float, ...] | None = None
    hand_eye: HandEyeSpec | None = None
    level_first: tuple[float, ...] = (0.2,)


@dataclass(frozen=True)
class RobotSpec:
    """A robot of ``robots/``: every joint array is ordered as ``arm_joints``."""

    name: str
    urdf_path: Path
    srdf_path: Path
    gripper: GripperSpec
    base_link: str
    tool_frame: str
    camera_frame: str
    arm_joints: tuple[str, ...]
    finger_joints: tuple[str, ...]
    home: np.ndarray
    velocity_limits: np.ndarray
    acceleration_limits: np.ndarray
    jerk_limits: np.ndarray
    velocity_scale: float
    acceleration_scale: float
    jerk_scale: float
    max_reach: float
    camera: CameraSpec
    observation: ObservationSpec
    workcell: WorkcellSpec
    planning_lower: np.ndarray | None
    planning_upper: np.ndarray | None
    level_first: tuple[float, ...]   # the rank stage's default ranking.level_first for this cell
    hand_eye: HandEyeSpec | None = None

    @property
    def dof(self) -> int:
        return len(self.arm_joints)

    @property
    def keep_out(self) -> list[Box]:
        """The robot file's keep-out zones as boxes (checked by the safety layer)."""
        out = []
        for k in self.workcell.keep_out:
            T = np.eye(4)
            T[:3, 3] = k.center
            out.append(Box(f"keep_out:{k.name}", T, tuple(k.size)))
        return out

    def resolved_urdf(self) -> Path:
        """The URDF with ``package://`` mesh URIs made absolute (PyBullet needs that)."""
        return resolve_package_uris(self.urdf_path)


def list_robots() -> list[str]:
    return sorted(p.stem for p in robots_dir().glob("*.toml"))


def list_grippers() -> list[str]:
    return sorted(p.stem for p in (robots_dir() / "grippers").glob("*.toml"))


@functools.lru_cache(maxsize=None)
def load_gripper(name: str) -> GripperSpec:
    path = robots_dir() / "grippers" / f"{name}.toml"
    if not path.exists():
        raise UnknownNameError("gripper", name, list_grippers())
    return from_dict(GripperSpec, read_toml(path), str(path))


@functools.lru_cache(maxsize=None)
def load_robot(name: str) -> RobotSpec:
    path = robots_dir() / f"{name}.toml"
    if not path.exists():
        raise UnknownNameError("robot", name, list_robots())
    f = from_dict(_RobotFile, read_toml(path), str(path))
    n = len(f.arm_joints)
    arrays = {}
    for key in ("home", "velocity_limits", "acceleration_limits", "jerk_limits", "planning_lower", "planning_upper"):
        v = getattr(f, key)
        if v is not None and len(v) != n:
            raise GraspAppError(f"{path}: {key} has {len(v)} values, expected {n} (one per arm joint)")
        arrays[key] = None if v is None else np.asarray(v, dtype=float)
    return RobotSpec(
        name=f.name, urdf_path=path.parent / f.urdf, srdf_path=path.parent / f.srdf,
        gripper=load_gripper(f.gripper), base_link=f.base_link, tool_frame=f.tool_frame,
        camera_frame=f.camera_frame, arm_joints=f.arm_joints, finger_joints=f.finger_joints,
        velocity_scale=f.velocity_scale, acceleration_scale=f.acceleration_scale,
        jerk_scale=f.jerk_scale, max_reach=f.max_reach, camera=f.camera,
        observation=f.observation, workcell=f.workcell, hand_eye=f.hand_eye, level_first=f.level_first,
        **arrays)


@functools.lru_cache(maxsize=None)
def package_share_dir() -> Path:
    """The ``share`` folder holding example-robot-data (installed by cmeel in site-packages)."""
    for entry in sys.path:
        share = Path(entry) / "cmeel.prefix" / "share"
        if (share / "example-robot-data").is_dir():
            return share
    raise GraspAppError("example-robot-data meshes not found; install it: pip install example-robot-data")


def private_tmp(out: Path) -> Path:
    """A temporary sibling of ``out`` (same suffix) that only this process writes: parallel
    workers fill the same caches, and each publishes its copy by an atomic rename."""
    return out.with_name(f"{out.stem}.{os.getpid()}.tmp{out.suffix}")


def resolve_package_uris(urdf: Path) -> Path:
    """Write (once, cached by content) a copy of ``urdf`` with absolute mesh paths."""
    text = urdf.read_text()
    share = package_share_dir()
    text = re.sub(r"package://", str(share) + "/", text)
    text = re.sub(r'filename="(?!/)([^"]+)"', lambda m: f'filename="{(urdf.parent / m.group(1)).resolve()}"', text)
    digest = hashlib.sha1(text.encode()).hexdigest()[:12]
    out = CACHE_DIR / "urdf" / f"{urdf.stem}-{digest}.urdf"
    if not out.exists():
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = private_tmp(out)
        tmp.write_text(text)
        tmp.replace(out)
    return out
