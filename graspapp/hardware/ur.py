"""The UR10e adapter on ur_rtde 1.6, with a Robotiq 2F-85 on its URCap socket:
``pip install 'graspapp[ur]'``.

Motion: each Ruckig-timed ``JointTrajectory`` is streamed with ``servoJ`` at
``SERVO_PERIOD`` (125 Hz), each sample the planned position at that time, paced by
``initPeriod`` / ``waitPeriod``, then ``servoStop``. Why streaming and not ``moveJ`` with a
path: a UR ``moveJ`` path is retimed by the controller's own trapezoidal profile and blend
radii, so the jerk-limited timing the planner checked (and the safety layer verified) would
not be what runs; ``servoJ`` is the controller's interface for externally timed joint
targets, and 125 Hz from Python keeps well inside its lookahead. Between samples the
adapter reads the safety fields through ``RTDEReceiveInterface``: a protective stop ends
the motion as ``MotionResult("protective_stop")``, an emergency stop as
``"emergency_stop"``, a dropped connection as ``"connection_lost"``.

Power and recovery go through the dashboard server (``DashboardClient``): ``connect``
refuses a robot that is not running unless ``power_on=True`` (then power on and brake
release, and wait for RUNNING); ``recover()`` unlocks a protective stop (the controller
allows it 5 s after the stop: the adapter waits that out), closes the safety pop-up and
re-uploads the control script.

The gripper: a Robotiq 2F-85 through the URCap's ASCII socket (port 63352: ``SET`` /
``GET`` of ACT, GTO, POS, SPE, FOR; STA, OBJ, POS, FLT read back). Position 0 is open
(85 mm) and 255 closed; every wait has a timeout.

Example::

    hw = URHardware("192.168.1.10", safety, camera, joint_names=robot.arm_joints)
    with hw:
        hw.arm.execute(trajectory)
"""

from __future__ import annotations

import logging
import socket
import time

import numpy as np

from graspapp.hardware.base import (Arm, Camera, Gripper, GripperState, HardwareError, MotionResult, RobotHardware,
                                    driver, first_line, tracking_error)
from graspapp.hardware.safety import SafetyLimits
from graspapp.types import JointTrajectory

log = logging.getLogger(__name__)

SERVO_PERIOD = 0.008     # s between servoJ targets (125 Hz)
SERVO_LOOKAHEAD = 0.1    # s: servoJ's smoothing horizon (0.03-0.2)
SERVO_GAIN = 300         # servoJ's proportional gain (100-2000)
SETTLE_TOLERANCE = 0.04  # rad: farther than this from the goal after a motion is a tracking error
UNLOCK_DELAY = 5.0       # s: the controller refuses to unlock a protective stop sooner
POWER_TIMEOUT = 30.0     # s: power on and brake release
ROBOTIQ_PORT = 63352
ROBOTIQ_TIMEOUT = 3.0    # s: any single gripper action
ROBOTIQ_FORCE = (20.0, 235.0)   # N: the 2F-85's grip force range, FOR 0..255


def _ur():
    return tuple(driver(m, "the UR10e adapter", "ur_rtde", "ur") for m in ("rtde_control", "rtde_receive",
                                                                           "dashboard_client"))


