"""One pick attempt in a real cell (or a protocol simulator standing in for one): the same
stages and record as a simulated trial, on any ``RobotHardware``.

connect (a state read first) -> observe (plan and move to the observation pose) ->
capture -> mask (the capture's own, a file, or the tabletop segmenter) -> perceive ->
generate -> rank -> plan -> preview (view PNG with the chosen grasp, joint-path PNG) ->
confirm -> execute (open, pre-grasp, approach, close with force, lift, transfer, release)
-> outcome. ``dry_run`` stops after the preview: no motion command is sent, the observation
is captured where the arm is.

A real cell has no bin sensor: the attempt succeeds when the object is still held when the
gripper opens above the bin.

Example::

    record = pick_attempt(pipe, hw, seed=0, out_dir=Path("out/pick"), confirm=lambda plan: True)
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from graspapp.execution.pick import execute_pick, move_to_observe, propose_and_plan
from graspapp.execution.runlog import stage_dict
from graspapp.execution.scene import PLAN_SEGMENTS, scene_record
from graspapp.hardware.base import RobotHardware
from graspapp.perception.segment import tabletop_mask
from graspapp.pipeline import Pipeline
from graspapp.types import Observation, StageResult


def pick_attempt(pipe: Pipeline, hw: RobotHardware, *, seed: int, object_name: str = "object",
                 out_dir: Path | None = None, dry_run: bool = False, confirm: Callable[[object], bool] = lambda p: True,
                 mask_source: Callable[[np.ndarray, object], np.ndarray] | None = None) -> dict:
    """One attempt; returns the trials.jsonl record (one outcome, ``failure_reason``)."""
    robot = pipe.robot
    rng = np.random.default_rng(seed)
    stages: list[StageResult] = []
    record = {"seed": seed, "object": object_name, "robot": robot.name, "generator": pipe.cfg.generator.name,
              "ranker": pipe.cfg.ranking.name, "hardware": type(hw).__name__, "dry_run": dry_run, "success": False,
              "failure_reason": None, "chosen_grasp": None}
    tag = f"{object_name}_s{seed}"
    view: dict = {}
    reason = _attempt(pipe, hw, rng, seed, stages, record, out_dir, dry_run, confirm, mask_source, tag, view)
    record.update(failure_reason=reason, success=reason is None and not dry_run,
                  stages=[stage_dict(s) for s in stages])
    if out_dir is not None and view.get("proposal") is not None and view["proposal"].perception is not None:
        scene_record(robot, view["proposal"], view.get("plan"), "dry run" if dry_run and reason is None else reason,
                     object_name=object_name).save(out_dir / f"{tag}_scene.npz")
    return record


def _attempt(pipe, hw, rng, seed, stages, record, out_dir, dry_run, confirm, mask_source, tag, view) -> str | None:
    robot = pipe.robot
    t = time.perf_counter()
    pipe.world.clear_object()  # the last attempt's object is gone or moved
    if not dry_run:
        failed = move_to_observe(pipe, hw, rng, seed)
        if failed:
            stages.append(failed)
            return failed.status
    frame = hw.camera.capture()
    mask = mask_source(frame, hw.camera) if mask_source else None
    if mask is None:
        mask = tabletop_mask(frame.depth, frame.intrinsics.K, frame.T_world_cam, robot.workcell.support_center)
    obs = Observation(frame.depth, mask, frame.intrinsics, frame.T_world_cam, frame.rgb)
    stages.append(StageResult("observe", "ok", time.perf_counter() - t, {"mask_pixels": int(mask.sum())}))
    t_obs = time.perf_counter()
    proposal, plan, failed = propose_and_plan(pipe, hw, obs, seed=seed, stages=stages, record=record, out_dir=out_dir,
                                              tag=tag)
    view["proposal"], view["plan"] = proposal, plan
    if failed:
        return failed
    if out_dir is not None:
        plot_plan(plan, robot.arm_joints, out_dir / f"{tag}_plan.png")
    if dry_run:
        return None
    if not confirm(plan):
        stages.append(StageResult("confirm", "declined by operator", 0.0))
        return "declined by operator"
    record["first_motion_s"] = round(time.perf_counter() - t_obs, 4)  # capture -> first motion command
    exec_stages = execute_pick(hw, plan, pipe.gripper.grasp_force, retime=pipe.planner.retime_from)
    stages.extend(exec_stages)
    return next((s.status for s in exec_stages if not s.ok), None)


def plot_plan(plan, joint_names, path: Path) -> None:
    """The planned joint path, segment by segment (pre-grasp, approach, lift, transfer)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 4))
    t0 = 0.0
    for name in PLAN_SEGMENTS:
        traj = getattr(plan, name)
        t = t0 + np.arange(len(traj.positions)) * traj.dt
        for j in range(traj.positions.shape[1]):
            ax.plot(t, traj.positions[:, j], color=f"C{j}", label=joint_names[j] if name == "to_pregrasp" else None)
        ax.axvline(t0, color="0.7", lw=0.8)
        ax.text(t0, ax.get_ylim()[1], name, fontsize=7, va="top")
        t0 = t[-1]
    ax.set_xlabel("s")
    ax.set_ylabel("rad")
    ax.legend(fontsize=7, ncol=4)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
