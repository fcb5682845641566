"""Hardware interfaces (arm, gripper, camera) and their adapters (PyBullet; real arms)."""

from graspapp.hardware.base import Arm, Camera, Gripper, GripperState, MotionResult, RGBDFrame, RobotHardware
from graspapp.hardware.safety import SafetyError, SafetyLimits

__all__ = ["Arm", "Camera", "Gripper", "GripperState", "MotionResult", "RGBDFrame", "RobotHardware",
           "SafetyError", "SafetyLimits"]
