"""The small interface the pick sequence is written against.

An adapter (PyBullet, a real arm's SDK, a test fake) subclasses ``Arm``, ``Gripper`` and
``Camera`` and bundles them in a ``RobotHardware`` used as a context manager. Safety lives
here, once: ``Arm.execute`` checks every trajectory and ``Gripper.move`` / ``grasp`` every
command against the ``SafetyLimits`` before anything moves, and an exception or Ctrl-C
while a motion runs calls ``Arm.stop()`` before it propagates. Adapters implement
``_execute``, ``_move``, ``_grasp``, ``stop`` and (where the hardware has one) ``recover``.

Example::

    with PyBulletHardware(cell, SafetyLimits.for_robot(robot, kin)) as hw:
        frame = hw.camera.capture()
        hw.arm.execute(trajectory)
        hw.gripper.grasp(width=0.0, force=40.0)
"""

from __future__ import annotations

import importlib
import time
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from graspapp.errors import ConfigError, GraspAppError
from graspapp.hardware.safety import SafetyLimits
from graspapp.types import JointTrajectory, RGBDFrame


MOTION_STATUSES = ("ok", "collision", "tracking_error", "protective_stop", "reflex", "emergency_stop",
                   "connection_lost")


@dataclass(frozen=True)
class MotionResult:
    """status: "ok"; "collision" (unexpected contact) or "tracking_error" (blocked short of
    the path); on real arms also "protective_stop" (UR), "reflex" (Franka: a libfranka
    error aborted the motion), "emergency_stop", "connection_lost". ``duration`` s."""

    status: str
    duration: float
    detail: str = ""
    tracking: dict | None = None  # how closely the executed joints followed the plan, where the adapter measures it

    def __post_init__(self):
        if self.status not in MOTION_STATUSES:
            raise ValueError(f"motion status '{self.status}' is not one of {MOTION_STATUSES}")

    @property
    def ok(self) -> bool:
        return self.status == "ok"


@dataclass(frozen=True)
class GripperState:
    """width: finger opening in metres; holding: the fingers are on an object (a real
    gripper's grasp signal: stopped before closing fully; the simulator also checks both
    pads touch it)."""

    width: float
    holding: bool


class Arm(ABC):
    joint_names: tuple[str, ...]

    def __init__(self, safety: SafetyLimits):
        self.safety = safety

    @abstractmethod
    def read_joints(self) -> np.ndarray:
        """Current joint positions (D,) in rad, ordered as ``joint_names``."""

    def execute(self, trajectory: JointTrajectory) -> MotionResult:
        """Check ``trajectory`` against the safety limits, then run it to the end. Anything
        raised while it runs (Ctrl-C included) stops the arm first."""
        self.safety.check(trajectory, self.read_joints())
        try:
            return self._execute(trajectory)
        except BaseException:
            self.stop()
            raise

    @abstractmethod
    def _execute(self, trajectory: JointTrajectory) -> MotionResult: ...

    @abstractmethod
    def stop(self) -> None:
        """Stop now and hold position (idempotent; safe to call when not moving)."""

    def settle(self, goal: np.ndarray, within: float = 0.003, timeout: float = 1.0, period: float = 0.01) -> float:
        """Wait (up to ``timeout`` s) until the joints are ``within`` rad of ``goal`` after a
        motion returned (a simulator lags up to 36 mrad; a real arm settles in ms); returns
        the remaining error (rad, max over joints)."""
        t0 = time.monotonic()
        while (err := float(np.abs(self.read_joints() - goal).max())) > within and time.monotonic() - t0 < timeout:
            time.sleep(period)
        return err

    def recover(self) -> None:
        """Clear a reflex or protective stop so motion can resume (where the hardware has one)."""


class Gripper(ABC):
    max_width: float

    def __init__(self, safety: SafetyLimits):
        self.safety = safety

    def move(self, width: float, speed: float = 0.1) -> GripperState:
        """Open or close to ``width`` metres without force control."""
        self.safety.check_gripper(width)
        return self._move(width, speed)

    def grasp(self, width: float = 0.0, force: float = 40.0, speed: float = 0.05) -> GripperState:
        """Close towards ``width`` until squeezing with ``force`` newtons."""
        self.safety.check_gripper(width, force)
        return self._grasp(width, force, speed)

    @abstractmethod
    def _move(self, width: float, speed: float) -> GripperState: ...

    @abstractmethod
    def _grasp(self, width: float, force: float, speed: float) -> GripperState: ...

    @abstractmethod
    def state(self) -> GripperState: ...


class Camera(ABC):
    @abstractmethod
    def capture(self) -> RGBDFrame: ...


class RobotHardware(ABC):
    """One robot cell: arm + gripper + camera, connected for the duration of a ``with``."""

    arm: Arm
    gripper: Gripper
    camera: Camera

    @abstractmethod
    def connect(self) -> None: ...

    @abstractmethod
    def disconnect(self) -> None: ...

    def reconnect(self) -> None:
        """After a lost connection: drop the old sessions, then connect afresh (a state read
        first, as ``connect``)."""
        self.disconnect()
        self.connect()

    def __enter__(self) -> "RobotHardware":
        self.connect()
        return self

    def __exit__(self, *exc) -> None:
        self.disconnect()


def driver(module: str, what: str, package: str, extra: str):
    """Import an optional driver module, or a ConfigError naming the extra to install."""
    try:
        return importlib.import_module(module)
    except ImportError:
        raise ConfigError(f"{what} needs {package}: pip install 'graspapp[{extra}]'") from None


class HardwareError(GraspAppError):
    """The hardware refused a command or could not be reached (connection, recovery)."""


def first_line(e: Exception) -> str:
    """A driver exception's first line (its messages run to many)."""
    return (str(e).strip().splitlines() or [type(e).__name__])[0][:300]


def tracking_error(traj: JointTrajectory, samples: list[tuple[float, np.ndarray]], duration: float) -> dict:
    """How closely the executed joints (timed samples) followed the plan: each sample's
    distance (max over joints, rad) to the nearest planned sample (path deviation, blind to
    timing), its max and RMS, and the executed against the planned duration."""
    if not samples:
        return {}
    q = np.stack([x for _, x in samples])
    d = np.abs(q[:, None, :] - traj.positions[None, :, :]).max(-1).min(1)
    return {"samples": len(q), "max_rad": float(d.max()), "rms_rad": float(np.sqrt((d ** 2).mean())),
            "seconds": round(duration, 3), "planned_seconds": round(traj.duration, 3)}
