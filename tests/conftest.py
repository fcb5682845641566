"""Shared fixtures: everything is built in code; ../shared is optional (tests skip)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pybullet as pb
import pytest

from graspapp.geometry.se3 import look_at
from graspapp.ranking import level_first
from graspapp.robots import CameraSpec, load_robot
from graspapp.sim.camera import render
from graspapp.types import GraspSet, Observation

SHARED = Path(__file__).resolve().parents[2] / "shared"
CAMERA = CameraSpec(width=640, height=480, fx=615.0, fy=615.0, cx=320.0, cy=240.0, near=0.1, far=3.0)


def shared_path(*parts: str) -> Path:
    path = SHARED.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"{path} not present (a fresh clone has no ../shared)")
    return path


def in_pipeline_order(grasps, robot: str = "fr3") -> bool:
    """Grasps (a dict or npz with world-frame "poses" and "scores") in the order the pipeline
    tries them with ``robot``'s default ranking.level_first (ranking.filters.level_first)."""
    g = GraspSet(np.asarray(grasps["poses"]), np.asarray(grasps["widths"]), np.asarray(grasps["scores"]), "world")
    return bool(np.array_equal(level_first(g, load_robot(robot).level_first).poses, g.poses))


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


def write_box_capture(folder: Path):
    """The box_scene's capture as files, as a user's camera would give them: depth.png
    (uint16 mm), depth.npy (float32 m), mask.png, K.json, pose.json. Returns the frame."""
    import json

    import cv2

    client = pb.connect(pb.DIRECT)
    col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[0.03, 0.02, 0.05], physicsClientId=client)
    body = pb.createMultiBody(0, col, -1, [0, 0, 0.05], physicsClientId=client)
    frame = render(client, look_at(eye=[-0.42, 0.1, 0.47], target=[0.0, 0.0, 0.05]), CAMERA)
    pb.disconnect(client)
    cv2.imwrite(str(folder / "depth.png"), np.round(frame.depth * 1000).astype(np.uint16))
    np.save(folder / "depth.npy", frame.depth.astype(np.float32))
    cv2.imwrite(str(folder / "mask.png"), (frame.labels == body).astype(np.uint8) * 255)
    (folder / "K.json").write_text(json.dumps(frame.intrinsics.to_dict()))
    (folder / "pose.json").write_text(json.dumps({"T_world_cam": frame.T_world_cam.tolist()}))
    return frame
