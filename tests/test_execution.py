"""The pick sequence against a test fake of the hardware interface (no simulator): the same
interface a real arm's adapter implements, with safety checked before any motion."""

from dataclasses import replace

import numpy as np
import pytest

from graspapp.execution import execute_pick
from graspapp.hardware import Arm, Camera, Gripper, GripperState, MotionResult, RobotHardware, SafetyError
from graspapp.hardware.safety import SafetyLimits
from graspapp.motion.pick_planner import PickPlan
from graspapp.types import JointTrajectory

D = 2


def line(a, b, n=41, dt=0.1):
    """A straight joint line from rest to rest (cosine profile: at most 0.4 rad/s and
    0.31 rad/s^2 for 1 rad, under the 1 rad/s and 1 rad/s^2 limits)."""
    s = (1 - np.cos(np.pi * np.linspace(0, 1, n))) / 2
    q = np.asarray(a, float) + s[:, None] * (np.asarray(b, float) - np.asarray(a, float))
    v = np.gradient(q, dt, axis=0)
    return JointTrajectory(("j1", "j2"), dt, q, v, np.gradient(v, dt, axis=0))


class FakeArm(Arm):
    joint_names = ("j1", "j2")

    def __init__(self, safety, fail_on=None):
        super().__init__(safety)
        self.q = np.zeros(D)
        self.executed = []
        self.fail_on = fail_on
        self.stops = 0

    def read_joints(self):
        return self.q.copy()

    def _execute(self, traj):
        self.executed.append(traj)
        if self.fail_on is not None and len(self.executed) == self.fail_on:
            return MotionResult("collision", 0.1, "fake contact")
        self.q = traj.positions[-1].copy()
        return MotionResult("ok", traj.duration)

    def stop(self):
        self.stops += 1


class FakeGripper(Gripper):
    max_width = 0.08

    def __init__(self, safety, holds=(True, True), closes_on=0.05):
        """``holds``: what successive state() checks after closing report; ``closes_on``:
        the width the fingers stop at (0: nothing between them)."""
        super().__init__(safety)
        self.width, self.holds, self.checks, self.closes_on = self.max_width, list(holds), 0, closes_on

    def _move(self, width, speed):
        self.width = width
        return self.state()

    def _grasp(self, width, force, speed):
        self.width = self.closes_on
        return GripperState(self.width, self.closes_on > 0)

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
    base = dict(joint_names=("j1", "j2"), lower=-np.ones(D) * 3, upper=np.ones(D) * 3, max_velocity=np.ones(D),
                max_acceleration=np.ones(D), workspace_min=-np.ones(3) * 5, workspace_max=np.ones(3) * 5,
                tool_position=lambda q: np.r_[q, 0.0], max_gripper_width=0.08, max_gripper_force=70.0)
    base.update(kw)
    return SafetyLimits(**base)


def fake(arm=None, **gripper):
    s = limits()
    return FakeHardware(arm or FakeArm(s), FakeGripper(s, **gripper))


def plan():
    return PickPlan(0, np.eye(4), 0.05, line([0, 0], [1, 0]), line([1, 0], [1, 0.2]), line([1, 0.2], [1, 0.5]),
                    line([1, 0.5], [0, 0.5]))


def test_full_sequence_and_context_manager():
    hw = fake()
    with hw:
        assert hw.connected
        stages = execute_pick(hw, plan(), grasp_force=40.0)
    assert not hw.connected
    assert [s.name for s in stages] == ["open", "pregrasp", "approach", "close", "lift", "transfer", "release"]
    assert all(s.ok for s in stages) and len(hw.arm.executed) == 4


@pytest.mark.parametrize("holds, reason", [((False,), "slipped during lift"),
                                           ((True, False), "dropped during transfer")])
def test_lost_object_is_classified(holds, reason):
    stages = execute_pick(fake(holds=holds), plan(), grasp_force=40.0)
    assert stages[-1].status == reason


def test_collision_stops_the_sequence():
    hw = fake(FakeArm(limits(), fail_on=2))
    stages = execute_pick(hw, plan(), grasp_force=40.0)
    assert stages[-1].name == "approach" and stages[-1].status == "collision during execution"
    assert len(hw.arm.executed) == 2


def test_safety_is_checked_before_any_motion():
    arm = FakeArm(limits(workspace_max=np.array([0.5, 5, 5])))
    with pytest.raises(SafetyError, match="workspace"):
        arm.execute(plan().to_pregrasp)
    stages = execute_pick(fake(arm), plan(), grasp_force=40.0)
    assert stages[-1].status == "safety stop" and "workspace" in stages[-1].detail["error"]
    assert arm.executed == []  # refused before moving, and the sequence stopped there


