"""The small interface the pick sequence is written against.

An adapter (PyBullet, a real arm's SDK, a test fake) subclasses ``Arm``, ``Gripper`` and
``Camera`` and bundles them in a ``RobotHardware`` used as a context manager. ``Arm.execute``
checks every trajectory against the ``SafetyLimits`` before anything moves; adapters only
implement ``_execute``.

Example::

    with PyBulletHardware(cell, SafetyLimits.for_robot(robot, kin)) as hw:
        frame = hw.camera.capture()
        hw.arm.execute(trajectory)
        hw.gripper.grasp(width=0.0, force=40.0)
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from graspapp.hardware.safety import SafetyLimits
from graspapp.types import CameraIntrinsics, JointTrajectory, RGBDFrame


@dataclass(frozen=True)
class MotionResult:
    """status: "ok", "collision" (unexpected contact / protective stop) or "tracking_error"."""

    status: str
    duration: float
    detail: str = ""

    @property
    def ok(self) -> bool:
        return self.status == "ok"


@dataclass(frozen=True)
class GripperState:
    """width: finger opening in metres; holding: the fingers stopped on something before
    closing fully (the usual real-gripper grasp signal)."""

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
        """Check ``trajectory`` against the safety limits, then run it to the end."""
        self.safety.check(trajectory, self.read_joints())
        return self._execute(trajectory)

    @abstractmethod
    def _execute(self, trajectory: JointTrajectory) -> MotionResult: ...


class Gripper(ABC):
    max_width: float

    @abstractmethod
    def move(self, width: float, speed: float = 0.1) -> GripperState:
        """Open or close to ``width`` metres without force control."""

    @abstractmethod
    def grasp(self, width: float = 0.0, force: float = 40.0, speed: float = 0.05) -> GripperState:
        """Close towards ``width`` until squeezing with ``force`` newtons."""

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

    def __enter__(self) -> "RobotHardware":
        self.connect()
        return self

    def __exit__(self, *exc) -> None:
        self.disconnect()
