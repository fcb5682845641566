"""The PyBullet adapter: the simulated FR3 / UR10e cell behind the hardware interface.

The arm tracks trajectories with position control at the simulation rate; unexpected
contact of the arm with the workcell (or of a non-finger link with the object) stops the
motion as a real arm's protective stop would; the object held in the closed fingers and
touching nothing else may rest on the hand (a force inside the payload, no joint sees it).
The fingers are coupled (gear constraint, as the real hands' rack) and squeeze with force
control.

Example::

    with PyBulletHardware(cell, SafetyLimits.for_robot(robot, kin)) as hw:
        hw.arm.execute(traj)
"""

from __future__ import annotations

import numpy as np
import pybullet as pb

from graspapp.geometry.se3 import pose_from_pos_quat
from graspapp.hardware.base import Arm, Camera, Gripper, GripperState, MotionResult, RGBDFrame, RobotHardware
from graspapp.hardware.safety import SafetyLimits
from graspapp.sim.camera import render
from graspapp.sim.scene import SIM_DT, TRACE_STEPS, Workcell
from graspapp.types import JointTrajectory

TRACKING_LIMIT = 0.08  # rad: beyond this the arm is blocked (a real arm would fault)
SETTLE_LIMIT = 0.015   # rad: a motion that ends farther than this from its goal was blocked
CONTACT_FORCE = 2.0    # N: contact above this between arm and workcell is a collision


class PyBulletArm(Arm):
    def __init__(self, cell: Workcell, safety: SafetyLimits):
        super().__init__(safety)
        self.cell = cell
        self.joint_names = cell.robot.arm_joints
        self.ids = cell.arm_ids
        self.kw = cell.kw
        self.forces = cell.arm_forces
        fingers = {cell.joint_index[n] for n in cell.robot.finger_joints}
        self._finger_links = fingers  # link index == joint index in PyBullet
        self._base_links = {-1, 0} if cell.robot.name == "fr3" else {-1}
        self._hand_links = set()      # fixed to the flange (hand, camera): see _collision
        for j in range(self.ids[-1] + 1, pb.getNumJoints(cell.robot_body, **self.kw)):
            info = pb.getJointInfo(cell.robot_body, j, **self.kw)
            if info[2] == pb.JOINT_FIXED and info[16] in {self.ids[-1], *self._hand_links}:
                self._hand_links.add(j)
        self.gripper: PyBulletGripper | None = None   # set by PyBulletHardware

    def reset(self, q: np.ndarray) -> None:
        """Teleport to ``q`` (simulation only: trial setup)."""
        self.cell.reset_arm(q)

    def _hold(self, q) -> None:
        self.cell.hold_arm(q)

    def read_joints(self) -> np.ndarray:
        return np.array([s[0] for s in pb.getJointStates(self.cell.robot_body, self.ids, **self.kw)])

    def _collision(self) -> str | None:
        cell, body = self.cell, self.cell.robot_body
        for name, other in cell.static_bodies.items():
            for c in pb.getContactPoints(body, other, **self.kw):
                if c[3] not in self._base_links and c[9] > CONTACT_FORCE:
                    return f"link {c[3]} hit {name} ({c[9]:.1f} N)"
        if cell.object_body is not None:
            contacts = pb.getContactPoints(body, cell.object_body, **self.kw)
            for c in contacts:
                if c[3] in self._finger_links or c[9] <= CONTACT_FORCE:
                    continue
                if c[3] in self._hand_links and self._carried(contacts):
                    continue
                return f"link {c[3]} hit the object ({c[9]:.1f} N)"
        return None

    def _carried(self, contacts) -> bool:
        """The object hangs in the closed fingers and touches nothing else of the cell: its
        push on the hand or the camera on it is then a force inside the flange's payload,
        which no joint torque sees (a real arm makes no protective stop)."""
        cell = self.cell
        return (self.gripper is not None and self.gripper.closed and self.gripper.both_touch(contacts)
                and all(c[2] == cell.robot_body for c in pb.getContactPoints(cell.object_body, **self.kw)))

    def _execute(self, traj: JointTrajectory) -> MotionResult:
        t_end = traj.duration
        times = np.arange(0.0, t_end + SIM_DT, SIM_DT)
        src_t = np.arange(len(traj.positions)) * traj.dt
        pos = np.stack([np.interp(times, src_t, traj.positions[:, j]) for j in range(len(self.ids))], axis=1)
        vel = np.stack([np.interp(times, src_t, traj.velocities[:, j]) for j in range(len(self.ids))], axis=1)
        for k in range(len(times)):
            pb.setJointMotorControlArray(self.cell.robot_body, self.ids, pb.POSITION_CONTROL,
                                         targetPositions=pos[k].tolist(), targetVelocities=vel[k].tolist(),
                                         forces=self.forces, positionGains=[0.3] * len(self.ids),
                                         velocityGains=[1.0] * len(self.ids), **self.kw)
            pb.stepSimulation(**self.kw)
            if k % TRACE_STEPS == 0:
                self.cell.record()
            if k % 4 == 0:
                hit = self._collision()
                if hit:
                    self._hold(self.read_joints())
                    return MotionResult("collision", k * SIM_DT, hit)
                err = np.abs(self.read_joints() - pos[k]).max()
                if err > TRACKING_LIMIT:
                    self._hold(self.read_joints())
                    return MotionResult("tracking_error", k * SIM_DT, f"{err:.3f} rad behind")
        self._hold(pos[-1])
        for _ in range(24):  # settle on the final point
            pb.stepSimulation(**self.kw)
        err = np.abs(self.read_joints() - pos[-1]).max()
        if err > SETTLE_LIMIT:  # blocked short of the goal by something in the way
            return MotionResult("tracking_error", t_end, f"stopped {err:.3f} rad short of the goal")
        return MotionResult("ok", t_end)

    def stop(self) -> None:
        self._hold(self.read_joints())


