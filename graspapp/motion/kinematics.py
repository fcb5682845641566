"""Forward and inverse kinematics of a robot of ``robots/`` with Pinocchio.

The finger joints are locked (at the open width) so the model has exactly the arm joints,
in the order of ``RobotSpec.arm_joints``. Poses are in the robot base (= world) frame.

Example::

    kin = Kinematics(load_robot("fr3"))
    T_world_grasp = kin.fk(kin.robot.home, kin.robot.tool_frame)
    q = kin.ik(T_world_grasp, kin.robot.tool_frame, seed=kin.robot.home)
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

from graspapp.errors import GraspAppError
from graspapp.robots import RobotSpec, package_share_dir


class Kinematics:
    def __init__(self, robot: RobotSpec, finger_position: float | None = None):
        self.robot = robot
        full, geom = pin.buildModelsFromUrdf(str(robot.urdf_path), package_dirs=[str(package_share_dir())],
                                             geometry_types=[pin.GeometryType.COLLISION])
        finger = robot.gripper.max_width / 2 if finger_position is None else finger_position
        self.finger_position = finger   # m each finger joint is locked at (half the opening)
        q_ref = pin.neutral(full)
        lock = []
        for name in robot.finger_joints:
            jid = full.getJointId(name)
            q_ref[full.joints[jid].idx_q] = finger
            lock.append(jid)
        self.model, self.geom_model = pin.buildReducedModel(full, geom, lock, q_ref)
        names = [self.model.names[i] for i in range(1, self.model.njoints)]
        if tuple(names) != tuple(robot.arm_joints):
            raise GraspAppError(f"{robot.name}: URDF arm joints {names} do not match robot file {list(robot.arm_joints)}")
        self.data = self.model.createData()
        self.lower = self.model.lowerPositionLimit.copy()
        self.upper = self.model.upperPositionLimit.copy()
        # Sampling range for IK restarts and planning (inside the hardware limits).
        self.sample_lower = self.lower if robot.planning_lower is None else np.maximum(self.lower, robot.planning_lower)
        self.sample_upper = self.upper if robot.planning_upper is None else np.minimum(self.upper, robot.planning_upper)
        self._frame_ids: dict[str, int] = {}

    def frame_id(self, frame: str) -> int:
        if frame not in self._frame_ids:
            if not self.model.existFrame(frame):
                raise GraspAppError(f"frame '{frame}' is not in the {self.robot.name} model")
            self._frame_ids[frame] = self.model.getFrameId(frame)
        return self._frame_ids[frame]

    def fk(self, q: np.ndarray, frame: str) -> np.ndarray:
        """T_world_frame (4, 4) at joint configuration ``q`` (D,)."""
        fid = self.frame_id(frame)
        pin.forwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        return pin.updateFramePlacement(self.model, self.data, fid).homogeneous.copy()

    def within_limits(self, q: np.ndarray, tol: float = 1e-9) -> bool:
        return bool(np.all(q >= self.lower - tol) and np.all(q <= self.upper + tol))

    def ik(self, T_world_target: np.ndarray, frame: str, seed: np.ndarray, *,
           rng: np.random.Generator | None = None, restarts: int = 10, max_iters: int = 150,
           tol_pos: float = 1e-4, tol_rot: float = 1e-3,
           accept: Callable[[np.ndarray], bool] | None = None) -> np.ndarray | None:
        """Joint configuration placing ``frame`` at ``T_world_target``, or None.

        Damped least squares on the local log6 error from ``seed``, then from up to
        ``restarts`` random configurations; ``accept(q)`` (e.g. collision-free) must hold.
        """
        fid = self.frame_id(frame)
        target = pin.SE3(T_world_target[:3, :3].copy(), T_world_target[:3, 3].copy())
        rng = rng or np.random.default_rng(0)
        for attempt in range(restarts + 1):
            q = np.asarray(seed, dtype=float).copy() if attempt == 0 else \
                rng.uniform(self.sample_lower, self.sample_upper)
            q = self._solve(q, fid, target, max_iters, tol_pos, tol_rot)
            if q is not None and (accept is None or accept(q)):
                return q
        return None

    def _solve(self, q, fid, target, max_iters, tol_pos, tol_rot, damping=1e-4):
        model, data = self.model, self.data
        for _ in range(max_iters):
            pin.forwardKinematics(model, data, q)
            current = pin.updateFramePlacement(model, data, fid)
            err = pin.log6(current.actInv(target)).vector  # in the local frame
            if np.linalg.norm(err[:3]) < tol_pos and np.linalg.norm(err[3:]) < tol_rot:
                if self.within_limits(q):
                    return q
                return None
            J = pin.computeFrameJacobian(model, data, q, fid, pin.ReferenceFrame.LOCAL)
            J = pin.Jlog6(current.actInv(target)) @ J
            dq = J.T @ np.linalg.solve(J @ J.T + damping * np.eye(6), err)
            step = np.linalg.norm(dq)
            if step > 0.5:
                dq *= 0.5 / step
            q = pin.integrate(model, q, dq)
            q = np.clip(q, self.lower, self.upper)
        return None
