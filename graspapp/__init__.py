"""graspapp: GraspLDM grasp synthesis carried all the way to a robot.

The pipeline is a straight line: masked depth -> PointCloud -> GraspSet -> ranked GraspSet
-> motion plan -> executed pick. See README.md for the frames and conventions.
"""

from graspapp.errors import GraspAppError

__version__ = "0.1.0"
__all__ = ["GraspAppError", "__version__"]
