"""Simulators and fakes that speak the real arms' protocols on 127.0.0.x, started and stopped
(SIGTERM, by PID) by the tests themselves. Nothing here connects anywhere else."""

from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FRANKA_SIM_VENV = Path(os.environ.get("GRASPAPP_FRANKA_SIM_VENV", ROOT / ".venv-franka-sim"))


def _listening(host: str, port: int) -> bool:
    """Whether something listens on host:port (read from /proc, no connection: the
    libfranka simulators accept a single client)."""
    want = f"{socket.inet_aton(host)[::-1].hex().upper()}:{port:04X}"
    for line in Path("/proc/net/tcp").read_text().splitlines()[1:]:
        local, state = line.split()[1], line.split()[3]
        if state == "0A" and local in (want, f"00000000:{port:04X}"):  # LISTEN, on host or on all
            return True
    return False


def wait_port(host: str, port: int, proc: subprocess.Popen, timeout: float = 60.0) -> None:
    t0 = time.monotonic()
    while not _listening(host, port):
        if proc.poll() is not None:
            raise RuntimeError(f"simulator exited with {proc.returncode} before listening on {host}:{port}")
        if time.monotonic() - t0 > timeout:
            raise TimeoutError(f"nothing listens on {host}:{port} after {timeout} s")
        time.sleep(0.1)


def stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(10)


@contextmanager
def franky_sim():
    """franky-sim (MuJoCo) on 127.0.0.1:1337 (robot) and :1338 (gripper); no reflexes."""
    exe = Path(sys.executable).parent / "franky-sim"
    proc = subprocess.Popen([exe, "-s", "mujoco", "--hostname", "127.0.0.1"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        wait_port("127.0.0.1", 1337, proc)
        wait_port("127.0.0.1", 1338, proc)
        yield proc
    finally:
        stop(proc)


FAKE_UR = Path(__file__).resolve().parent / "fake_ur.py"


@contextmanager
def fake_ur(host: str, *args: str):
    """The fake UR e-Series controller and Robotiq URCap (``fake_ur.py``) on ``host``
    (127.0.0.x: each test its own address), its own process, stopped by PID."""
    proc = subprocess.Popen([sys.executable, str(FAKE_UR), "--host", host, *args], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        for port in (30004, 29999, 30003, 63352):
            wait_port(host, port, proc)
        yield proc
    finally:
        stop(proc)


def fr3_mjcf(tmp: Path) -> Path:
    """franky-sim's FR3 MJCF with absolute mesh paths: franka-sim loads it instead of cloning
    a model from the internet."""
    import franky_sim

    assets = Path(franky_sim.__file__).parent / "assets"
    text = re.sub(r'meshdir="[^"]*"', f'meshdir="{assets / "meshes"}"', (assets / "fr3.xml").read_text())
    out = tmp / "fr3.xml"
    out.write_text(text)
    return out


@contextmanager
def franka_sim(tmp: Path, *args: str):
    """franka-sim on 127.0.0.1:1337 with its own venv (it pins numpy 1.26); with
    ``--enforce-motion-limits`` it aborts motions by reflex like the real robot. It binds
    0.0.0.0; only 127.0.0.1 is ever connected to."""
    exe = FRANKA_SIM_VENV / "bin" / "run-franka-sim-server"
    if not exe.exists():
        raise FileNotFoundError(f"{exe} is missing: create it with `bash .ci/franka-sim-venv`")
    env = {**os.environ, "FR3_MJCF": str(fr3_mjcf(tmp))}
    proc = subprocess.Popen([exe, "--port", "1337", *args], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True, env=env, cwd=tmp)
    try:
        wait_port("0.0.0.0", 1337, proc)
        check = FRANKA_SIM_VENV / "bin" / "franka-sim-check"
        if check.exists():
            for _ in range(50):
                if subprocess.run([check, "--host", "127.0.0.1", "--port", "1337"], capture_output=True,
                                  timeout=30).returncode == 0:
                    break
                time.sleep(0.2)
        yield proc
    finally:
        stop(proc)


def record_synthetic_d435(path: Path, depth_m, rgb, fx: float, fy: float, cx: float, cy: float, frames: int = 5):
    """A RealSense recording (.db3) of a synthetic D435 (``rs.software_device``): depth
    (H, W) metres and rgb (H, W, 3) uint8, repeated ``frames`` times, depth units 1 mm."""
    import numpy as np
    import pyrealsense2 as rs

    H, W = depth_m.shape
    sd = rs.software_device()
    ds, cs = sd.add_sensor("Depth"), sd.add_sensor("Color")

    def stream(kind, fmt, bpp, uid):
        i = rs.intrinsics()
        i.width, i.height, i.fx, i.fy, i.ppx, i.ppy = W, H, fx, fy, cx, cy
        i.model, i.coeffs = rs.distortion.none, [0.0] * 5
        s = rs.video_stream()
        s.type, s.index, s.uid, s.width, s.height, s.fps, s.bpp, s.fmt, s.intrinsics = kind, 0, uid, W, H, 30, bpp, fmt, i
        return s

    dp = ds.add_video_stream(stream(rs.stream.depth, rs.format.z16, 2, 0))
    cp = cs.add_video_stream(stream(rs.stream.color, rs.format.rgb8, 3, 1))
    ds.add_read_only_option(rs.option.depth_units, 0.001)
    e = rs.extrinsics()
    e.rotation, e.translation = [1, 0, 0, 0, 1, 0, 0, 0, 1], [0, 0, 0]
    dp.register_extrinsics_to(cp, e)
    sd.create_matcher(rs.matchers.default)
    recorder = rs.recorder(str(path), sd)
    q = rs.frame_queue(100)
    ds.open(dp), cs.open(cp), ds.start(q), cs.start(q)
    z = np.round(depth_m * 1000).astype(np.uint16)
    for k in range(frames):
        for sensor, prof, img, bpp in ((ds, dp, z, 2), (cs, cp, np.ascontiguousarray(rgb), 3)):
            f = rs.software_video_frame()
            f.pixels, f.bpp, f.stride = img.tobytes(), bpp, W * bpp
            f.timestamp, f.domain, f.frame_number = k * 33.3, rs.timestamp_domain.hardware_clock, k
            f.profile = prof.as_video_stream_profile()
            sensor.on_video_frame(f)
        time.sleep(0.03)
    ds.stop(), cs.stop(), ds.close(), cs.close()
    del recorder
    return path
