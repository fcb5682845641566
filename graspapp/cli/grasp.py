"""``graspapp grasp``: perception -> generation -> ranking on a real camera capture.

No simulator: give a depth image (uint16 PNG in millimetres, or float metres in .npy /
.tiff / .exr), a mask from any segmenter, the intrinsics (JSON) and optionally the camera
pose in the robot base frame (JSON). Writes the ranked grasps as NPZ (see
``graspapp.generators.external`` for the format) and optionally a picture.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from graspapp.cli.common import add_config_args, config_toml, pipeline_config
from graspapp.errors import InputError
from graspapp.geometry.se3 import invert
from graspapp.hardware.cameras import read_depth, read_mask, read_pose, read_rgb
from graspapp.types import CameraIntrinsics, Observation


def add_parser(sub) -> None:
    p = sub.add_parser("grasp", help="grasps for a real RGB-D capture (no simulator)")
    p.add_argument("--depth", type=Path, required=True, help="uint16 PNG (mm) or float .npy/.tiff/.exr (m)")
    p.add_argument("--mask", type=Path, required=True, help="object mask image or .npy (nonzero = object)")
    p.add_argument("--intrinsics", type=Path, required=True, help="JSON: fx, fy, cx, cy, width, height (or K)")
    p.add_argument("--camera-pose", type=Path, help="JSON: T_world_cam 4x4 (camera in the robot base frame)")
    p.add_argument("--rgb", type=Path, help="colour image for the picture")
    p.add_argument("--robot", help="robot whose gripper the grasps are for (default: config, fr3)")
    p.add_argument("--generator", help="grasp generator backend (default: config)")
    p.add_argument("--ranker", help="grasp ranker (default: config)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, required=True, help="output grasps NPZ")
    p.add_argument("--image", type=Path, help="write a PNG with the top grasps drawn")
    add_config_args(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from graspapp.pipeline import Pipeline
    from graspapp.viz import draw_grasps, save_rgb

    cfg = pipeline_config(args, robot=args.robot, **{"generator.name": args.generator, "ranking.name": args.ranker})
    depth, mask = read_depth(args.depth), read_mask(args.mask)
    K = CameraIntrinsics.load(args.intrinsics)
    T_world_cam = read_pose(args.camera_pose) if args.camera_pose else np.eye(4)
    rgb = read_rgb(args.rgb) if args.rgb else None
    obs = Observation(depth, mask, K, T_world_cam, rgb)
    pipe = Pipeline(cfg)
    proposal = pipe.propose(obs, seed=args.seed, robot_frame=args.camera_pose is not None)
    if proposal.perception is None:  # bad input, not an outcome, on this command
        raise InputError(proposal.stages[0].detail["error"])
    for s in proposal.stages:
        print(f"{s.name:9s} {s.status:22s} {s.seconds * 1000:7.1f} ms  {s.detail}")
    if proposal.failed and proposal.ranked is None:
        raise InputError(f"no grasps: {proposal.failed}")
    ranked = proposal.ranked
    frame = "world" if args.camera_pose else "camera"
    args.out.parent.mkdir(parents=True, exist_ok=True)
    ranked.save(args.out, convention=np.array("acronym"),
                frame_note=np.array("world = robot base" if args.camera_pose else "camera = OpenCV optical frame"),
                cloud=proposal.perception.cloud_world.points.astype(np.float32))  # for graspapp view
    if frame == "camera":  # 'world' was the camera frame all along
        np.savez(args.out, **{**dict(np.load(args.out)), "frame": np.array("camera")})
    args.out.with_suffix(".config.toml").write_text(config_toml(cfg))
    print(f"{len(ranked)} grasps ({frame} frame, {pipe.gripper.name}, ACRONYM convention) -> {args.out}")
    if args.image:
        base = rgb if rgb is not None else cv2.applyColorMap(
            cv2.convertScaleAbs(depth, alpha=255.0 / max(float(depth.max()), 1e-6)), cv2.COLORMAP_VIRIDIS)[..., ::-1]
        save_rgb(args.image, draw_grasps(base, K.K, invert(T_world_cam), ranked, pipe.gripper, chosen=0 if len(ranked) else None))
    return 0
