"""Safety limits, checked in one place before any motion (``Arm.execute`` calls ``check``).

A violation is a bug or misuse, never an expected outcome, so it raises ``SafetyError``.

Example::

    limits = SafetyLimits.for_robot(robot, kin)
    limits.check(trajectory, current_q)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from graspapp.errors import GraspAppError
from graspapp.types import JointTrajectory


class SafetyError(GraspAppError):
    """A commanded motion would leave the configured safe envelope."""


@dataclass(frozen=True)
class SafetyLimits:
    """Joint position (rad), velocity (rad/s) and acceleration (rad/s^2) limits, a start
    tolerance (rad) and a Cartesian workspace box (metres, base frame) for the tool point
    computed by ``tool_position(q) -> (3,)``."""

    lower: np.ndarray
    upper: np.ndarray
    max_velocity: np.ndarray
    max_acceleration: np.ndarray
    workspace_min: np.ndarray
    workspace_max: np.ndarray
    tool_position: Callable[[np.ndarray], np.ndarray]
    start_tolerance: float = 0.02

    @classmethod
    def for_robot(cls, robot, kin, workspace_min=None, workspace_max=None) -> "SafetyLimits":
        reach = robot.max_reach + 0.2
        return cls(lower=kin.lower, upper=kin.upper,
                   max_velocity=robot.velocity_limits * 1.01,
                   max_acceleration=robot.acceleration_limits * 1.01,
                   workspace_min=np.array(workspace_min if workspace_min is not None else [-reach, -reach, -0.005]),
                   workspace_max=np.array(workspace_max if workspace_max is not None else [reach, reach, reach + 0.5]),
                   tool_position=lambda q: kin.fk(q, robot.tool_frame)[:3, 3])

    def check(self, traj: JointTrajectory, q_now: np.ndarray) -> None:
        q = traj.positions
        if np.abs(q[0] - q_now).max() > self.start_tolerance:
            raise SafetyError(f"trajectory starts {np.abs(q[0] - q_now).max():.3f} rad away from the current "
                              f"joints (tolerance {self.start_tolerance}); re-plan from the current state")
        bad = (q < self.lower - 1e-6) | (q > self.upper + 1e-6)
        if bad.any():
            k, j = np.argwhere(bad)[0]
            raise SafetyError(f"joint {j} position {q[k, j]:.4f} rad outside [{self.lower[j]:.4f}, {self.upper[j]:.4f}]")
        for name, arr, lim in (("velocity", traj.velocities, self.max_velocity),
                               ("acceleration", traj.accelerations, self.max_acceleration)):
            over = np.abs(arr) > lim
            if over.any():
                k, j = np.argwhere(over)[0]
                raise SafetyError(f"joint {j} {name} {arr[k, j]:.3f} exceeds the limit {lim[j]:.3f}")
        step = max(1, len(q) // 50)
        for qk in list(q[::step]) + [q[-1]]:
            p = self.tool_position(qk)
            if np.any(p < self.workspace_min) or np.any(p > self.workspace_max):
                raise SafetyError(f"tool point {np.round(p, 3).tolist()} m leaves the workspace box "
                                  f"{self.workspace_min.tolist()}..{self.workspace_max.tolist()}")
