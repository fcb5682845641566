"""The simulated workcell of a pick trial: table, support (pedestal), bin, robot, object.

The robot base frame is the world frame; the table top is z = 0. The object is dropped
onto the support in a random orientation and settles into a random stable pose.

Example::

    cell = Workcell(load_robot("fr3"))
    cell.place_object(resolve_object("cylinder_can"), np.random.default_rng(3))
"""

from __future__ import annotations

import os
import numpy as np
import pybullet as pb
from scipy.spatial.transform import Rotation

from graspapp.errors import GraspAppError
from graspapp.geometry.se3 import make_pose, pose_from_pos_quat
from graspapp.robots import Box, RobotSpec, workcell_boxes
from graspapp.sim.objects import ObjectSpec, com_link_pose, spawn_object

SIM_DT = 1.0 / 240.0
TRACE_STEPS = 4   # sim steps between two samples of the executed trace (60 Hz)
SOLVER_ITERATIONS = 150  # grasp contacts converge slowly below ~150 PGS iterations (measured: docs/experiments.md)


class Workcell:
    def __init__(self, robot: RobotSpec, gui: bool = False):
        self.robot = robot
        if gui and not os.environ.get("DISPLAY"):
            raise GraspAppError("--gui needs a display, but DISPLAY is not set; run without --gui (headless)")
        self.client = pb.connect(pb.GUI if gui else pb.DIRECT)
        kw = self.kw = dict(physicsClientId=self.client)
        pb.setGravity(0, 0, -9.81, **kw)
        pb.setPhysicsEngineParameter(fixedTimeStep=SIM_DT, numSolverIterations=SOLVER_ITERATIONS, **kw)
        self.boxes = workcell_boxes(robot.workcell)
        self.static_bodies = {b.name: self._static_box(b) for b in self.boxes}
        self.robot_body = pb.loadURDF(str(robot.resolved_urdf()), [0, 0, 0], [0, 0, 0, 1], useFixedBase=True,
                                      flags=pb.URDF_USE_INERTIA_FROM_FILE, **kw)
        self.joint_index = {pb.getJointInfo(self.robot_body, j, **kw)[1].decode(): j
                            for j in range(pb.getNumJoints(self.robot_body, **kw))}
        self.link_index = {pb.getJointInfo(self.robot_body, j, **kw)[12].decode(): j
                           for j in range(pb.getNumJoints(self.robot_body, **kw))}
        self.arm_ids = [self.joint_index[n] for n in robot.arm_joints]
        self.arm_forces = [pb.getJointInfo(self.robot_body, j, **kw)[10] * 2 for j in self.arm_ids]
        # The arm waits at home while objects are dropped: at the URDF's zero angles the
        # UR10e's arm lies stretched out over the support, and an object dropped on it would
        # rest on the arm and fall once the arm moved.
        self.reset_arm(robot.home)
        self.object_body: int | None = None
        self.object_spec: ObjectSpec | None = None
        # Set to [] to record, every TRACE_STEPS steps of a motion or a grip, a row of arm
        # joints, gripper width and the object's centre-of-mass pose (x, y, z, quaternion xyzw).
        self.trace: list[np.ndarray] | None = None
        self._traced = [self.joint_index[n] for n in (*robot.arm_joints, *robot.finger_joints)]

    def reset_arm(self, q) -> None:
        """Teleport the arm to ``q`` and hold it there (simulation only: trial setup)."""
        for j, v in zip(self.arm_ids, q):
            pb.resetJointState(self.robot_body, j, float(v), 0.0, **self.kw)
        self.hold_arm(q)

    def hold_arm(self, q) -> None:
        pb.setJointMotorControlArray(self.robot_body, self.arm_ids, pb.POSITION_CONTROL, targetPositions=list(q),
                                     targetVelocities=[0.0] * len(q), forces=self.arm_forces, **self.kw)

    def record(self) -> None:
        if self.trace is None:
            return
        q = [st[0] for st in pb.getJointStates(self.robot_body, self._traced, **self.kw)]
        D = len(self.robot.arm_joints)
        pos, quat = (pb.getBasePositionAndOrientation(self.object_body, **self.kw) if self.object_body is not None
                     else ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)))
        self.trace.append(np.r_[q[:D], sum(q[D:]), pos, quat])

    # -- layout -------------------------------------------------------------------------
    def _static_box(self, box: Box) -> int:
        half = [s / 2 for s in box.size]
        color = {"table": (0.75, 0.72, 0.68, 1), "support": (0.35, 0.35, 0.4, 1)}.get(box.name, (0.2, 0.35, 0.6, 1))
        col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, **self.kw)
        vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=half, rgbaColor=color, **self.kw)
        body = pb.createMultiBody(0, col, vis, box.T_world_box[:3, 3].tolist(), [0, 0, 0, 1], **self.kw)
        pb.changeDynamics(body, -1, lateralFriction=0.8, **self.kw)
        return body

    @property
    def support_top(self) -> float:
        return self.robot.workcell.support_top

    @property
    def support_center(self) -> np.ndarray:
        return self.robot.workcell.support_center

    @property
    def place_position(self) -> np.ndarray:
        return self.robot.workcell.place_position

    # -- object -------------------------------------------------------------------------
    def place_object(self, spec: ObjectSpec, rng: np.random.Generator, tries: int = 8) -> np.ndarray:
        """Drop ``spec`` on the support in a random orientation, random yaw and offset;
        returns the settled T_world_obj."""
        self.remove_object()
        for _ in range(tries):
            R = Rotation.random(random_state=int(rng.integers(2**31)))
            offset = rng.uniform(-0.015, 0.015, size=2)
            pos = self.support_center + np.r_[offset, 0.12]
            self.object_body = spawn_object(self.client, spec, make_pose(R.as_matrix(), pos))
            self.object_spec = spec
            lo, _ = pb.getAABB(self.object_body, **self.kw)
            pb.resetBasePositionAndOrientation(self.object_body, pos - [0, 0, lo[2] - self.support_top - 0.005],
                                               R.as_quat(), **self.kw)
            if self.settle() and self.object_on_support():
                return self.object_pose()
            self.remove_object()
        raise GraspAppError(f"object '{spec.name}' does not rest on the {self.robot.workcell.support_size[:2]} m "
                            f"support in {tries} drops; it may be too large or unstable")

    def remove_object(self) -> None:
        if self.object_body is not None:
            pb.removeBody(self.object_body, **self.kw)
            self.object_body = None

    def settle(self, max_seconds: float = 4.0) -> bool:
        still = 0
        for _ in range(int(max_seconds / SIM_DT)):
            pb.stepSimulation(**self.kw)
            v, w = pb.getBaseVelocity(self.object_body, **self.kw)
            still = still + 1 if np.linalg.norm(v) < 2e-3 and np.linalg.norm(w) < 2e-2 else 0
            if still > 48:
                return True
        return False

    def object_com_pose(self) -> np.ndarray:
        """T_world_com: the object's centre-of-mass frame (PyBullet's base frame)."""
        return pose_from_pos_quat(*pb.getBasePositionAndOrientation(self.object_body, **self.kw))

    def object_pose(self) -> np.ndarray:
        """T_world_obj of the object's mesh (link) frame (PyBullet reports the centre-of-mass frame)."""
        return self.object_com_pose() @ com_link_pose(self.client, self.object_body)

    def _touches(self, name: str) -> bool:
        return bool(pb.getContactPoints(self.object_body, self.static_bodies[name], **self.kw))

    def object_on_support(self) -> bool:
        """Resting on the support and not touching the table (contacts, not AABBs: a
        compound's AABB in PyBullet is loose once rotated)."""
        return self._touches("support") and not self._touches("table")

    def object_in_bin(self) -> bool:
        """The object's centre of mass is inside the bin's walls, below their top, and the
        object touches nothing but the bin."""
        c = np.array(pb.getBasePositionAndOrientation(self.object_body, **self.kw)[0])
        lo, hi, _, wall = self.robot.workcell.bin_inside
        inside = (lo < c[:2]) & (c[:2] < hi)
        return bool(np.all(inside) and c[2] < wall and not self._touches("table") and not self._touches("support"))

    def close(self) -> None:
        if pb.isConnected(self.client):
            pb.disconnect(self.client)
