"""Safety limits, checked in one place before any motion: ``Arm.execute`` calls ``check``
for every trajectory and ``Gripper`` commands go through ``check_gripper``, on every
adapter (PyBullet, FR3, UR10e, test fakes).

What a trajectory must satisfy, each refusal one line naming the value and the limit:
- the arm's joint names, in order, and a finite sample time ``dt > 0``;
- a start within ``start_tolerance`` of the joints as read now;
- position limits at every sample;
- velocities (per sample) and accelerations (over 20 ms) **computed from the positions and
  dt** (what the arm will do), not the ones the trajectory declares, under the limits times
  the speed cap
  (``speed``: 10 % by default on real hardware, 100 % in simulation);
- the whole arm and tool (every collision geometry of the robot model, forearm and hand
  included) clear of the cell's boxes and keep-out zones, and the tool point inside the
  workspace box, **at every sample**.

Gripper commands: width within [0, max width], force within (0, max force].

A violation is a bug, a bad plan or a changed cell, never an expected outcome, so it raises
``SafetyError`` before anything moves.

Example::

    limits = SafetyLimits.for_robot(robot, kin, boxes=cell.boxes, speed=0.1)
    limits.check(trajectory, arm.read_joints())
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from graspapp.errors import GraspAppError
from graspapp.motion.timing import ACCEL_WINDOW  # the window the planner's timing keeps its turns within
from graspapp.types import JointTrajectory

REAL_HARDWARE_SPEED = 0.1  # fraction of the velocity and acceleration limits on a real arm by default


class SafetyError(GraspAppError):
    """A commanded motion would leave the configured safe envelope."""


@dataclass(frozen=True)
class SafetyLimits:
    """Limits for one arm. Positions rad, velocities rad/s, accelerations rad/s^2 (the full
    limits: ``speed`` scales them), metres in the robot base frame. ``collisions(q)``
    returns the colliding (robot geometry, cell obstacle) names at ``q``; ``tool_position(q)``
    the tool point (3,)."""

    joint_names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    max_velocity: np.ndarray
    max_acceleration: np.ndarray
    workspace_min: np.ndarray
    workspace_max: np.ndarray
    tool_position: Callable[[np.ndarray], np.ndarray]
    collisions: Callable[[np.ndarray], list[tuple[str, str]]] | None = None
    speed: float = 1.0
    start_tolerance: float = 0.02
    max_gripper_width: float = np.inf
    max_gripper_force: float = np.inf
    tolerance: float = 1.01  # finite differences of a limit-respecting profile never exceed it

    def __post_init__(self):
        if not 0.0 < self.speed <= 1.0:
            raise SafetyError(f"speed cap {self.speed} must be in (0, 1] (a fraction of the limits)")

    @classmethod
    def for_robot(cls, robot, kin, boxes: Sequence = (), speed: float = 1.0, workspace_min=None,
                  workspace_max=None) -> "SafetyLimits":
        """Limits from a robot description: joint limits, velocity and acceleration limits,
        the gripper's width and force, the cell's ``boxes`` (objects with ``name``,
        ``T_world_box``, ``size``) plus the robot file's keep-out zones as obstacles."""
        from graspapp.motion.collision import CollisionWorld

        world = CollisionWorld(kin, margin=0.0)
        for b in (*boxes, *robot.keep_out):
            world.add_box(b.name, b.T_world_box, b.size)
        reach = robot.max_reach + 0.2
        return cls(joint_names=tuple(robot.arm_joints), lower=kin.lower, upper=kin.upper,
                   max_velocity=np.asarray(robot.velocity_limits, float),
                   max_acceleration=np.asarray(robot.acceleration_limits, float),
                   workspace_min=np.array(workspace_min if workspace_min is not None else [-reach, -reach, -0.005]),
                   workspace_max=np.array(workspace_max if workspace_max is not None else [reach, reach, reach + 0.5]),
                   tool_position=lambda q: kin.fk(q, robot.tool_frame)[:3, 3],
                   collisions=world.colliding_pairs, speed=speed,
                   max_gripper_width=robot.gripper.max_width, max_gripper_force=robot.gripper.max_force)

    def check(self, traj: JointTrajectory, q_now: np.ndarray) -> None:
        if tuple(traj.joint_names) != self.joint_names:
            raise SafetyError(f"trajectory joints {list(traj.joint_names)} are not the arm's {list(self.joint_names)}")
        if not (np.isfinite(traj.dt) and traj.dt > 0):
            raise SafetyError(f"trajectory sample time dt = {traj.dt} s; it must be a positive number")
        q = traj.positions
        if not np.isfinite(q).all():
            raise SafetyError("trajectory positions contain NaN or infinite values")
        q_now = np.asarray(q_now, float)
        off = float(np.abs(q[0] - q_now).max())
        if off > self.start_tolerance:
            raise SafetyError(f"trajectory starts {off:.3f} rad away from the current joints (tolerance "
                              f"{self.start_tolerance}); re-plan from the current state")
        bad = (q < self.lower - 1e-6) | (q > self.upper + 1e-6)
        if bad.any():
            k, j = np.argwhere(bad)[0]
            raise SafetyError(f"{self.joint_names[j]} position {q[k, j]:.4f} rad at t = {k * traj.dt:.3f} s is "
                              f"outside [{self.lower[j]:.4f}, {self.upper[j]:.4f}]")
        # what the arm will do, from rest through every sample back to rest (the start's
        # offset is the start tolerance's business): velocity per sample, acceleration as the
        # velocity change over ACCEL_WINDOW (a path's corner turns the velocity within one
        # sample, which no arm's controller follows; a 20 ms window still sees every real ramp)
        v = np.diff(q, axis=0) / traj.dt
        w = max(1, int(round(ACCEL_WINDOW / traj.dt)))
        rest = np.zeros((w, q.shape[1]))
        vp = np.vstack([rest, v, rest])
        a = (vp[w:] - vp[:-w]) / (w * traj.dt)
        for name, arr, lim in (("velocity", v, self.max_velocity), ("acceleration", a, self.max_acceleration)):
            cap = lim * self.speed * self.tolerance
            over = np.abs(arr) > cap
            if over.any():
                k, j = np.argwhere(over)[0]
                raise SafetyError(f"{self.joint_names[j]} {name} {abs(arr[k, j]):.3f} at t = {k * traj.dt:.3f} s "
                                  f"exceeds {cap[j]:.3f} ({self.speed:.0%} of its limit {lim[j]:.3f}; computed from "
                                  "the positions and dt)")
        for k, qk in enumerate(q):
            p = self.tool_position(qk)
            if np.any(p < self.workspace_min) or np.any(p > self.workspace_max):
                raise SafetyError(f"tool point {np.round(p, 3).tolist()} m at t = {k * traj.dt:.3f} s leaves the "
                                  f"workspace box {self.workspace_min.tolist()}..{self.workspace_max.tolist()}")
            hits = self.collisions(qk) if self.collisions is not None else []
            if hits:
                a_, b_ = hits[0]
                raise SafetyError(f"{a_} would hit {b_} at t = {k * traj.dt:.3f} s of the motion; re-plan (has the "
                                  "cell changed?)")

    def check_gripper(self, width: float, force: float | None = None) -> None:
        if not (np.isfinite(width) and 0.0 <= width <= self.max_gripper_width + 1e-6):
            raise SafetyError(f"gripper width {width} m outside [0, {self.max_gripper_width}]")
        if force is not None and not (np.isfinite(force) and 0.0 < force <= self.max_gripper_force):
            raise SafetyError(f"gripper force {force} N outside (0, {self.max_gripper_force}]")
