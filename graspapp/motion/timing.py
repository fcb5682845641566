"""Time-parameterisation of joint paths with Ruckig under velocity, acceleration and jerk limits.

Each maximal run of nearly collinear path segments is timed as one 1-DoF Ruckig profile on
its arc length, with the path limits set by the tightest joint along it, so the motion stays
exactly on the collision-checked polyline and starts and ends at rest (community Ruckig has
no intermediate waypoints offline; multi-DoF phase sync can leave the straight line).

Example::

    traj = time_parameterize(path, vmax, amax, jmax, dt=0.004, joint_names=robot.arm_joints)
"""

from __future__ import annotations

import numpy as np
from ruckig import InputParameter, Result, Ruckig, Trajectory

from graspapp.errors import GraspAppError, InputError
from graspapp.types import JointTrajectory

# Segments whose directions differ by less than this are timed as one profile.
COLLINEAR_RAD = np.radians(3.0)
# Inside a profile the joint velocity turns at every knot: v |du_j| within one sample. The
# safety layer measures accelerations over ACCEL_WINDOW; KNOT_SHARE of each joint's
# acceleration limit is kept for those turns (the path's own ramp gets the rest), so that
# the velocity change over any window stays within the limit.
ACCEL_WINDOW = 0.02
KNOT_SHARE = 0.2


def _split_runs(path: np.ndarray) -> list[np.ndarray]:
    runs, start = [], 0
    for k in range(1, len(path) - 1):
        a, b = path[k] - path[k - 1], path[k + 1] - path[k]
        cos = a @ b / (np.linalg.norm(a) * np.linalg.norm(b) + 1e-12)
        if np.arccos(np.clip(cos, -1, 1)) > COLLINEAR_RAD:
            runs.append(path[start:k + 1])
            start = k
    runs.append(path[start:])
    return runs


def _time_run(run: np.ndarray, vmax, amax, jmax, dt: float):
    keep = np.r_[True, np.linalg.norm(np.diff(run, axis=0), axis=1) > 1e-9]
    run = run[keep]
    seg = np.diff(run, axis=0)
    lengths = np.linalg.norm(seg, axis=1)
    if len(seg) == 0:
        z = np.zeros((1, run.shape[1]))
        return run[:1], z, z
    units = seg / lengths[:, None]
    dirs = np.abs(units) + 1e-12
    turn = np.abs(np.diff(units, axis=0)) + 1e-12  # (knots, D): the turn of each joint's direction
    v = min(np.min(vmax / dirs), np.min(KNOT_SHARE * amax * ACCEL_WINDOW / turn) if len(turn) else np.inf)
    a = np.min((1 - KNOT_SHARE) * amax / dirs)
    j = np.min(jmax / dirs)
    total = lengths.sum()
    inp = InputParameter(1)
    inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [0.0], [0.0]
    inp.target_position, inp.target_velocity, inp.target_acceleration = [float(total)], [0.0], [0.0]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [float(v)], [float(a)], [float(j)]
    traj = Trajectory(1)
    result = Ruckig(1).calculate(inp, traj)
    if result not in (Result.Working, Result.Finished):
        raise GraspAppError(f"Ruckig failed to time a path of length {total:.4f} rad: {result}")
    # Stretched to a whole number of samples, so every sample is exactly dt apart (a short
    # last interval would make the declared dt a lie at every segment's end): time scaled by
    # T / T_n <= 1 lowers velocity and acceleration, never raises them.
    T = traj.duration
    n = max(1, int(np.ceil(T / dt - 1e-9)))
    k = T / (n * dt)
    s, sd, sdd = (np.array(x) for x in zip(*(traj.at_time(t * k) for t in np.arange(n + 1) * dt)))
    s, sd, sdd = s[:, 0], sd[:, 0] * k, sdd[:, 0] * k * k
    s = np.clip(s, 0.0, total)
    s[-1] = total
    cum = np.concatenate([[0.0], np.cumsum(lengths)])
    idx = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1)
    pos = run[:-1][idx] + units[idx] * (s - cum[idx])[:, None]
    pos[-1] = run[-1]
    vel = units[idx] * sd[:, None]
    acc = units[idx] * sdd[:, None]
    vel[-1] = 0.0
    acc[-1] = 0.0
    return pos, vel, acc


def time_parameterize(path: np.ndarray, vmax: np.ndarray, amax: np.ndarray, jmax: np.ndarray,
                      *, dt: float, joint_names: tuple[str, ...]) -> JointTrajectory:
    """Dense trajectory through the waypoints ``path`` (K, D), at rest at every sharp corner."""
    path = np.asarray(path, dtype=float)
    if path.ndim != 2 or path.shape[1] != len(joint_names) or not np.isfinite(path).all():
        raise InputError(f"path must be a finite (K, {len(joint_names)}) array, got {path.shape}")
    for name, lim in (("velocity", vmax), ("acceleration", amax), ("jerk", jmax)):
        if np.any(np.asarray(lim) <= 0):
            raise InputError(f"{name} limits must be positive, got {lim}")
    parts = [_time_run(run, vmax, amax, jmax, dt) for run in _split_runs(path)]
    pos = np.vstack([parts[0][0]] + [p[0][1:] for p in parts[1:]])
    vel = np.vstack([parts[0][1]] + [p[1][1:] for p in parts[1:]])
    acc = np.vstack([parts[0][2]] + [p[2][1:] for p in parts[1:]])
    return JointTrajectory(tuple(joint_names), dt, pos, vel, acc)
