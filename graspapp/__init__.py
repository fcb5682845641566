"""graspapp: GraspLDM grasp synthesis carried all the way to a robot.

The pipeline is a straight line: masked depth -> PointCloud -> GraspSet -> ranked GraspSet
-> motion plan -> executed pick. See README.md for the frames and conventions and docs/architecture.md for the layout.
"""

import os as _os

from graspapp.errors import GraspAppError


def _import_pybullet_quietly() -> None:
    """PyBullet prints its build time (C level) at import; keep the terminal clean."""
    try:
        saved = _os.dup(2)
    except OSError:
        return
    try:
        with open(_os.devnull, "w") as null:
            _os.dup2(null.fileno(), 2)
            try:
                import pybullet  # noqa: F401
            except ImportError:
                pass
    finally:
        _os.dup2(saved, 2)
        _os.close(saved)


_import_pybullet_quietly()

__version__ = "0.1.0"
__all__ = ["GraspAppError", "__version__"]
