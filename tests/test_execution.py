"""The pick sequence against a test fake of the hardware interface (no simulator): the same
interface a real arm's adapter implements, with safety checked before any motion."""

import numpy as np
import pytest

from graspapp.execution import execute_pick
from graspapp.hardware import Arm, Camera, Gripper, GripperState, MotionResult, RobotHardware, SafetyError
from graspapp.hardware.safety import SafetyLimits
from graspapp.motion.pick_planner import PickPlan
from graspapp.types import JointTrajectory

D = 2


def line(a, b, n=5):
    q = np.linspace(a, b, n)
    return JointTrajectory(("j1", "j2"), 0.1, q, np.zeros_like(q), np.zeros_like(q))


class FakeArm(Arm):
    joint_names = ("j1", "j2")

    def __init__(self, safety, fail_on=None):
        super().__init__(safety)
        self.q = np.zeros(D)
        self.executed = []
        self.fail_on = fail_on

    def read_joints(self):
        return self.q.copy()

    def _execute(self, traj):
        self.executed.append(traj)
        if self.fail_on is not None and len(self.executed) == self.fail_on:
            return MotionResult("collision", 0.1, "fake contact")
        self.q = traj.positions[-1].copy()
        return MotionResult("ok", traj.duration)


class FakeGripper(Gripper):
    max_width = 0.08

    def __init__(self, holds=(True, True)):
        """``holds``: what successive state() checks after closing report."""
        self.width, self.holds, self.checks = self.max_width, list(holds), 0

    def move(self, width, speed=0.1):
        self.width = width
        return self.state()

    def grasp(self, width=0.0, force=40.0, speed=0.05):
        self.width = 0.05
        return GripperState(self.width, True)

    def state(self):
        if self.width < self.max_width and self.holds:
            holding = self.holds[min(self.checks, len(self.holds) - 1)]
            self.checks += 1
            return GripperState(self.width if holding else 0.0, holding)
        return GripperState(self.width, self.width > 0.003)


class FakeCamera(Camera):
    def capture(self):
        raise NotImplementedError


class FakeHardware(RobotHardware):
    def __init__(self, arm, gripper):
        self.arm, self.gripper, self.camera, self.connected = arm, gripper, FakeCamera(), False

    def connect(self):
        self.connected = True

    def disconnect(self):
        self.connected = False


def limits(**kw):
    base = dict(lower=-np.ones(D) * 3, upper=np.ones(D) * 3, max_velocity=np.ones(D), max_acceleration=np.ones(D),
                workspace_min=-np.ones(3) * 5, workspace_max=np.ones(3) * 5, tool_position=lambda q: np.r_[q, 0.0])
    base.update(kw)
    return SafetyLimits(**base)


def plan():
    return PickPlan(0, np.eye(4), 0.05, line([0, 0], [1, 0]), line([1, 0], [1, 0.2]), line([1, 0.2], [1, 0.5]),
                    line([1, 0.5], [0, 0.5]))


def test_full_sequence_and_context_manager():
    hw = FakeHardware(FakeArm(limits()), FakeGripper())
    with hw:
        assert hw.connected
        stages = execute_pick(hw, plan(), grasp_force=40.0)
    assert not hw.connected
    assert [s.name for s in stages] == ["open", "pregrasp", "approach", "close", "lift", "transfer", "release"]
    assert all(s.ok for s in stages) and len(hw.arm.executed) == 4


@pytest.mark.parametrize("holds, reason", [((False,), "slipped during lift"),
                                           ((True, False), "dropped during transfer")])
def test_lost_object_is_classified(holds, reason):
    stages = execute_pick(FakeHardware(FakeArm(limits()), FakeGripper(holds)), plan(), grasp_force=40.0)
    assert stages[-1].status == reason


def test_collision_stops_the_sequence():
    hw = FakeHardware(FakeArm(limits(), fail_on=2), FakeGripper())
    stages = execute_pick(hw, plan(), grasp_force=40.0)
    assert stages[-1].name == "approach" and stages[-1].status == "collision during execution"
    assert len(hw.arm.executed) == 2


def test_safety_is_checked_before_any_motion():
    arm = FakeArm(limits(workspace_max=np.array([0.5, 5, 5])))
    with pytest.raises(SafetyError, match="workspace"):
        arm.execute(plan().to_pregrasp)
    stages = execute_pick(FakeHardware(arm, FakeGripper()), plan(), grasp_force=40.0)
    assert stages[-1].status == "safety stop" and "workspace" in stages[-1].detail["error"]
    assert arm.executed == []  # refused before moving, and the sequence stopped there