class URArm(Arm):
    def __init__(self, control, receive, dashboard, safety: SafetyLimits, joint_names: tuple[str, ...]):
        super().__init__(safety)
        self.c, self.r, self.dash, self.joint_names = control, receive, dashboard, tuple(joint_names)
        self.stopped_at: float | None = None
        self.last_tracking: dict = {}

    def read_joints(self) -> np.ndarray:
        return np.array(self.r.getActualQ(), dtype=float)

    def _safety_status(self) -> str | None:
        if not self.r.isConnected() or not self.c.isConnected():
            return "connection_lost"
        if self.r.isEmergencyStopped():
            return "emergency_stop"
        if self.r.isProtectiveStopped():
            self.stopped_at = self.stopped_at or time.monotonic()
            return "protective_stop"
        return None

    def _execute(self, traj: JointTrajectory) -> MotionResult:
        t_src = np.arange(len(traj.positions)) * traj.dt
        times = np.arange(0.0, traj.duration + 1e-9, SERVO_PERIOD)
        targets = np.stack([np.interp(times, t_src, traj.positions[:, j]) for j in range(traj.positions.shape[1])], 1)
        samples, t0 = [], time.monotonic()
        try:
            for q in [*targets, traj.positions[-1]]:
                tick = self.c.initPeriod()
                status = self._safety_status()
                if status:
                    return MotionResult(status, time.monotonic() - t0, self._why(status))
                if not self.c.servoJ(q.tolist(), 0.0, 0.0, SERVO_PERIOD, SERVO_LOOKAHEAD, SERVO_GAIN):
                    return self._refused(t0)
                samples.append((time.monotonic() - t0, self.read_joints()))
                self.c.waitPeriod(tick)
            self.c.servoStop()
        except RuntimeError as e:  # ur_rtde raises on a dropped socket
            return MotionResult("connection_lost", time.monotonic() - t0, first_line(e))
        duration = time.monotonic() - t0
        self.last_tracking = tracking_error(traj, samples, duration)
        err = self.settle(traj.positions[-1], period=SERVO_PERIOD)
        status = self._safety_status()
        if status:
            return MotionResult(status, duration, self._why(status), self.last_tracking)
        if err > SETTLE_TOLERANCE:
            return MotionResult("tracking_error", duration, f"stopped {err:.3f} rad short of the goal",
                                self.last_tracking)
        return MotionResult("ok", duration, tracking=self.last_tracking)

    def _refused(self, t0: float) -> MotionResult:
        """servoJ refused: the control script stopped. The safety fields come on the receive
        interface's own stream and may lag the refusal by a few packets: wait for them. A
        script that stopped with no stop reported (stopped on the pendant) ends the motion
        as a protective stop too: the recovery, re-uploading the script, is the same."""
        t_end = time.monotonic() + 0.25
        while (status := self._safety_status()) is None and time.monotonic() < t_end:
            time.sleep(SERVO_PERIOD)
        if status:
            return MotionResult(status, time.monotonic() - t0, self._why(status))
        return MotionResult("protective_stop", time.monotonic() - t0,
                            "the control script stopped with no safety stop reported (stopped on the pendant?)")

    def _why(self, status: str) -> str:
        return {"protective_stop": f"protective stop (safety mode {self.r.getSafetyMode()}, status bits "
                                   f"{self.r.getSafetyStatusBits()})",
                "emergency_stop": "emergency stop pressed", "connection_lost": "RTDE connection lost"}.get(status, "")

    def stop(self) -> None:
        try:
            if not self.c.isConnected():  # nothing to stop through; a command would block reconnecting
                log.warning("UR10e stop: the RTDE connection is lost; the arm holds its last servo target")
                return
            self.c.servoStop()
            self.c.stopJ(2.0)
        except Exception as e:  # a stop must never raise over the error that caused it
            log.warning("UR10e stop: %s", first_line(e))

    def recover(self) -> None:
        """Unlock a protective stop (waiting out the controller's 5 s), close the pop-up,
        re-upload the control script and wait for it to run."""
        if self.r.isEmergencyStopped():
            raise HardwareError("the UR10e is emergency-stopped: release the E-stop on the pendant, then retry")
        if self.r.isProtectiveStopped():
            wait = UNLOCK_DELAY + 0.2 - (time.monotonic() - (self.stopped_at or time.monotonic() - UNLOCK_DELAY))
            if wait > 0:
                time.sleep(wait)
            try:
                self.dash.closeSafetyPopup()
                self.dash.unlockProtectiveStop()
            except RuntimeError as e:
                raise HardwareError(f"the UR10e refused to unlock its protective stop: {first_line(e)}") from None
        self.stopped_at = None
        if not self.c.reuploadScript():
            raise HardwareError("could not re-upload the ur_rtde control script to the UR10e")
        t0 = time.monotonic()
        while not self.c.isProgramRunning():
            if time.monotonic() - t0 > 5.0:
                raise HardwareError("the ur_rtde control script did not start within 5 s; check the pendant "
                                    "(remote control mode, no pop-up)")
            time.sleep(0.01)


