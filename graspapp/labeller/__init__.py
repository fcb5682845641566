"""The physics grasp labeller: a floating gripper at each grasp, closed, shaken and lifted in
PyBullet (``floating_gripper``). Data generation, training and evaluation label grasps
with it; the runtime pipeline never imports it.

Example::

    with GraspTester(load_gripper("franka_hand"), GraspObject.from_mesh(path, 1.0, 0.1)) as tester:
        tester.test(T_obj_grasp).success
"""

from graspapp.labeller.floating_gripper import GraspObject, GraspTestConfig, GraspTester, GraspTestResult

__all__ = ["GraspObject", "GraspTestConfig", "GraspTestResult", "GraspTester"]
