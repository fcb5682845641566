"""The floating-gripper grasp test: the physics label of one grasp on one object.

Protocol (the paper's, as in SE(3)-DiffusionFields and ACRONYM): a free-floating gripper is
spawned at the grasp with its fingers open (any penetration at spawn is a failure), closes
with force, shakes along its X and Y axes, then lifts; the grasp succeeds if the object is
still between the finger pads. The world is built once per object and reset before each
test (bodies re-posed at rest, velocities, motors and cached contacts reset), so a result
depends on the grasp alone: the same grasps in another order give the same results, field
by field (tested). ACRONYM's object-motion measures are recorded: object motion relative
to the gripper during closing and during shaking.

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
from graspapp.sim.objects import (convex_decomposition, convex_parts_path, merged_mesh, parts_center_of_mass,
                                  read_convex_parts)

DT = 1.0 / 240.0


@dataclass(frozen=True)
class GraspTestConfig:
    """Every knob of the test; the defaults are the calibrated setting (see README)."""

    # Shorter phases and 60 solver iterations gave the same labels as 0.6 s / 2 x 2 cycles at
    # 2 Hz / 0.5 s / 150 iterations on 300 ACRONYM mug grasps, at a sixth of the cost.
    solver_iterations: int = 60
    finger_force: float = 40.0       # N per finger while closing and holding
    close_seconds: float = 0.3
    gravity: float = 9.81            # m/s^2 during shaking and lifting (0 = the paper's setting)
    shake_amplitude: float = 0.02    # m, along the gripper's X, then Y axis
    shake_frequency: float = 4.0     # Hz
    shake_cycles: int = 1            # per axis
    lift_height: float = 0.2         # m along world +z
    lift_seconds: float = 0.25
    spawn_clearance: float = 0.002   # m the open gripper must keep from the object at spawn
                                     # (negative: penetration tolerated)
    friction: float = 1.0            # object and pads (ACRONYM used 1.0)
    # Torsional friction about the contact normal (pads and object) and the object's rolling
    # friction, in m. 0 is Bullet's default: 1e-3 / 1e-4 (the test until 2026-12-13) let a
    # single contact point hold an object against turning, which FleX lets slip, and made
    # the test 1.27x slower. 0 kept FleX agreement (80.0 %, kappa 0.398 and 75.0 %, 0.336 on two
    # 4000-grasp samples, against 80.1 %, 0.375 and 74.5 %, 0.305) and 97 % of the labels.
    spinning_friction: float = 0.0
    rolling_friction: float = 0.0
    # Bullet's friction anchors stop contacts from drifting. With torsional friction 0, off
    # gave 79.2 %, kappa 0.400 and 75.2 %, 0.363 on the same two samples (see README).
    friction_anchor: bool = True
    cone_friction: bool = True       # Bullet's friction cone; False: its pyramid approximation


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

    @classmethod
    def from_record(cls, rec) -> "GraspObject":
        """The object of an ACRONYM record (``data.acronym.AcronymRecord``), its centre of
        mass computed from the mesh (uniform density, as ACRONYM assumed). The published
        ``object/com`` is not in the mesh frame: in 144 of the 197 shared files it is the
        mesh's centre of mass with the axes permuted, (z, x, y) in 134, and 47 match no
        permutation; using it put the knives' centre of mass up to 19 cm off the blade.
        A data-engine object with its convex parts beside the mesh (``<name>.parts.obj``) is
        tested on them, the geometry its labels were made with, not on a V-HACD of the mesh."""
        parts = convex_parts_path(rec.mesh_path)
        if parts.exists():
            com = parts_center_of_mass(read_convex_parts(parts)) * rec.scale
            return cls(parts, rec.scale, rec.mass, tuple(float(c) for c in com), merged_mesh(Path(rec.mesh_path)))
        return cls.from_mesh(rec.mesh_path, rec.scale, rec.mass)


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
        self.hand = None

    def close(self) -> None:
        if pb.isConnected(self.client):
            pb.disconnect(self.client)

    def __enter__(self) -> "GraspTester":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _build(self) -> None:
        """The world, built once per object: the object at the origin (mesh frame), the
        gripper, and a collision-free copy of the exact surface for the spawn check."""
        kw, cfg = self.kw, self.cfg
        pb.resetSimulation(**kw)
        pb.setPhysicsEngineParameter(fixedTimeStep=DT, numSolverIterations=cfg.solver_iterations,
                                     deterministicOverlappingPairs=1, enableConeFriction=int(cfg.cone_friction), **kw)
        s = [self.obj.scale] * 3
        col = pb.createCollisionShape(pb.GEOM_MESH, fileName=str(self.obj.collision_path), meshScale=s, **kw)
        # The mesh frame is the world frame; the base's inertial frame sits at the COM.
        self.body = pb.createMultiBody(self.obj.mass, col, -1, [0, 0, 0], [0, 0, 0, 1],
                                       baseInertialFramePosition=list(self.obj.com), **kw)
        self.body_start = pb.getBasePositionAndOrientation(self.body, **kw)
        pb.changeDynamics(self.body, -1, lateralFriction=cfg.friction, spinningFriction=cfg.spinning_friction,
                          rollingFriction=cfg.rolling_friction, **kw)
        self.surface = None
        if self.obj.surface_path is not None:
            scol = pb.createCollisionShape(pb.GEOM_MESH, fileName=str(self.obj.surface_path), meshScale=s,
                                           flags=pb.GEOM_FORCE_CONCAVE_TRIMESH, **kw)
            self.surface = pb.createMultiBody(0, scol, -1, [0, 0, 0], [0, 0, 0, 1], **kw)
            pb.setCollisionFilterGroupMask(self.surface, -1, 0, 0, **kw)  # queried, never simulated
        self.hand = pb.loadURDF(self.urdf, [0, 0, 1], [0, 0, 0, 1], useFixedBase=False, **kw)
        self.joints = [j for j in range(pb.getNumJoints(self.hand, **kw))
                       if pb.getJointInfo(self.hand, j, **kw)[2] == pb.JOINT_PRISMATIC]
        for j in self.joints:
            pb.changeDynamics(self.hand, j, lateralFriction=cfg.friction, spinningFriction=cfg.spinning_friction,
                              frictionAnchor=cfg.friction_anchor, **kw)
        links = range(-1, pb.getNumJoints(self.hand, **kw))
        self.query_links = self.joints + [k for k in links if k not in self.joints]  # spawn checks: fingers first
        gear = pb.createConstraint(self.hand, self.joints[0], self.hand, self.joints[1], pb.JOINT_GEAR, [1, 0, 0],
                                   [0, 0, 0], [0, 0, 0], **kw)
        pb.changeConstraint(gear, gearRatio=-1, erp=0.1, maxForce=100, **kw)
        self.fix = pb.createConstraint(self.hand, -1, -1, -1, pb.JOINT_FIXED, [0, 0, 0], [0, 0, 0], [0, 0, 1], **kw)

    def _world(self, T_obj_grasp: np.ndarray) -> tuple[np.ndarray, list[float]]:
        """Reset the world for one test: object at rest at the origin, gripper at the grasp
        with its fingers open, no gravity. Returns the grasp as (position, quaternion)."""
        if self.hand is None:
            self._build()
        kw = self.kw
        pb.setGravity(0, 0, 0, **kw)
        pb.resetBasePositionAndOrientation(self.body, *self.body_start, **kw)
        pb.resetBaseVelocity(self.body, [0, 0, 0], [0, 0, 0], **kw)
        # Away from the object first, so the contact points cached by the last test (they
        # warm-start the solver) are dropped: each result is then a function of the grasp
        # alone, in any order, on any worker (tested; before, 30 of 320 differed in order).
        pb.resetBasePositionAndOrientation(self.hand, [0, 0, 10], [0, 0, 0, 1], **kw)
        pb.performCollisionDetection(**kw)
        pos, quat = pose_to_pos_quat(T_obj_grasp)
        pb.resetBasePositionAndOrientation(self.hand, pos, quat, **kw)
        pb.resetBaseVelocity(self.hand, [0, 0, 0], [0, 0, 0], **kw)
        for j in self.joints:
            pb.resetJointState(self.hand, j, self.gripper.max_width / 2, 0.0, **kw)
        pb.setJointMotorControlArray(self.hand, self.joints, pb.POSITION_CONTROL,
                                     targetPositions=[self.gripper.max_width / 2] * 2,
                                     forces=[self.cfg.finger_force] * 2, **kw)
        quat = quat.tolist()
        pb.changeConstraint(self.fix, pos.tolist(), quat, maxForce=2000, **kw)
        return pos, quat

    def collides_at_spawn(self, T_obj_grasp: np.ndarray) -> bool:
        """Whether the open gripper at the grasp is closer than ``cfg.spawn_clearance`` to
        the object: the physics test's first check, cheap (no simulation), for filtering
        candidates."""
        self._world(T_obj_grasp)
        return self._collides()

    def _collides(self) -> bool:
        """The open gripper is closer than ``cfg.spawn_clearance`` (negative: deeper than
        that penetration) to the object's exact surface (its convex decomposition fills
        concavities a little). Measured on 10 families x 1000 candidates, same decisions
        as one query of the whole hand, 3.3x cheaper: each query reaches only the clearance,
        and the links are queried one at a time, the fingers first, stopping at the first
        that is too close (the palm's query costs 5-10x a finger's on concave meshes)."""
        clearance = self.cfg.spawn_clearance
        target = self.body if self.surface is None else self.surface
        for link in self.query_links:
            near = pb.getClosestPoints(target, self.hand, distance=max(clearance, 0.0) + 1e-4, linkIndexB=link, **self.kw)
            if min((c[8] for c in near), default=np.inf) < clearance:
                return True
        return False

    def _pose(self, body: int) -> np.ndarray:
        return pose_from_pos_quat(*pb.getBasePositionAndOrientation(body, **self.kw))

    def test(self, T_obj_grasp: np.ndarray) -> GraspTestResult:
        """Label one grasp (4, 4) given in the object's mesh frame (metres)."""
        cfg, kw = self.cfg, self.kw
        p0, quat = self._world(T_obj_grasp)  # the spawn pose, kept through shake and lift
        body, hand, joints, fix = self.body, self.hand, self.joints, self.fix
        if self._collides():
            return GraspTestResult(False, True, 0.0, 0.0, 0.0, 0.0, self.gripper.max_width)
        T_rel0 = invert(self._pose(hand)) @ self._pose(body)
        pb.setJointMotorControlArray(hand, joints, pb.POSITION_CONTROL, targetPositions=[0.0, 0.0],
                                     forces=[cfg.finger_force] * 2, positionGains=[0.05] * 2, **kw)
        for _ in range(int(cfg.close_seconds / DT)):
            pb.stepSimulation(**kw)
        T_rel1 = invert(self._pose(hand)) @ self._pose(body)
        close_lin, close_ang = _relative_motion(T_rel0, T_rel1)
        pb.setGravity(0, 0, -cfg.gravity, **kw)
        steps = int(cfg.shake_cycles / cfg.shake_frequency / DT)
        for axis in (0, 1):
            for k in range(steps):
                offset = T_obj_grasp[:3, axis] * cfg.shake_amplitude * np.sin(2 * np.pi * cfg.shake_frequency * k * DT)
                pb.changeConstraint(fix, (p0 + offset).tolist(), quat, maxForce=2000, **kw)
                pb.stepSimulation(**kw)
        n_lift = int(cfg.lift_seconds / DT)
        for k in range(1, n_lift + 1):
            pb.changeConstraint(fix, (p0 + [0.0, 0.0, cfg.lift_height * k / n_lift]).tolist(), quat, maxForce=2000,
                                **kw)
            pb.stepSimulation(**kw)
        for _ in range(24):
            pb.stepSimulation(**kw)
        T_rel2 = invert(self._pose(hand)) @ self._pose(body)
        shake_lin, shake_ang = _relative_motion(T_rel1, T_rel2)
        width = float(sum(s[0] for s in pb.getJointStates(hand, joints, **kw)))
        touching = {c[3] for c in pb.getContactPoints(hand, body, **kw)}  # link indices on the hand
        held = set(joints) <= touching  # both fingers on the object (thin blades close to ~0 width)
        return GraspTestResult(held, False, close_lin, close_ang, shake_lin, shake_ang, width)
