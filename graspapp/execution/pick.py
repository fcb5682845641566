"""Execute a planned pick on any ``RobotHardware``: open, pre-grasp, approach, close with
force, lift, transfer above the bin, open.

Each step is a ``StageResult``; the first failing step ends the sequence with one reason:
"collision during execution", "safety stop" (the safety limits refused a motion before it
started), "missed grasp" (the fingers closed on nothing), "slipped during lift", "dropped
during transfer", and on real arms "protective stop", "reflex" or "connection lost".
Whether the object ended in the bin is for the caller to judge (a simulator knows; a real
cell asks its own sensor).

After a missed grasp the hand opens and backs out along the lift path ("retreat"), so the
next attempt starts clear of the object. The closing fingers may push the arm off the
planned start of the lift (a centimetre or two
on a compliant arm): the lift is re-timed from the joints read after closing (``retime``),
so that is no "safety stop".

Example::

    stages = execute_pick(hw, plan, grasp_force=40.0, retime=planner.retime_from)
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np

from graspapp.geometry.se3 import invert
from graspapp.hardware.base import RobotHardware
from graspapp.hardware.safety import SafetyError
from graspapp.motion.collision import Mode
from graspapp.motion.pick_planner import PickPlan
from graspapp.ranking.filters import level_groups
from graspapp.types import JointTrajectory, Observation, StageResult
from graspapp.viz import draw_grasps, save_rgb


# MotionResult status -> failure reason
REASONS = {"ok": "ok", "collision": "collision during execution", "tracking_error": "collision during execution",
           "protective_stop": "protective stop", "reflex": "reflex", "emergency_stop": "protective stop",
           "connection_lost": "connection lost"}


OBSERVE_ABOVE = np.array([0.0, 0.0, 0.04])  # m: where the camera looks, above the support's top centre


def motion_stage(hw: RobotHardware, name: str, traj: JointTrajectory) -> StageResult:
    """Run one motion as a stage: a safety refusal (before moving) or a failed motion is
    the stage's status, never an exception."""
    t = time.perf_counter()
    try:
        res = hw.arm.execute(traj)
    except SafetyError as e:  # refused before moving
        return StageResult(name, "safety stop", time.perf_counter() - t, {"error": str(e)})
    detail = {"motion_seconds": round(res.duration, 3), "result": res.status, "detail": res.detail}
    if res.tracking:
        detail["tracking"] = res.tracking
    return StageResult(name, REASONS[res.status], time.perf_counter() - t, detail)


def move_to_observe(pipe, hw: RobotHardware, rng, seed: int) -> StageResult | None:
    """Plan and move to where the camera sees the support (``OBSERVE_ABOVE`` its top
    centre); a failed "observe" stage, or None once the arm is there."""
    t = time.perf_counter()
    q_obs = pipe.observation_configuration(pipe.robot.workcell.support_center + OBSERVE_ABOVE, pipe.robot.home, rng)
    traj = None if q_obs is None else pipe.planner.move(hw.arm.read_joints(), q_obs, Mode.TRANSIT, seed)
    if traj is None:
        return StageResult("observe", "no collision-free plan", time.perf_counter() - t,
                           {"error": "no reachable observation pose"})
    moved = motion_stage(hw, "observe", traj)
    return None if moved.ok else replace(moved, seconds=time.perf_counter() - t)


# failures a new batch of grasps may mend (the generator asked again with the next seed)
RESAMPLE = ("no grasps", "none above threshold", "no IK", "no collision-free plan")


def level_group(cuts, T_world_grasp: np.ndarray) -> int:
    """Which of ``ranking.level_first``'s groups a grasp pose (world frame) falls in: 0 for
    the most level (closing axis |z| within the first cut), len(cuts) beyond the last."""
    return int(level_groups(T_world_grasp[None], cuts)[0])


