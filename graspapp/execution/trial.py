"""A full simulated pick trial: the paper's real-robot protocol in the PyBullet cell.

scene -> observe -> perceive -> generate -> rank -> plan -> execute (pre-grasp, approach,
close, lift, transfer, release) -> judge. Each trial builds a fresh world from its seed,
so the same seed gives the same scene, observation and (deterministic generator) outcome.

Example::

    result = run_trial(Pipeline(cfg), resolve_object("cylinder_can"), seed=3, out_dir=Path("out"))
    result["success"], result["failure_reason"]
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from graspapp.errors import GraspAppError
from graspapp.execution.pick import OBSERVE_ABOVE, execute_pick, move_to_observe, propose_and_plan
from graspapp.execution.runlog import stage_dict
from graspapp.execution.scene import scene_record
from graspapp.geometry.se3 import look_at
from graspapp.hardware.pybullet_sim import PyBulletHardware
from graspapp.hardware.safety import SafetyLimits
from graspapp.pipeline import Pipeline
from graspapp.sim.camera import render
from graspapp.sim.objects import ObjectSpec, visual_shapes
from graspapp.sim.scene import SIM_DT, TRACE_STEPS, Workcell
from graspapp.types import Observation, RGBDFrame, StageResult
from graspapp.viz import save_rgb

FAILURE_REASONS = ("object unstable on support", "object not visible", "no grasps", "none above threshold", "no IK",
                   "no collision-free plan", "collision during execution", "safety stop", "protective stop", "reflex",
                   "connection lost", "missed grasp", "slipped during lift", "dropped during transfer", "missed bin")


def run_trial(pipe: Pipeline, obj: ObjectSpec, seed: int, out_dir: Path | None = None,
              save_observation: bool = False, tag: str | None = None) -> dict:
    """Run one trial; returns the JSON-ready record written to trials.jsonl (README, "Commands").
    With ``out_dir``, also writes ``<tag>_view.png``, ``<tag>_end.png`` and the scene record
    ``<tag>_scene.npz`` for ``graspapp view``."""
    robot = pipe.robot
    rng = np.random.default_rng(seed)
    stages: list[StageResult] = []
    record = {"seed": seed, "object": obj.name, "robot": robot.name, "generator": pipe.cfg.generator.name,
              "ranker": pipe.cfg.ranking.name, "success": False, "failure_reason": None, "chosen_grasp": None}
    tag = tag or f"{obj.name}_s{seed}"
    t = time.perf_counter()
    cell = Workcell(robot, gui=pipe.cfg.sim.gui)
    try:
        try:
            T_world_obj = cell.place_object(obj, rng)
        except GraspAppError as e:  # an object that cannot rest on the support: this trial only
            stages.append(StageResult("scene", "object unstable on support", time.perf_counter() - t, {"error": str(e)}))
            record.update(failure_reason="object unstable on support", stages=[stage_dict(s) for s in stages])
            return record
        pipe.add_workcell_boxes(cell.boxes)
        hw = PyBulletHardware(cell, SafetyLimits.for_robot(robot, pipe.kin, boxes=cell.boxes),
                              np.random.default_rng(seed + 1) if pipe.cfg.sim.depth_noise else None)
        record["object_pose_world"] = np.round(T_world_obj, 5).tolist()
        T_world_com = cell.object_com_pose()
        stages.append(StageResult("scene", "ok", time.perf_counter() - t))
        with hw:
            hw.arm.reset(robot.home)
            hw.gripper.reset(robot.gripper.max_width)
            if out_dir is not None:
                cell.trace = []
            view: dict = {}
            reason = _run(pipe, cell, hw, rng, seed, stages, record, out_dir, save_observation, tag, view)
            record["failure_reason"] = reason
            record["success"] = reason is None
            if out_dir is not None:
                save_rgb(out_dir / f"{tag}_end.png", _scene_picture(cell))
                if view.get("proposal") is not None and view["proposal"].perception is not None:
                    scene_record(robot, view["proposal"], view.get("plan"), reason, trace=cell.trace,
                                 trace_dt=TRACE_STEPS * SIM_DT, object_name=obj.name,
                                 object_shapes=visual_shapes(cell.client, cell.object_body),
                                 T_world_object=T_world_com).save(out_dir / f"{tag}_scene.npz")
    finally:
        cell.close()
    record["stages"] = [stage_dict(s) for s in stages]
    return record


def _run(pipe, cell, hw, rng, seed, stages, record, out_dir, save_observation, tag, view) -> str | None:
    # Observe: plan to the observation pose, capture.
    t = time.perf_counter()
    failed = move_to_observe(pipe, hw, rng, seed)
    if failed:
        stages.append(failed)
        return failed.status
    frame = hw.camera.capture()
    obs = Observation(frame.depth, frame.labels == cell.object_body, frame.intrinsics, frame.T_world_cam, frame.rgb)
    stages.append(StageResult("observe", "ok", time.perf_counter() - t))

    proposal, plan, failed = propose_and_plan(pipe, hw, obs, seed=seed, stages=stages, record=record, out_dir=out_dir,
                                              tag=tag)
    view["proposal"], view["plan"] = proposal, plan
    if save_observation and out_dir is not None and proposal.perception is not None:
        p = proposal.perception
        obs.save(out_dir / f"{tag}_observation.npz", cloud_cam=p.cloud_cam.points, cloud_world=p.cloud_world.points,
                 normals_cam=p.cloud_cam.normals)
    if failed:
        return failed
    exec_stages = execute_pick(hw, plan, pipe.gripper.grasp_force, retime=pipe.planner.retime_from)
    stages.extend(exec_stages)
    failed = next((s.status for s in exec_stages if not s.ok), None)
    if failed:
        return failed
    t = time.perf_counter()
    cell.settle(max_seconds=2.0)
    in_bin = cell.object_in_bin()
    stages.append(StageResult("judge", "ok" if in_bin else "missed bin", time.perf_counter() - t))
    return None if in_bin else "missed bin"


def observation_capture(pipe: Pipeline, obj: ObjectSpec, seed: int = 0) -> tuple[RGBDFrame, np.ndarray]:
    """The robot's camera at its observation pose over ``obj`` dropped on the support (the
    seed picks the pose), noiseless: the frame and the object's true mask."""
    cell = Workcell(pipe.robot)
    try:
        rng = np.random.default_rng(seed)
        cell.place_object(obj, rng)
        hw = PyBulletHardware(cell, SafetyLimits.for_robot(pipe.robot, pipe.kin))
        hw.arm.reset(pipe.observation_configuration(cell.support_center + OBSERVE_ABOVE, pipe.robot.home, rng))
        frame = hw.camera.capture()
        return frame, frame.labels == cell.object_body
    finally:
        cell.close()


def _scene_picture(cell: Workcell) -> np.ndarray:
    """An overview of the cell from the front-right, for the report."""
    c = (cell.support_center + np.r_[np.array(cell.robot.workcell.bin_xy), 0.0]) / 2
    eye = c + np.array([0.9, 0.9, 0.8]) * (1.4 if cell.robot.max_reach > 1 else 1.0)
    return render(cell.client, look_at(eye, c), cell.robot.camera).rgb
