"""Shared fixtures: everything is built in code; ../shared is optional (tests skip)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pybullet as pb
import pytest

from graspapp.geometry.se3 import look_at
from graspapp.robots import CameraSpec
from graspapp.sim.camera import render
from graspapp.types import Observation

SHARED = Path(__file__).resolve().parents[2] / "shared"
CAMERA = CameraSpec(width=640, height=480, fx=615.0, fy=615.0, cx=320.0, cy=240.0, near=0.1, far=3.0)


def shared_path(*parts: str) -> Path:
    path = SHARED.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"{path} not present (a fresh clone has no ../shared)")
    return path


@pytest.fixture
def box_scene():
    """A 6 x 4 x 10 cm box standing on the floor at the origin, a camera 0.6 m away at
    45 deg elevation; yields (observation, box half extents, box centre)."""
    client = pb.connect(pb.DIRECT)
    half = np.array([0.03, 0.02, 0.05])
    centre = np.array([0.0, 0.0, 0.05])
    col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half.tolist(), physicsClientId=client)
    body = pb.createMultiBody(0, col, -1, centre.tolist(), physicsClientId=client)
    floor = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[1, 1, 0.01], physicsClientId=client)
    pb.createMultiBody(0, floor, -1, [0, 0, -0.01], physicsClientId=client)
    T_world_cam = look_at(eye=[-0.42, 0.1, 0.47], target=centre)
    frame = render(client, T_world_cam, CAMERA)
    obs = Observation(frame.depth, frame.labels == body, frame.intrinsics, frame.T_world_cam, frame.rgb)
    yield obs, half, centre
    pb.disconnect(client)
