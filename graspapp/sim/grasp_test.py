"""The floating-gripper grasp test: the physics label of one grasp on one object.

Protocol (the paper's, as in SE(3)-DiffusionFields and ACRONYM): a free-floating gripper is
spawned at the grasp with its fingers open (any penetration at spawn is a failure), closes
with force, shakes along its X and Y axes, then lifts; the grasp succeeds if the object is
still between the finger pads. Each test runs in a fresh PyBullet world, so labels are
bit-identical for the same inputs in any order. The object-motion measures of ACRONYM are
recorded: object motion relative to the gripper during closing and during shaking.

Example::

    tester = GraspTester(load_gripper("franka_hand"), GraspObject.from_mesh(path, scale))
    result = tester.test(T_obj_grasp)
    result.success, result.motion_shaking_linear
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as pb

from graspapp.geometry.se3 import invert, pose_from_pos_quat, pose_to_pos_quat
from graspapp.robots import GripperSpec, resolve_package_uris, robots_dir
from graspapp.sim.objects import convex_decomposition, merged_mesh

DT = 1.0 / 240.0


@dataclass(frozen=True)
class GraspTestConfig:
    """Every knob of the test; the defaults are the calibrated setting (see README)."""

    solver_iterations: int = 150
    finger_force: float = 40.0       # N per finger while closing and holding
    close_seconds: float = 0.6
    gravity: float = 9.81            # m/s^2 during shaking and lifting (0 = the paper's setting)
    shake_amplitude: float = 0.02    # m, along the gripper's X, then Y axis
    shake_frequency: float = 2.0     # Hz
    shake_cycles: int = 2            # per axis
    lift_height: float = 0.2         # m along world +z
    lift_seconds: float = 0.5
    spawn_clearance: float = 0.002   # m the open gripper must keep from the object at spawn
                                     # (negative: penetration tolerated)
    friction: float = 1.0            # object and pads (ACRONYM used 1.0)


@dataclass(frozen=True)
class GraspObject:
    """An object for grasp tests: a convex decomposition (OBJ of convex parts) at ``scale``
    with ``mass`` (kg); its frame is the mesh frame (grasps are given in it)."""

    collision_path: Path
    scale: float
    mass: float
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)   # m, centre of mass in the mesh frame
    surface_path: Path | None = None   # the exact triangle mesh, for the spawn check

    @classmethod
    def from_mesh(cls, mesh: Path, scale: float, mass: float, com=None) -> "GraspObject":
        if com is None:
            import trimesh

            m = trimesh.load(mesh, force="mesh")
            com = (m.center_mass if m.is_watertight else m.convex_hull.center_mass) * scale
        return cls(convex_decomposition(Path(mesh)), scale, mass, tuple(float(c) for c in com), merged_mesh(Path(mesh)))


@dataclass(frozen=True)
class GraspTestResult:
    success: bool
    penetration_at_spawn: bool       # closer than spawn_clearance at spawn
    motion_closing_linear: float      # m the object moved relative to the gripper while closing
    motion_closing_angular: float     # rad
    motion_shaking_linear: float      # m, while shaking and lifting
    motion_shaking_angular: float     # rad
    final_width: float                # m between the fingers at the end


def _relative_motion(T_a: np.ndarray, T_b: np.ndarray) -> tuple[float, float]:
    d = invert(T_a) @ T_b
    ang = np.arccos(np.clip((np.trace(d[:3, :3]) - 1) / 2, -1, 1))
    return float(np.linalg.norm(d[:3, 3])), float(ang)


class GraspTester:
    def __init__(self, gripper: GripperSpec, obj: GraspObject, cfg: GraspTestConfig = GraspTestConfig()):
        self.gripper, self.obj, self.cfg = gripper, obj, cfg
        self.urdf = str(resolve_package_uris(robots_dir() / "grippers" / f"{gripper.name}.urdf"))
        self.client = pb.connect(pb.DIRECT)
        self.kw = dict(physicsClientId=self.client)

    def close(self) -> None:
        if pb.isConnected(self.client):
            pb.disconnect(self.client)

    def __enter__(self) -> "GraspTester":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _world(self, T_obj_grasp: np.ndarray):
        """Fresh world: object at the origin (mesh frame), gripper at the grasp, fingers open."""
        kw, cfg = self.kw, self.cfg
        pb.resetSimulation(**kw)
        pb.setPhysicsEngineParameter(fixedTimeStep=DT, numSolverIterations=cfg.solver_iterations, **kw)
        pb.setGravity(0, 0, 0, **kw)
        s = [self.obj.scale] * 3
        col = pb.createCollisionShape(pb.GEOM_MESH, fileName=str(self.obj.collision_path), meshScale=s, **kw)
        # The mesh frame is the world frame; the base's inertial frame sits at the COM.
        body = pb.createMultiBody(self.obj.mass, col, -1, [0, 0, 0], [0, 0, 0, 1],
                                  baseInertialFramePosition=list(self.obj.com), **kw)
        pos, quat = pose_to_pos_quat(T_obj_grasp)
        hand = pb.loadURDF(self.urdf, pos, quat, useFixedBase=False, **kw)
        pb.changeDynamics(body, -1, lateralFriction=cfg.friction, spinningFriction=1e-3, rollingFriction=1e-4, **kw)
        joints = [j for j in range(pb.getNumJoints(hand, **kw)) if pb.getJointInfo(hand, j, **kw)[2] == pb.JOINT_PRISMATIC]
        for j in joints:
            pb.resetJointState(hand, j, self.gripper.max_width / 2, **kw)
            pb.changeDynamics(hand, j, lateralFriction=cfg.friction, spinningFriction=1e-3, frictionAnchor=True, **kw)
        gear = pb.createConstraint(hand, joints[0], hand, joints[1], pb.JOINT_GEAR, [1, 0, 0], [0, 0, 0], [0, 0, 0], **kw)
        pb.changeConstraint(gear, gearRatio=-1, erp=0.1, maxForce=100, **kw)
        fix = pb.createConstraint(hand, -1, -1, -1, pb.JOINT_FIXED, [0, 0, 0], [0, 0, 0], pos, childFrameOrientation=quat, **kw)
        pb.changeConstraint(fix, pos, quat, maxForce=2000, **kw)
        return body, hand, joints, fix

    def _spawn_gap(self, hand: int, body: int) -> float:
        """Smallest distance (m, negative = penetration) between the open gripper and the
        object's exact surface (its convex decomposition fills concavities a little)."""
        kw = self.kw
        target = body
        if self.obj.surface_path is not None:
            col = pb.createCollisionShape(pb.GEOM_MESH, fileName=str(self.obj.surface_path), meshScale=[self.obj.scale] * 3,
                                          flags=pb.GEOM_FORCE_CONCAVE_TRIMESH, **kw)
            target = pb.createMultiBody(0, col, -1, [0, 0, 0], [0, 0, 0, 1], **kw)
            pb.setCollisionFilterPair(target, body, -1, -1, 0, **kw)
        pb.performCollisionDetection(**kw)
        gap = min((c[8] for c in pb.getClosestPoints(target, hand, distance=0.02, **kw)), default=1.0)
        if target != body:
            pb.removeBody(target, **kw)
        return gap

    def _pose(self, body: int) -> np.ndarray:
        return pose_from_pos_quat(*pb.getBasePositionAndOrientation(body, **self.kw))

    def _move(self, fix: int, T: np.ndarray) -> None:
        pos, quat = pose_to_pos_quat(T)
        pb.changeConstraint(fix, pos.tolist(), quat.tolist(), maxForce=2000, **self.kw)

    def test(self, T_obj_grasp: np.ndarray) -> GraspTestResult:
        """Label one grasp (4, 4) given in the object's mesh frame (metres)."""
        cfg, kw = self.cfg, self.kw
        body, hand, joints, fix = self._world(T_obj_grasp)
        if self._spawn_gap(hand, body) < cfg.spawn_clearance:
            return GraspTestResult(False, True, 0.0, 0.0, 0.0, 0.0, self.gripper.max_width)
        T_rel0 = invert(self._pose(hand)) @ self._pose(body)
        pb.setJointMotorControlArray(hand, joints, pb.POSITION_CONTROL, targetPositions=[0.0, 0.0],
                                     forces=[cfg.finger_force] * 2, positionGains=[0.05] * 2, **kw)
        for _ in range(int(cfg.close_seconds / DT)):
            pb.stepSimulation(**kw)
        T_rel1 = invert(self._pose(hand)) @ self._pose(body)
        close_lin, close_ang = _relative_motion(T_rel0, T_rel1)
        pb.setGravity(0, 0, -cfg.gravity, **kw)
        T0 = T_obj_grasp.copy()
        steps = int(cfg.shake_cycles / cfg.shake_frequency / DT)
        for axis in (0, 1):
            for k in range(steps):
                T = T0.copy()
                T[:3, 3] += T0[:3, axis] * cfg.shake_amplitude * np.sin(2 * np.pi * cfg.shake_frequency * k * DT)
                self._move(fix, T)
                pb.stepSimulation(**kw)
        n_lift = int(cfg.lift_seconds / DT)
        for k in range(1, n_lift + 1):
            T = T0.copy()
            T[2, 3] += cfg.lift_height * k / n_lift
            self._move(fix, T)
            pb.stepSimulation(**kw)
        for _ in range(24):
            pb.stepSimulation(**kw)
        T_rel2 = invert(self._pose(hand)) @ self._pose(body)
        shake_lin, shake_ang = _relative_motion(T_rel1, T_rel2)
        width = float(sum(s[0] for s in pb.getJointStates(hand, joints, **kw)))
        touching = {c[3] for c in pb.getContactPoints(hand, body, **kw)}  # link indices on the hand
        held = set(joints) <= touching and width > 0.001
        return GraspTestResult(held, False, close_lin, close_ang, shake_lin, shake_ang, width)
