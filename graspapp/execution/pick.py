"""Execute a planned pick on any ``RobotHardware``: open, pre-grasp, approach, close with
force, lift, transfer above the bin, open.

Each step is a ``StageResult``; the first failing step ends the sequence with one reason:
"collision during execution", "safety stop" (the safety limits refused a motion before it
started), "slipped during lift" or "dropped during transfer". Whether
the object ended in the bin is for the caller to judge (a simulator knows; a real cell
asks its own sensor).

Example::

    stages = execute_pick(hw, plan, grasp_force=40.0)
"""

from __future__ import annotations

import time

from graspapp.hardware.base import RobotHardware
from graspapp.hardware.safety import SafetyError
from graspapp.motion.pick_planner import PickPlan
from graspapp.types import JointTrajectory, StageResult


def _motion(hw: RobotHardware, name: str, traj: JointTrajectory) -> StageResult:
    t = time.perf_counter()
    try:
        res = hw.arm.execute(traj)
    except SafetyError as e:  # refused before moving, e.g. the arm was pushed off the planned start
        return StageResult(name, "safety stop", time.perf_counter() - t, {"error": str(e)})
    status = "ok" if res.ok else "collision during execution"
    return StageResult(name, status, time.perf_counter() - t,
                       {"motion_seconds": round(res.duration, 3), "result": res.status, "detail": res.detail})


def execute_pick(hw: RobotHardware, plan: PickPlan, grasp_force: float) -> list[StageResult]:
    stages: list[StageResult] = []

    def done() -> bool:
        return not stages[-1].ok

    t = time.perf_counter()
    hw.gripper.move(hw.gripper.max_width)
    stages.append(StageResult("open", "ok", time.perf_counter() - t))
    for name, traj in (("pregrasp", plan.to_pregrasp), ("approach", plan.approach)):
        stages.append(_motion(hw, name, traj))
        if done():
            return stages
    t = time.perf_counter()
    state = hw.gripper.grasp(width=0.0, force=grasp_force)
    stages.append(StageResult("close", "ok", time.perf_counter() - t, {"width": round(state.width, 4)}))
    for name, traj, lost in (("lift", plan.lift, "slipped during lift"),
                             ("transfer", plan.transfer, "dropped during transfer")):
        stages.append(_motion(hw, name, traj))
        if done():
            return stages
        if not hw.gripper.state().holding:
            stages[-1] = StageResult(name, lost, stages[-1].seconds, stages[-1].detail)
            return stages
    t = time.perf_counter()
    hw.gripper.move(hw.gripper.max_width)
    stages.append(StageResult("release", "ok", time.perf_counter() - t))
    return stages
