"""Collision-free joint-space paths with OMPL's RRTConnect, and straight-line checks.

Example::

    path = plan_rrt_connect(q_start, q_goal, lambda q: world.is_valid(q), kin.sample_lower,
                            kin.sample_upper, seed=0)
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from graspapp.errors import InputError

ou.setLogLevel(ou.LogLevel.LOG_WARN)

# Joint-space resolution (rad) of every edge check. OMPL's default (1 % of the space's
# extent, ~0.13 rad on a Panda) let a link pass through a 6 cm wall.
EDGE_RESOLUTION = 0.005


def segment_valid(q_a: np.ndarray, q_b: np.ndarray, is_valid: Callable[[np.ndarray], bool],
                  resolution: float = EDGE_RESOLUTION) -> bool:
    """Check the straight joint-space segment densely (``resolution`` rad max step)."""
    n = max(1, int(np.ceil(np.abs(q_b - q_a).max() / resolution)))
    return all(is_valid(q_a + (q_b - q_a) * (k / n)) for k in range(1, n + 1))


def path_valid(path: np.ndarray, is_valid: Callable[[np.ndarray], bool], resolution: float = EDGE_RESOLUTION) -> bool:
    return is_valid(path[0]) and all(segment_valid(a, b, is_valid, resolution) for a, b in zip(path[:-1], path[1:]))


def plan_rrt_connect(q_start: np.ndarray, q_goal: np.ndarray, is_valid: Callable[[np.ndarray], bool],
                     lower: np.ndarray, upper: np.ndarray, *, seed: int, timeout: float = 1.0) -> np.ndarray | None:
    """A collision-free path (K, D) from q_start to q_goal, simplified, or None if none found
    within ``timeout`` seconds. The direct segment is tried first."""
    q_start, q_goal = np.asarray(q_start, float), np.asarray(q_goal, float)
    if q_start.shape != q_goal.shape or q_start.ndim != 1:
        raise InputError(f"start {q_start.shape} and goal {q_goal.shape} must be (D,) joint vectors")
    if not (is_valid(q_start) and is_valid(q_goal)):
        return None
    if segment_valid(q_start, q_goal, is_valid):
        return np.stack([q_start, q_goal])
    n = len(q_start)
    lo = np.minimum(lower, np.minimum(q_start, q_goal))
    hi = np.maximum(upper, np.maximum(q_start, q_goal))
    # OMPL seeds each new RNG from a global generator; reseeding it before building this
    # query's planner makes the query reproducible (OMPL logs a misleading error for a
    # second setSeed in one process, hence the muted log level).
    ou.setLogLevel(ou.LogLevel.LOG_NONE)
    ou.RNG.setSeed(int(seed) % (2**31 - 1) + 1)
    ou.setLogLevel(ou.LogLevel.LOG_WARN)
    space = ob.RealVectorStateSpace(n)
    bounds = ob.RealVectorBounds(n)
    for i in range(n):
        bounds.setLow(i, float(lo[i]))
        bounds.setHigh(i, float(hi[i]))
    space.setBounds(bounds)
    space.setLongestValidSegmentFraction(EDGE_RESOLUTION / space.getMaximumExtent())
    ss = og.SimpleSetup(space)
    ss.setStateValidityChecker(lambda s: bool(is_valid(np.array(s[0:n]))))
    si = ss.getSpaceInformation()
    ss.setPlanner(og.RRTConnect(si))
    start, goal = space.allocState(), space.allocState()
    for i in range(n):
        start[i] = float(q_start[i])
        goal[i] = float(q_goal[i])
    ss.setStartAndGoalStates(start, goal)
    if not ss.solve(timeout) or not ss.haveExactSolutionPath():
        return None
    path = ss.getSolutionPath()
    simplifier = og.PathSimplifier(si)
    simplifier.reduceVertices(path)
    simplifier.partialShortcutPath(path)
    out = np.array([path.getState(i)[0:n] for i in range(path.getStateCount())])
    # Re-check the final polyline with our own interpolation (independent of OMPL's).
    return out if path_valid(out, is_valid) else None
