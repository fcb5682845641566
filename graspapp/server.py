"""A warm grasp server: the pipeline loaded once, grasps for captures sent over ZeroMQ.

    graspapp serve [--bind 127.0.0.1:5555] [--robot fr3] [--generator ...] [--set ...]

Why ZeroMQ (REQ/REP): captures travel as raw binary frames (a 640 x 480 float32 depth is
1.2 MB; JSON or base64 over HTTP would copy and inflate it), a REP socket answers each
request to the client that sent it, one at a time in arrival order (concurrent clients are
queued fairly and never mixed up), and every language a cell controller or ROS node uses has
a binding. The server binds 127.0.0.1 unless told otherwise, and refuses (drops) any message
part over ``MAX_PART_BYTES``; a request it cannot use gets an error reply and it serves on.

Message schema (version 1). Request: a multipart message, part 0 a UTF-8 JSON header::

    {"version": 1,
     "depth": {"dtype": "float32" | "uint16", "shape": [H, W]},   # float32 metres, uint16 millimetres
     "mask":  {"dtype": "uint8", "shape": [H, W]},                 # nonzero = object
     "K": [[fx, 0, cx], [0, fy, cy], [0, 0, 1]],
     "T_world_cam": [[...4x4...]] | null,      # camera pose in the robot base (optional)
     "num_grasps": 100, "seed": 0}             # optional

then part 1 the depth bytes, part 2 the mask bytes (C order). Reply: part 0 a JSON header::

    {"ok": true, "count": N, "frame": "world" | "camera", "convention": "acronym",
     "gripper": "franka_hand", "seconds": {"perceive": ..., "generate": ..., "rank": ...},
     "stages": [...], "dtype": "float64"}

then part 1 the poses (N, 4, 4), part 2 the widths (N,) metres, part 3 the scores (N,), all
float64, in the order the pipeline would try them (with the camera pose: level closing axes
first, ``ranking.level_first``, each group best first; without: best first); or the single
part ``{"ok": false, "error": "..."}``.

Example::

    server = GraspServer(pipe, "tcp://127.0.0.1:5555")
    server.serve()          # until interrupted, or ``max_requests``
"""

from __future__ import annotations

import json
import logging

import numpy as np

from graspapp.errors import GraspAppError, InputError
from graspapp.types import CameraIntrinsics, Observation

log = logging.getLogger(__name__)

MAX_PART_BYTES = 32 * 1024 * 1024   # per message part: a 4096 x 2048 float32 depth image fits
VERSION = 1
DTYPES = {"float32": np.float32, "uint16": np.uint16, "uint8": np.uint8}


def parse_request(parts: list[bytes]) -> tuple[Observation, dict]:
    """An Observation and the options from a request's parts (InputError if malformed)."""
    if len(parts) != 3:
        raise InputError(f"a request has 3 parts (header, depth, mask), got {len(parts)}")
    try:
        head = json.loads(parts[0].decode())
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise InputError(f"the header is not JSON: {e}") from None
    if not isinstance(head, dict) or head.get("version") != VERSION:
        raise InputError(f"the header must be a JSON object with \"version\": {VERSION}")

    def array(key: str, data: bytes) -> np.ndarray:
        spec = head.get(key)
        if not isinstance(spec, dict) or spec.get("dtype") not in DTYPES or not isinstance(spec.get("shape"), list):
            raise InputError(f"header '{key}' must be {{\"dtype\": one of {sorted(DTYPES)}, \"shape\": [H, W]}}")
        dtype, shape = np.dtype(DTYPES[spec["dtype"]]), tuple(spec["shape"])
        if len(shape) != 2 or int(np.prod(shape)) * dtype.itemsize != len(data):
            raise InputError(f"'{key}' has {len(data)} bytes; {spec['dtype']} {list(shape)} needs "
                             f"{int(np.prod(shape)) * dtype.itemsize}")
        return np.frombuffer(data, dtype).reshape(shape)

    depth = array("depth", parts[1])
    depth = depth.astype(np.float32) / 1000.0 if depth.dtype == np.uint16 else depth.astype(np.float32)
    mask = array("mask", parts[2]) != 0
    try:
        K = np.asarray(head["K"], float)
    except (KeyError, TypeError, ValueError):
        raise InputError("header 'K' must be the 3x3 intrinsic matrix") from None
    if K.shape != (3, 3):
        raise InputError(f"header 'K' must be 3x3, got {K.shape}")
    H, W = depth.shape
    intr = CameraIntrinsics(K[0, 0], K[1, 1], K[0, 2], K[1, 2], W, H)
    pose = head.get("T_world_cam")
    T = np.eye(4) if pose is None else np.asarray(pose, float)
    options = {"num_grasps": head.get("num_grasps"), "seed": head.get("seed", 0), "robot_frame": pose is not None}
    if not isinstance(options["seed"], int):
        raise InputError("header 'seed' must be an integer")
    return Observation(depth, mask, intr, T), options


class GraspServer:
    def __init__(self, pipe, address: str = "tcp://127.0.0.1:5555"):
        import zmq

        self.pipe, self.address = pipe, address
        self.ctx = zmq.Context.instance()
        self.sock = self.ctx.socket(zmq.REP)
        self.sock.setsockopt(zmq.MAXMSGSIZE, MAX_PART_BYTES)
        self.sock.setsockopt(zmq.LINGER, 0)
        self.sock.bind(address)
        self.served = 0

    def handle(self, parts: list[bytes]) -> list[bytes]:
        try:
            obs, opt = parse_request(parts)
            n = opt["num_grasps"]
            if n is not None and not (isinstance(n, int) and 1 <= n <= 10_000):
                raise InputError(f"num_grasps must be an integer in 1-10000, got {n}")
            proposal = self.pipe.propose(obs, seed=opt["seed"], robot_frame=opt["robot_frame"], num_grasps=n)
            stages = [{"name": s.name, "status": s.status, "seconds": round(s.seconds, 4)} for s in proposal.stages]
            if proposal.perception is None:
                raise InputError(proposal.stages[0].detail["error"])
            ranked = proposal.ranked
            if ranked is None or not len(ranked):
                head = {"ok": True, "count": 0, "stages": stages, "reason": proposal.failed}
                return [json.dumps(head).encode(), b"", b"", b""]
            head = {"ok": True, "count": len(ranked), "frame": "world" if opt["robot_frame"] else "camera",
                    "convention": "acronym", "gripper": ranked.gripper, "dtype": "float64", "stages": stages,
                    "seconds": {s.name: round(s.seconds, 4) for s in proposal.stages}}
            return [json.dumps(head).encode(), np.ascontiguousarray(ranked.poses, np.float64).tobytes(),
                    np.ascontiguousarray(ranked.widths, np.float64).tobytes(),
                    np.ascontiguousarray(ranked.scores, np.float64).tobytes()]
        except GraspAppError as e:
            return [json.dumps({"ok": False, "error": str(e)}).encode()]
        except Exception as e:  # a request must never take the server down
            log.exception("request failed")
            return [json.dumps({"ok": False, "error": f"internal error: {type(e).__name__}: {e}"}).encode()]

    def serve(self, max_requests: int | None = None) -> None:
        while max_requests is None or self.served < max_requests:
            parts = self.sock.recv_multipart()
            self.sock.send_multipart(self.handle(parts))
            self.served += 1

    def close(self) -> None:
        self.sock.close(0)
