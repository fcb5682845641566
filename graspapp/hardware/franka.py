"""The Franka FR3 adapter on franky-control (libfranka 0.21, robot protocol v10):
``pip install 'graspapp[franka]'``.

Motion: each Ruckig-timed ``JointTrajectory`` becomes one ``franky.JointWaypointMotion``,
a waypoint every ``waypoint_period`` s carrying the planned position and velocity, under a
relative dynamics factor just above what the plan needs of franky's own limits (its
velocity, acceleration and jerk limits, read from the robot: 2.175 rad/s on joints 1-4),
so franky cannot run much faster than planned (measured on franky-sim: a 0.83 s plan ran in
0.87 s). Why waypoints and not streaming: the whole path goes to franky's C++ 1 kHz
loop at once, so no Python runs inside the real-time loop (a Python stream at 1 kHz drops
packets under load, and libfranka aborts on a missed cycle), and franky's own Ruckig keeps
every segment jerk-limited between the planned states. The motion runs asynchronously so
the adapter samples the joints (100 Hz) while it runs: the tracking error against the plan
is reported with every motion.

Errors: a libfranka ``ControlException`` (a reflex: collision, joint limit, velocity
discontinuity, ...) ends the motion as ``MotionResult("reflex")`` with libfranka's message;
a motion refused because the arm is still in reflex mode is ``"reflex"`` too;
``recover()`` runs ``recover_from_errors``. A lost connection is ``"connection_lost"``.

Real time: libfranka needs a PREEMPT_RT kernel and refuses to run without one. ``realtime``
is explicit: True (enforce, for a real arm) or False (ignore, for a simulator on
127.0.0.1); nothing decides it silently.

Example::

    hw = FrankaHardware("172.16.0.2", safety, camera, realtime=True, joint_names=robot.arm_joints)
    with hw:
        hw.arm.execute(trajectory)
"""

from __future__ import annotations

import logging
import time

import numpy as np

from graspapp.hardware.base import (Arm, Camera, Gripper, GripperState, HardwareError, MotionResult, RobotHardware,
                                    driver, first_line, tracking_error)
from graspapp.hardware.safety import SafetyLimits
from graspapp.types import JointTrajectory

log = logging.getLogger(__name__)

WAYPOINT_PERIOD = 0.05   # s between waypoints handed to franky
SETTLE_TOLERANCE = 0.04  # rad: farther than this from the goal after a motion is a tracking error
POLL_PERIOD = 0.01       # s between joint reads while a motion runs
MIN_HELD_WIDTH = 0.003   # m: fingers stopped wider than this after a grasp hold something
DYNAMICS_MARGIN = 1.1    # franky's dynamics factor over what the plan needs


def _franky():
    return driver("franky", "the FR3 adapter", "franky-control", "franka")


class FrankaArm(Arm):
    def __init__(self, robot, safety: SafetyLimits, joint_names: tuple[str, ...],
                 waypoint_period: float = WAYPOINT_PERIOD):
        super().__init__(safety)
        self.robot, self.joint_names, self.waypoint_period = robot, tuple(joint_names), waypoint_period
        self.last_tracking: dict = {}

    def read_joints(self) -> np.ndarray:
        return np.array(self.robot.current_joint_positions, dtype=float)

    def waypoints(self, traj: JointTrajectory) -> list:
        """franky waypoints every ``waypoint_period`` s along ``traj`` (its last sample at rest)."""
        f = _franky()
        step = max(1, int(round(self.waypoint_period / traj.dt)))
        last = len(traj.positions) - 1
        return [f.JointWaypoint(f.JointState(traj.positions[k], traj.velocities[k] if k < last else
                                             np.zeros(len(self.joint_names))))
                for k in [*range(step, last, step), last]]

    def dynamics_factor(self, traj: JointTrajectory) -> float:
        """The smallest factor of franky's limits the plan needs, with a 10 % margin."""
        r = self.robot
        need = max(float((np.abs(x) / np.asarray(lim.get())).max()) for x, lim in (
            (traj.velocities, r.joint_velocity_limit), (traj.accelerations, r.joint_acceleration_limit)))
        return float(np.clip(need * DYNAMICS_MARGIN, 0.01, 1.0))

    def _execute(self, traj: JointTrajectory) -> MotionResult:
        f = _franky()
        motion = f.JointWaypointMotion(self.waypoints(traj),
                                       relative_dynamics_factor=f.RelativeDynamicsFactor(self.dynamics_factor(traj)))
        t0 = time.monotonic()
        samples = []
        try:
            self.robot.move(motion, asynchronous=True)
            while not self.robot.join_motion(timeout=POLL_PERIOD):  # raises what the motion raised
                samples.append((time.monotonic() - t0, self.read_joints()))
        except f.ControlException as e:
            return MotionResult("reflex", time.monotonic() - t0, first_line(e))
        except f.CommandException as e:  # refused before it started: the arm is still in reflex (or another) mode
            return MotionResult("reflex", time.monotonic() - t0, f"{first_line(e)}; run recover() first")
        except f.NetworkException as e:
            return MotionResult("connection_lost", time.monotonic() - t0, first_line(e))
        except RuntimeError as e:  # franky's own motion generator (Ruckig) refused the waypoints
            return MotionResult("reflex", time.monotonic() - t0, f"franky motion generator: {first_line(e)}")
        duration = time.monotonic() - t0
        self.last_tracking = tracking_error(traj, samples, duration)
        err = self.settle(traj.positions[-1], period=POLL_PERIOD)
        if err > SETTLE_TOLERANCE:
            return MotionResult("tracking_error", duration, f"stopped {err:.3f} rad short of the goal",
                                self.last_tracking)
        return MotionResult("ok", duration, tracking=self.last_tracking)

    def stop(self) -> None:
        try:
            self.robot.stop()
        except Exception as e:  # a stop must never raise over the error that caused it
            log.warning("FR3 stop: %s", first_line(e))

    def recover(self) -> None:
        if self.robot.has_errors and not self.robot.recover_from_errors():
            raise HardwareError("the FR3 did not recover from its errors; check Desk (joints unlocked, "
                                "FCI active, no E-stop), then retry")