def test_a_missed_grasp_is_not_a_slip():
    hw = fake(closes_on=0.0)
    stages = execute_pick(hw, plan(), grasp_force=40.0)
    assert [(s.name, s.status) for s in stages[-2:]] == [("close", "missed grasp"), ("retreat", "ok")]
    assert hw.gripper.width == hw.gripper.max_width and np.allclose(hw.arm.q, [1, 0.5])  # open, backed out


class PushingGripper(FakeGripper):
    """Closing pushes the arm 0.05 rad off its planned start of the lift."""

    def __init__(self, safety, arm):
        super().__init__(safety)
        self.arm = arm

    def _grasp(self, width, force, speed):
        self.arm.q = self.arm.q + [0.0, 0.05]
        return super()._grasp(width, force, speed)


def test_the_lift_is_retimed_from_the_joints_after_closing():
    def retime(q, traj):
        return line(q, traj.positions[-1])

    s = limits()
    arm = FakeArm(s)
    refused = execute_pick(FakeHardware(arm, PushingGripper(s, arm)), plan(), grasp_force=40.0)
    assert refused[-1].name == "lift" and refused[-1].status == "safety stop"   # without re-timing
    arm = FakeArm(s)
    stages = execute_pick(FakeHardware(arm, PushingGripper(s, arm)), plan(), grasp_force=40.0, retime=retime)
    assert all(st.ok for st in stages) and stages[4].detail["pushed_rad"] == 0.05


class InterruptedArm(FakeArm):
    def _execute(self, traj):
        raise KeyboardInterrupt


def test_ctrl_c_mid_motion_stops_the_arm():
    arm = InterruptedArm(limits())
    with pytest.raises(KeyboardInterrupt):
        arm.execute(plan().to_pregrasp)
    assert arm.stops == 1


def test_gripper_commands_are_checked():
    g = FakeGripper(limits())
    with pytest.raises(SafetyError, match="force 500"):
        g.grasp(0.0, force=500.0)
    with pytest.raises(SafetyError, match="width 0.2"):
        g.move(0.2)


def test_a_new_batch_of_grasps_when_none_can_be_planned():
    """propose_and_plan asks the generator again, with the next seed, while a batch yields
    no plan, up to generator.batches, then the fallback generator once; it stops at the
    first plan and at failures a new batch cannot mend."""
    from types import SimpleNamespace

    from graspapp.execution.pick import propose_and_plan
    from graspapp.motion.pick_planner import PlanOutcome
    from graspapp.pipeline import Proposal
    from graspapp.types import GraspSet, StageResult

    class FakePipe:
        def __init__(self, batches, plannable_seed, first_failure="none above threshold", fallback=""):
            self.cfg = SimpleNamespace(generator=SimpleNamespace(batches=batches, name="learned", fallback=fallback,
                                                                 level_batches=2),
                                       ranking=SimpleNamespace(level_first=(0.2,)))
            self.generator = SimpleNamespace(seeded=True)
            self.fallback = SimpleNamespace() if fallback else None
            self.robot = SimpleNamespace(workcell=SimpleNamespace(place_position=np.zeros(3), support_top=0.0))
            self.plannable_seed, self.first_failure, self.seeds = plannable_seed, first_failure, []

        def propose(self, obs, *, seed, fallback=False):
            self.seeds.append("fallback" if fallback else seed)
            grasps = GraspSet(np.eye(4)[None], np.full(1, 0.04), np.ones(1), "world")
            if seed == 10 and not fallback:  # the first batch: nothing passes the ranking
                return Proposal(None, grasps, GraspSet.empty("world"), None, [StageResult("rank", self.first_failure, 0.0)])
            return Proposal(None, grasps, grasps, None, [StageResult("rank", "ok", 0.0)])

        def plan(self, q, proposal, place, support, *, seed):
            ok = self.seeds[-1] == self.plannable_seed
            return PlanOutcome(plan() if ok else None, tried=1, failures={} if ok else {"no IK": 1})

    hw = fake()
    for batches, plannable, expect_seeds, expect_failure in ((4, 12, [10, 11, 12], None),
                                                             (2, 12, [10, 11], "no IK"),
                                                             (1, 11, [10], "none above threshold")):
        pipe, stages, record = FakePipe(batches, plannable), [], {}
        _, got, failed = propose_and_plan(pipe, hw, None, seed=10, stages=stages, record=record)
        assert pipe.seeds == expect_seeds and failed == expect_failure and (got is None) == (failed is not None)
        assert record["batches"] == len(expect_seeds)
    pipe = FakePipe(4, 12, first_failure="object not visible")  # no new batch mends that
    assert propose_and_plan(pipe, hw, None, seed=10, stages=[], record={})[2] == "object not visible"
    assert pipe.seeds == [10]
    pipe = FakePipe(4, 12)
    pipe.generator.seeded = False  # e.g. grasps from a file: asking again repeats them
    assert propose_and_plan(pipe, hw, None, seed=10, stages=[], record={})[2] == "none above threshold"
    assert pipe.seeds == [10]
    # the fallback generator: one batch after the last of the generator's, named in the record
    for batches, plannable, expect_seeds, expect_failure, used in (
            (3, 12, [10, 11, 12], None, "learned"), (2, "fallback", [10, 11, "fallback"], None, "antipodal"),
            (2, 99, [10, 11, "fallback"], "no IK", None)):
        pipe, record = FakePipe(batches, plannable, fallback="antipodal"), {}
        _, got, failed = propose_and_plan(pipe, hw, None, seed=10, stages=[], record=record)
        assert failed == expect_failure and record.get("chosen_grasp", {}).get("generator") == used
        assert pipe.seeds == expect_seeds and record["batches"] == len(expect_seeds)


