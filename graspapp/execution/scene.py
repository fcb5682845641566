"""The scene record of one attempt (``<tag>_scene.npz``), what ``graspapp view`` opens:
the observed cloud, the ranked grasps, the chosen one, the planned joint path and, in
simulation, the executed trace with the object's true pose."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from graspapp.motion.pick_planner import PickPlan
from graspapp.pipeline import Proposal
from graspapp.robots import RobotSpec
from graspapp.types import GraspSet, SceneRecord

PLAN_SEGMENTS = ("to_pregrasp", "approach", "lift", "transfer")   # in SceneRecord.PHASES order
MAX_CLOUD_POINTS = 4096
PLAN_RATE = 30.0  # Hz: planned path samples kept


def planned_samples(plan: PickPlan, open_width: float) -> tuple[np.ndarray, float, np.ndarray]:
    """(M, D + 1) joints and gripper width, the sample time, (M,) phase indices."""
    rows, phases = [], []
    dt = plan.to_pregrasp.dt
    step = max(1, int(round(1.0 / (PLAN_RATE * dt))))
    for k, name in enumerate(PLAN_SEGMENTS):
        q = getattr(plan, name).positions[::step]
        width = open_width if k < 2 else plan.width
        rows.append(np.c_[q, np.full(len(q), width)])
        phases.append(np.full(len(q), k, dtype=np.int8))
    return np.vstack(rows), dt * step, np.concatenate(phases)


def scene_record(robot: RobotSpec, proposal: Proposal, plan: PickPlan | None, outcome: str | None, *,
                 trace: list[np.ndarray] | None = None, trace_dt: float = 0.0, object_name: str = "",
                 object_shapes: tuple = (), T_world_object: np.ndarray | None = None) -> SceneRecord:
    cloud = proposal.perception.cloud_world.points
    if len(cloud) > MAX_CLOUD_POINTS:
        cloud = cloud[np.random.default_rng(0).choice(len(cloud), MAX_CLOUD_POINTS, replace=False)]
    grasps = proposal.ranked if proposal.ranked is not None else GraspSet.empty("world", robot.gripper.name)
    if plan is not None:  # the pose the arm used: the planner may turn a grasp about its approach axis
        poses = grasps.poses.copy()
        poses[plan.grasp_index] = plan.T_world_grasp
        grasps = replace(grasps, poses=poses)
    planned = planned_samples(plan, robot.gripper.max_width) if plan else (None, 0.0, None)
    D = len(robot.arm_joints)
    executed = np.array(trace) if trace else None
    return SceneRecord(robot.name, "world", cloud, grasps, chosen=plan.grasp_index if plan else -1,
                       T_world_cam=proposal.perception.T_world_cam, planned=planned[0], planned_dt=planned[1],
                       planned_phase=planned[2], executed=None if executed is None else executed[:, :D + 1],
                       executed_dt=trace_dt, object_track=None if executed is None else executed[:, D + 1:],
                       object_name=object_name, object_shapes=object_shapes, T_world_object=T_world_object,
                       outcome=outcome or "success")