class FrankaGripper(Gripper):
    """The Franka hand through ``franky.Gripper`` (move, grasp with force, width, is_grasped)."""

    def __init__(self, gripper, safety: SafetyLimits, max_width: float):
        super().__init__(safety)
        self.g, self.max_width = gripper, max_width

    def _move(self, width: float, speed: float) -> GripperState:
        if not self.g.move(float(width), float(speed)):
            raise HardwareError(f"the Franka hand refused to move to {width:.3f} m")
        return self.state()

    def _grasp(self, width: float, force: float, speed: float) -> GripperState:
        # close to ``width`` (0: fully) and squeeze; libfranka's own "grasped" range takes any
        # stop between closed and open, and ``state`` tells an object from empty fingers
        self.g.grasp(float(width), float(speed), float(force), epsilon_inner=0.005, epsilon_outer=self.max_width)
        return self.state()

    def state(self) -> GripperState:
        """Holding: the hand reports a grasp and the fingers stopped more than 3 mm apart
        (closed on nothing they read 0-2 mm)."""
        w = float(self.g.width)
        return GripperState(w, bool(self.g.is_grasped) and w > MIN_HELD_WIDTH)


class FrankaHardware(RobotHardware):
    """An FR3 with the Franka hand at ``host``, a camera, and the safety limits. ``connect``
    reads the robot's state first: nothing moves without a successful state read."""

    def __init__(self, host: str, safety: SafetyLimits, camera: Camera | None, *, realtime: bool,
                 joint_names: tuple[str, ...], max_width: float = 0.08):
        self.host, self.safety, self.camera, self.realtime = host, safety, camera, realtime
        self.joint_names, self.max_width = tuple(joint_names), max_width
        self.arm: FrankaArm | None = None
        self.gripper: FrankaGripper | None = None

    def connect(self) -> None:
        f = _franky()
        rt = f.RealtimeConfig.Enforce if self.realtime else f.RealtimeConfig.Ignore
        try:
            robot = f.Robot(self.host, realtime_config=rt)
            q = np.array(robot.current_joint_positions, dtype=float)
            gripper = f.Gripper(self.host)
        except f.RealtimeException as e:
            raise HardwareError(f"{first_line(e)}: run on a PREEMPT_RT kernel, or pass --no-realtime for a "
                                "simulator") from None
        except f.Exception as e:
            raise HardwareError(f"cannot reach the FR3 at {self.host}: {first_line(e)}; check the network, FCI "
                                "activation in Desk and the unlocked joints") from None
        if q.shape != (len(self.joint_names),) or not np.isfinite(q).all():
            raise HardwareError(f"the FR3 at {self.host} reported joints {q}; expected {len(self.joint_names)} finite "
                                "values")
        self.arm = FrankaArm(robot, self.safety, self.joint_names)
        self.gripper = FrankaGripper(gripper, self.safety, self.max_width)

    def disconnect(self) -> None:
        if self.arm is not None:
            self.arm.stop()
        self.arm = self.gripper = None  # franky closes the connections with the objects
