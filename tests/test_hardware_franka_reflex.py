"""A reflex abort on the FR3 surfaces as an outcome, and recovery works: the adapter against
franka-sim with --enforce-motion-limits (it aborts like the real robot), in its own venv
(it pins numpy 1.26: `bash .ci/franka-sim-venv` makes it; .ci/run does).

The simulator runs without a real-time kernel on shared cores, and then it aborts an
ordinary slow motion now and then: a late state packet shows up as a
`joint_motion_generator_velocity_discontinuity` mid-motion (measured here: the first slow
move after the reflex in 3 of 10 runs, e.g. -49.9 rad/s^2 on joint 1 at a dynamics factor of 0.066;
franka-sim's docs describe the same artefact). So recovery is tested the way an operator
uses it: after each reflex, `recover()` and try the slow move again, at most
RECOVERY_TRIES times. A recovery that does not clear the error fails every try."""

import numpy as np
import pytest

from hardware_sims import FRANKA_SIM_VENV, franka_sim
from graspapp.hardware.franka import FrankaHardware
from graspapp.hardware.safety import SafetyLimits
from graspapp.motion.kinematics import Kinematics
from graspapp.motion.timing import time_parameterize
from graspapp.robots import load_robot

RECOVERY_TRIES = 5

pytest.importorskip("franky", reason="the franka extra is not installed: pip install -e '.[test]'")
if not (FRANKA_SIM_VENV / "bin" / "run-franka-sim-server").exists():
    pytest.skip(f"franka-sim's venv {FRANKA_SIM_VENV} is missing: bash .ci/franka-sim-venv", allow_module_level=True)


def test_a_reflex_is_an_outcome_and_recovery_works(tmp_path):
    robot = load_robot("fr3")
    kin = Kinematics(robot)
    safety = SafetyLimits.for_robot(robot, kin)  # full speed allowed: the simulator is what refuses
    with franka_sim(tmp_path, "--enforce-motion-limits"):
        with FrankaHardware("127.0.0.1", safety, camera=None, realtime=False, joint_names=robot.arm_joints) as hw:
            q0 = hw.arm.read_joints()

            def move(dq, scale):
                return time_parameterize(np.stack([hw.arm.read_joints(), q0 + dq]), robot.velocity_limits * scale,
                                         robot.acceleration_limits * scale, robot.jerk_limits * scale, dt=0.004,
                                         joint_names=robot.arm_joints)

            def slow_move():  # 0.1 rad on joint 1 at 5 % of the limits
                return hw.arm.execute(move([0.1, 0, 0, 0, 0, 0, 0], 0.05))

            fast = hw.arm.execute(move([0.4, 0, 0, 0, 0, 0, 0], 1.0))
            assert fast.status == "reflex" and "reflex" in fast.detail, fast
            refused = slow_move()  # not recovered yet
            assert refused.status == "reflex" and "recover()" in refused.detail, refused
            for _ in range(RECOVERY_TRIES):
                hw.arm.recover()
                slow = slow_move()
                assert slow.ok or slow.status == "reflex", slow
                if slow.ok:
                    break
            assert slow.ok, slow
            assert abs(hw.arm.read_joints()[0] - (q0[0] + 0.1)) < 0.02
