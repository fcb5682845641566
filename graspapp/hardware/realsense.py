"""An Intel RealSense camera on pyrealsense2 (``pip install 'graspapp[realsense]'``), live or
played back from a recording, so the whole pipeline runs offline from a recorded capture.

Depth is aligned to the colour stream (``rs.align``); intrinsics are the colour stream's,
read from the device (or the recording); the depth scale is the device's. The camera pose
is the arm's (``pose_source()``: forward kinematics of the joints read at capture through the
hand-eye transform), never the camera's. pyrealsense2 2.59 records rosbag2 ``.db3`` files
(``rs.context().convert_bag_to_db3`` converts older ``.bag`` ones).

Example::

    with RealSenseCamera(pose_source, recording=Path("capture.db3")) as cam:
        frame = cam.capture()
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from graspapp.errors import InputError
from graspapp.hardware.base import Camera, driver
from graspapp.types import CameraIntrinsics, RGBDFrame

WARMUP_FRAMES = 15  # live cameras: frames dropped while auto-exposure settles


def _rs():
    return driver("pyrealsense2", "the RealSense camera", "pyrealsense2", "realsense")


class RealSenseCamera(Camera):
    def __init__(self, pose_source: Callable[[], np.ndarray], *, recording: Path | None = None,
                 serial: str | None = None, width: int = 640, height: int = 480, fps: int = 30,
                 record_to: Path | None = None, timeout_ms: int = 5000):
        if recording is not None and not Path(recording).exists():
            raise InputError(f"RealSense recording '{recording}' does not exist")
        self.pose_source, self.recording, self.serial = pose_source, recording, serial
        self.size, self.fps, self.record_to, self.timeout_ms = (width, height), fps, record_to, timeout_ms
        self.pipe = None

    def __enter__(self) -> "RealSenseCamera":
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    def start(self) -> None:
        rs = _rs()
        cfg = rs.config()
        if self.recording is not None:
            cfg.enable_device_from_file(str(self.recording), repeat_playback=False)
        else:
            if not rs.context().query_devices().size():
                raise InputError("no RealSense camera is connected (check USB 3); or play a recording back")
            if self.serial:
                cfg.enable_device(self.serial)
            w, h = self.size
            cfg.enable_stream(rs.stream.depth, w, h, rs.format.z16, self.fps)
            cfg.enable_stream(rs.stream.color, w, h, rs.format.rgb8, self.fps)
            if self.record_to is not None:
                cfg.enable_record_to_file(str(self.record_to))
        self.pipe = rs.pipeline()
        profile = self.pipe.start(cfg)
        device = profile.get_device()
        if self.recording is not None:
            device.as_playback().set_real_time(False)  # every recorded frame, at our pace
        else:
            for _ in range(WARMUP_FRAMES):
                self.pipe.wait_for_frames(self.timeout_ms)
        self.depth_scale = float(device.first_depth_sensor().get_depth_scale())
        self.align = rs.align(rs.stream.color)

    def stop(self) -> None:
        if self.pipe is not None:
            self.pipe.stop()
            self.pipe = None

    def capture(self) -> RGBDFrame:
        if self.pipe is None:
            self.start()
        try:
            frames = self.align.process(self.pipe.wait_for_frames(self.timeout_ms))
        except RuntimeError as e:
            raise InputError(f"no frame from the RealSense within {self.timeout_ms} ms ({e}); "
                             "a recording may have ended") from None
        depth, color = frames.get_depth_frame(), frames.get_color_frame()
        i = color.profile.as_video_stream_profile().get_intrinsics()
        K = CameraIntrinsics(i.fx, i.fy, i.ppx, i.ppy, i.width, i.height)
        z = np.asanyarray(depth.get_data()).astype(np.float32) * self.depth_scale
        rgb = np.asanyarray(color.get_data()).copy()
        return RGBDFrame(rgb=rgb, depth=z, intrinsics=K, T_world_cam=self.pose_source())