def propose_and_plan(pipe, hw: RobotHardware, obs: Observation, *, seed: int, stages: list, record: dict,
                     out_dir: Path | None = None, tag: str = ""):
    """Perceive, generate, rank, then plan from the joints read now; while none of a
    batch's grasps can be planned, again with the generator's next seed, up to
    ``generator.batches`` batches (one for generators whose grasps do not depend on the
    seed), then one batch of the fallback generator if there is one. When the planned grasp
    lies outside the first of the level groups (``ranking.level_first``), up to
    ``generator.level_batches`` more of the generator's batches are drawn (within
    ``generator.batches``) for a more level one; the most level plan is kept, the earliest
    on a tie. Every batch's stages go to ``stages``; ``observation_to_plan_s``, ``batches``
    and ``chosen_grasp`` (with the ``generator`` that proposed it) to ``record``; with
    ``out_dir``, the camera view with the chosen batch's ranked and the chosen grasps to
    ``<tag>_view.png``. Returns (proposal, plan or None, failure reason or None)."""
    t_obs = time.perf_counter()
    wc = pipe.robot.workcell
    cfg = pipe.cfg.generator
    tries = [(seed + k, False) for k in range(cfg.batches if pipe.generator.seeded else 1)]
    tries += [(seed, True)] if pipe.fallback is not None else []
    best, left, drawn = None, None, 0   # best: (level group, proposal, plan, fallback)
    for batch_seed, fallback in tries:
        if left == 0 or (best is not None and fallback):
            break
        drawn += 1
        plan = None
        proposal = pipe.propose(obs, seed=batch_seed, fallback=fallback)
        stages.extend(proposal.stages)
        failed = proposal.failed
        if not failed:
            t = time.perf_counter()
            outcome = pipe.plan(hw.arm.read_joints(), proposal, wc.place_position, wc.support_top, seed=seed)
            plan, failed = outcome.plan, None if outcome.plan else outcome.reason
            stages.append(StageResult("plan", failed or "ok", time.perf_counter() - t,
                                      {"tried": outcome.tried, "failures": outcome.failures}))
            record["observation_to_plan_s"] = round(time.perf_counter() - t_obs, 4)
        if plan is not None:
            group = level_group(pipe.cfg.ranking.level_first, plan.T_world_grasp)
            if best is None or group < best[0]:
                best = (group, proposal, plan, fallback)
            if group == 0 or fallback:
                break
        elif best is None and failed not in RESAMPLE:
            break
        if best is not None:
            left = cfg.level_batches if left is None else left - 1
    record["batches"] = drawn
    if best is not None:
        _, proposal, plan, fallback = best
    if out_dir is not None:
        view = obs.rgb if proposal.ranked is None else draw_grasps(
            obs.rgb, obs.intrinsics.K, invert(obs.T_world_cam), proposal.ranked, pipe.gripper,
            chosen=plan.grasp_index if plan else None)
        save_rgb(out_dir / f"{tag}_view.png", view)
    if plan is None:
        return proposal, None, failed
    ranked = proposal.ranked
    record["chosen_grasp"] = {"rank": plan.grasp_index, "score": round(float(ranked.scores[plan.grasp_index]), 4),
                              "width": round(plan.width, 4), "T_world_grasp": np.round(plan.T_world_grasp, 5).tolist(),
                              "frame": "world", "convention": "acronym",
                              "generator": cfg.fallback if fallback else cfg.name}
    return proposal, plan, None


def execute_pick(hw: RobotHardware, plan: PickPlan, grasp_force: float,
                 retime: Callable[[np.ndarray, JointTrajectory], JointTrajectory] | None = None) -> list[StageResult]:
    stages: list[StageResult] = []

    def done() -> bool:
        return not stages[-1].ok

    t = time.perf_counter()
    hw.gripper.move(hw.gripper.max_width)
    stages.append(StageResult("open", "ok", time.perf_counter() - t))
    for name, traj in (("pregrasp", plan.to_pregrasp), ("approach", plan.approach)):
        stages.append(motion_stage(hw, name, traj))
        if done():
            return stages
    t = time.perf_counter()
    state = hw.gripper.grasp(width=0.0, force=grasp_force)
    stages.append(StageResult("close", "ok" if state.holding else "missed grasp", time.perf_counter() - t,
                              {"width": round(state.width, 4)}))
    lift = plan.lift
    q = hw.arm.read_joints()
    pushed = float(np.abs(q - lift.positions[0]).max())
    if retime is not None and pushed > 1e-4:
        lift = retime(q, lift)
    if done():  # nothing in the hand: open and back out along the lift, clear of the object
        t = time.perf_counter()
        hw.gripper.move(hw.gripper.max_width)
        back = motion_stage(hw, "retreat", lift)
        stages.append(replace(back, seconds=time.perf_counter() - t))
        return stages
    for name, traj, lost in (("lift", lift, "slipped during lift"),
                             ("transfer", plan.transfer, "dropped during transfer")):
        stages.append(motion_stage(hw, name, traj))
        if name == "lift":
            stages[-1] = replace(stages[-1], detail={**stages[-1].detail, "pushed_rad": round(pushed, 4)})
        if done():
            return stages
        if not hw.gripper.state().holding:
            stages[-1] = StageResult(name, lost, stages[-1].seconds, stages[-1].detail)
            return stages
    t = time.perf_counter()
    hw.gripper.move(hw.gripper.max_width)
    stages.append(StageResult("release", "ok", time.perf_counter() - t))
    return stages