def test_more_batches_are_drawn_for_a_level_grasp():
    """When the planned grasp's closing axis is outside the first level group, a pick draws
    up to generator.level_batches more batches (within generator.batches, never the
    fallback's) and keeps the most level plan, the earliest on a tie."""
    from types import SimpleNamespace

    from graspapp.execution.pick import level_group, propose_and_plan
    from graspapp.motion.pick_planner import PlanOutcome
    from graspapp.pipeline import Proposal
    from graspapp.types import GraspSet, StageResult

    def tilted(x_z):  # a grasp pose whose closing axis (x) has this z component
        a = np.arcsin(x_z)
        T = np.eye(4)
        T[[0, 0, 2, 2], [0, 2, 0, 2]] = np.cos(a), -np.sin(a), np.sin(a), np.cos(a)
        return T

    class FakePipe:
        def __init__(self, tilts, batches=8, level_batches=2):
            self.cfg = SimpleNamespace(generator=SimpleNamespace(batches=batches, name="learned", fallback="antipodal",
                                                                 level_batches=level_batches),
                                       ranking=SimpleNamespace(level_first=(0.1, 0.2)))
            self.generator, self.fallback = SimpleNamespace(seeded=True), SimpleNamespace()
            self.robot = SimpleNamespace(workcell=SimpleNamespace(place_position=np.zeros(3), support_top=0.0))
            self.tilts, self.seeds = tilts, []   # per batch seed: the planned grasp's tilt, None: no plan

        def propose(self, obs, *, seed, fallback=False):
            self.seeds.append("fallback" if fallback else seed)
            grasps = GraspSet(np.eye(4)[None], np.full(1, 0.04), np.ones(1), "world")
            return Proposal(None, grasps, grasps, None, [StageResult("rank", "ok", 0.0)])

        def plan(self, q, proposal, place, support, *, seed):
            x_z = self.tilts.get(self.seeds[-1])
            if x_z is None:
                return PlanOutcome(None, tried=1, failures={"no IK": 1})
            return PlanOutcome(replace(plan(), T_world_grasp=tilted(x_z)), tried=1)

    assert [level_group((0.1, 0.2), tilted(z)) for z in (0.0, -0.05, 0.15, -0.3, 0.9)] == [0, 0, 1, 2, 2]
    assert level_group((), tilted(0.9)) == 0
    hw = fake()
    for tilts, kw, expect_seeds, expect_tilt in (
            ({0: 0.05}, {}, [0], 0.05),                       # level at once: one batch
            ({0: 0.5, 1: 0.15, 2: 0.02}, {}, [0, 1, 2], 0.02),  # tilted, less tilted, level
            ({0: 0.5, 1: 0.6, 2: 0.4}, {}, [0, 1, 2], 0.5),     # no better one: the first is kept
            ({0: 0.15, 2: 0.5}, {}, [0, 1, 2], 0.15),           # a batch without a plan counts too
            ({1: 0.5, 2: 0.05}, {}, [0, 1, 2], 0.05),           # the search begins at the first plan
            ({0: 0.5, 1: 0.05}, {"level_batches": 0}, [0], 0.5),
            ({0: 0.5, 1: 0.05}, {"batches": 1}, [0], 0.5),      # within generator.batches, no fallback
    ):
        pipe, record = FakePipe(tilts, **kw), {}
        _, got, failed = propose_and_plan(pipe, hw, None, seed=0, stages=[], record=record)
        assert failed is None and pipe.seeds == expect_seeds and record["batches"] == len(expect_seeds)
        assert got.T_world_grasp[2, 0] == pytest.approx(expect_tilt)
        assert record["chosen_grasp"]["T_world_grasp"][2][0] == pytest.approx(expect_tilt, abs=1e-5)
        assert record["chosen_grasp"]["generator"] == "learned"