class RobotiqURCap:
    """A Robotiq gripper behind the URCap's socket: one ASCII command per line, each reply
    awaited with a timeout."""

    def __init__(self, host: str, port: int = ROBOTIQ_PORT, timeout: float = ROBOTIQ_TIMEOUT):
        self.timeout = timeout
        try:
            self.sock = socket.create_connection((host, port), timeout=timeout)
        except OSError as e:
            raise HardwareError(f"cannot reach the Robotiq URCap at {host}:{port}: {e}; is the URCap installed "
                                "and the gripper connected?") from None
        self.file = self.sock.makefile("rwb")

    def _ask(self, line: str) -> str:
        try:
            self.file.write((line + "\n").encode())
            self.file.flush()
            reply = self.file.readline().decode().strip()
        except OSError as e:
            raise HardwareError(f"Robotiq URCap: no reply to '{line}': {e}") from None
        if not reply:
            raise HardwareError(f"Robotiq URCap closed the connection at '{line}'")
        return reply

    def set(self, **values: int) -> None:
        reply = self._ask("SET " + " ".join(f"{k} {int(v)}" for k, v in values.items()))
        if reply != "ack":
            raise HardwareError(f"Robotiq URCap refused SET {values}: '{reply}'")

    def get(self, name: str) -> int:
        reply = self._ask(f"GET {name}")
        key, _, value = reply.partition(" ")
        if key != name or not value.strip().lstrip("-").isdigit():
            raise HardwareError(f"Robotiq URCap: unexpected reply '{reply}' to GET {name}")
        return int(value)

    def wait(self, name: str, done, what: str) -> int:
        t0 = time.monotonic()
        while not done(v := self.get(name)):
            if time.monotonic() - t0 > self.timeout:
                raise HardwareError(f"the Robotiq gripper did not {what} within {self.timeout:.0f} s ({name} {v})")
            time.sleep(0.01)
        return v

    def activate(self) -> None:
        if self.get("STA") != 3:
            self.set(ACT=1)
            self.wait("STA", lambda v: v == 3, "activate")
        if self.get("FLT"):
            raise HardwareError(f"the Robotiq gripper reports fault {self.get('FLT')}")

    def close(self) -> None:
        self.sock.close()


class RobotiqGripper(Gripper):
    """The 2F-85 as a graspapp ``Gripper``: widths in metres (0 .. 85 mm), force in N."""

    def __init__(self, urcap: RobotiqURCap, safety: SafetyLimits, max_width: float = 0.085):
        super().__init__(safety)
        self.u, self.max_width = urcap, max_width

    def pos(self, width: float) -> int:
        return int(round(np.clip(1.0 - width / self.max_width, 0.0, 1.0) * 255))

    def width(self, pos: int) -> float:
        return self.max_width * (1.0 - pos / 255)

    def _go(self, pos: int, speed: float, force: float) -> int:
        spe = int(round(np.clip(speed / 0.15, 0.0, 1.0) * 255))   # 2F-85: up to 150 mm/s
        lo, hi = ROBOTIQ_FORCE
        frc = int(round(np.clip((force - lo) / (hi - lo), 0.0, 1.0) * 255))
        self.u.set(POS=pos, SPE=spe, FOR=frc, GTO=1)
        return self.u.wait("OBJ", lambda v: v != 0, "finish moving")

    def _move(self, width: float, speed: float) -> GripperState:
        self._go(self.pos(width), speed, ROBOTIQ_FORCE[0])
        return self.state()

    def _grasp(self, width: float, force: float, speed: float) -> GripperState:
        self._go(self.pos(max(0.0, width - 0.01)), speed, force)  # aim past the object
        return self.state()

    def state(self) -> GripperState:
        """Holding: the gripper reports an object detected while closing (OBJ 2)."""
        return GripperState(self.width(self.u.get("POS")), self.u.get("OBJ") == 2)