class PyBulletGripper(Gripper):
    def __init__(self, cell: Workcell, safety: SafetyLimits):
        super().__init__(safety)
        self.cell = cell
        self.kw = cell.kw
        self.spec = cell.robot.gripper
        self.max_width = self.spec.max_width
        self.ids = [cell.joint_index[n] for n in cell.robot.finger_joints]
        self.closed = False              # last commanded to grasp (not to a width)
        body = cell.robot_body
        c = pb.createConstraint(body, self.ids[0], body, self.ids[1], pb.JOINT_GEAR, [1, 0, 0], [0, 0, 0], [0, 0, 0],
                                **self.kw)
        pb.changeConstraint(c, gearRatio=-1, erp=0.1, maxForce=100, **self.kw)
        for j in self.ids:
            pb.changeDynamics(body, j, lateralFriction=self.spec.pad_friction, spinningFriction=1e-3,
                              frictionAnchor=True, **self.kw)

    def reset(self, width: float) -> None:
        for j in self.ids:
            pb.resetJointState(self.cell.robot_body, j, width / 2, 0.0, **self.kw)
        self.closed = False
        self._command(width, 20.0)

    def _command(self, width: float, force: float) -> None:
        """Each finger to width / 2, pushing with up to ``force`` N."""
        pb.setJointMotorControlArray(self.cell.robot_body, self.ids, pb.POSITION_CONTROL,
                                     targetPositions=[width / 2] * 2, forces=[force] * 2,
                                     positionGains=[0.05] * 2, **self.kw)

    def _run(self, target: float, max_seconds: float = 1.5) -> None:
        """Step until the fingers reach ``target`` width or stall (on an object) after moving."""
        still, moved = 0, False
        for k in range(int(max_seconds / SIM_DT)):
            pb.stepSimulation(**self.kw)
            if k % TRACE_STEPS == 0:
                self.cell.record()
            states = pb.getJointStates(self.cell.robot_body, self.ids, **self.kw)
            v = max(abs(st[1]) for st in states)
            moved |= v > 5e-3
            if abs(sum(st[0] for st in states) - target) < 5e-4:
                break
            still = still + 1 if (moved and v < 1e-3) else 0
            if still > 24:
                break

    def _move(self, width: float, speed: float) -> GripperState:
        width = float(np.clip(width, 0.0, self.max_width))
        self.closed = False
        self._command(width, 20.0)
        self._run(width)
        return self.state()

    def _grasp(self, width: float, force: float, speed: float) -> GripperState:
        target = max(0.0, width - 0.01)  # aim past the object so the force builds up
        self.closed = True
        self._command(target, force)
        self._run(target, max_seconds=3.0)
        return self.state()

    def state(self) -> GripperState:
        """Holding: stopped open by more than 1 mm, with both finger links touching the object."""
        w = float(sum(s[0] for s in pb.getJointStates(self.cell.robot_body, self.ids, **self.kw)))
        body = self.cell.object_body
        contacts = [] if body is None else pb.getContactPoints(self.cell.robot_body, body, **self.kw)
        return GripperState(width=w, holding=w > 0.001 and self.both_touch(contacts))

    def both_touch(self, contacts) -> bool:
        """Both finger links are among the links of A in ``contacts`` (pb.getContactPoints rows)."""
        return set(self.ids) <= {c[3] for c in contacts}


class PyBulletCamera(Camera):
    def __init__(self, cell: Workcell, rng: np.random.Generator | None):
        self.cell = cell
        self.rng = rng
        self.link = cell.link_index[cell.robot.camera_frame]

    def pose(self) -> np.ndarray:
        s = pb.getLinkState(self.cell.robot_body, self.link, computeForwardKinematics=True, **self.cell.kw)
        return pose_from_pos_quat(s[4], s[5])

    def capture(self) -> RGBDFrame:
        return render(self.cell.client, self.pose(), self.cell.robot.camera, self.rng)


class PyBulletHardware(RobotHardware):
    """The simulated cell as hardware. ``depth_noise_rng`` None renders noiseless depth."""

    def __init__(self, cell: Workcell, safety: SafetyLimits, depth_noise_rng: np.random.Generator | None = None):
        self.cell = cell
        self.arm = PyBulletArm(cell, safety)
        self.gripper = PyBulletGripper(cell, safety)
        self.arm.gripper = self.gripper
        self.camera = PyBulletCamera(cell, depth_noise_rng)

    def connect(self) -> None:
        if not pb.isConnected(self.cell.client):
            raise RuntimeError("the PyBullet workcell is closed")

    def disconnect(self) -> None:
        self.arm._hold(self.arm.read_joints())