class URHardware(RobotHardware):
    """A UR10e at ``host`` with a Robotiq 2F-85 on its URCap, a camera and the safety limits.
    ``connect`` reads the robot's mode, safety state and joints first: nothing moves
    without a successful state read."""

    def __init__(self, host: str, safety: SafetyLimits, camera: Camera | None, *, joint_names: tuple[str, ...],
                 max_width: float = 0.085, power_on: bool = False, gripper_port: int = ROBOTIQ_PORT):
        self.host, self.safety, self.camera, self.joint_names = host, safety, camera, tuple(joint_names)
        self.max_width, self.power_on, self.gripper_port = max_width, power_on, gripper_port
        self.arm: URArm | None = None
        self.gripper: RobotiqGripper | None = None
        self._urcap: RobotiqURCap | None = None

    def connect(self) -> None:
        rtde_control, rtde_receive, dashboard_client = _ur()
        try:
            dash = dashboard_client.DashboardClient(self.host)
            dash.connect()
            self._power(dash)
            receive = rtde_receive.RTDEReceiveInterface(self.host)
            q = np.array(receive.getActualQ(), dtype=float)
        except RuntimeError as e:
            raise HardwareError(f"cannot reach the UR10e at {self.host}: {first_line(e)}; check the network and "
                                "that the robot is in remote control mode") from None
        if q.shape != (len(self.joint_names),) or not np.isfinite(q).all():
            raise HardwareError(f"the UR10e at {self.host} reported joints {q}; expected {len(self.joint_names)} "
                                "finite values")
        if receive.isEmergencyStopped() or receive.isProtectiveStopped():
            raise HardwareError(f"the UR10e at {self.host} is {'emergency' if receive.isEmergencyStopped() else 'protectively'}"
                                "-stopped; inspect the cell, release it on the pendant, then retry")
        try:
            # uploads the control script; its initPeriod / waitPeriod pace at this frequency
            control = rtde_control.RTDEControlInterface(self.host, 1.0 / SERVO_PERIOD)
        except RuntimeError as e:
            raise HardwareError(f"the UR10e at {self.host} did not run the ur_rtde control script: {first_line(e)}") \
                from None
        self._urcap = RobotiqURCap(self.host, self.gripper_port)
        self._urcap.activate()
        self.arm = URArm(control, receive, dash, self.safety, self.joint_names)
        self.gripper = RobotiqGripper(self._urcap, self.safety, self.max_width)

    def _power(self, dash) -> None:
        mode = dash.robotmode()
        if "RUNNING" in mode:
            return
        if not self.power_on:
            raise HardwareError(f"the UR10e at {self.host} is not running ({mode.strip()}); power it on and release "
                                "the brakes on the pendant, or pass --power-on")
        dash.powerOn()
        t0 = time.monotonic()
        while "IDLE" not in (mode := dash.robotmode()) and "RUNNING" not in mode:
            if time.monotonic() - t0 > POWER_TIMEOUT:
                raise HardwareError(f"the UR10e did not power on within {POWER_TIMEOUT:.0f} s ({mode.strip()})")
            time.sleep(0.2)
        dash.brakeRelease()
        while "RUNNING" not in (mode := dash.robotmode()):
            if time.monotonic() - t0 > POWER_TIMEOUT:
                raise HardwareError(f"the UR10e did not release its brakes within {POWER_TIMEOUT:.0f} s "
                                    f"({mode.strip()})")
            time.sleep(0.2)

    def disconnect(self) -> None:
        if self.arm is not None:
            self.arm.stop()
            try:
                if self.arm.c.isConnected():
                    self.arm.c.stopScript()
                self.arm.c.disconnect()
                self.arm.r.disconnect()
                self.arm.dash.disconnect()
            except Exception as e:  # the controller may be gone already
                log.warning("UR10e disconnect: %s", first_line(e))
        if self._urcap is not None:
            self._urcap.close()
        self.arm = self.gripper = self._urcap = None
