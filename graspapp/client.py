"""A small client of ``graspapp serve`` (numpy and pyzmq only: no torch, fast to import).

Example::

    from graspapp.client import GraspClient
    with GraspClient("tcp://127.0.0.1:5555") as client:
        reply = client.grasps(depth_m, mask, K, T_world_cam=T)   # in the order the pipeline tries them
        reply["poses"][0], reply["widths"][0], reply["frame"]

Message schema: ``graspapp.server``.
"""

from __future__ import annotations

import json

import numpy as np


class ServerError(RuntimeError):
    """The server answered with an error (the request was bad); it keeps serving."""


class GraspClient:
    def __init__(self, address: str = "tcp://127.0.0.1:5555", timeout_ms: int = 30_000):
        import zmq

        self.zmq = zmq
        self.sock = zmq.Context.instance().socket(zmq.REQ)
        self.sock.setsockopt(zmq.RCVTIMEO, timeout_ms)
        self.sock.setsockopt(zmq.LINGER, 0)
        self.sock.connect(address)

    def __enter__(self) -> "GraspClient":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self.sock.close(0)

    def request(self, parts: list[bytes]) -> list[bytes]:
        self.sock.send_multipart(parts)
        try:
            return self.sock.recv_multipart()
        except self.zmq.Again:
            raise TimeoutError("no reply from the grasp server (is `graspapp serve` running?)") from None

    def grasps(self, depth: np.ndarray, mask: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray | None = None,
               num_grasps: int | None = None, seed: int = 0) -> dict:
        """Ranked grasps for one capture: ``poses`` (N, 4, 4) (ACRONYM convention, world frame
        with a camera pose, else camera frame), ``widths`` (N,) m, ``scores`` (N,), and the
        header's ``frame``, ``gripper``, ``seconds``."""
        depth = np.ascontiguousarray(depth)
        if depth.dtype not in (np.float32, np.uint16):
            depth = depth.astype(np.float32)
        mask = np.ascontiguousarray(mask, dtype=np.uint8)
        head = {"version": 1, "depth": {"dtype": str(depth.dtype), "shape": list(depth.shape)},
                "mask": {"dtype": "uint8", "shape": list(mask.shape)}, "K": np.asarray(K, float).tolist(),
                "T_world_cam": None if T_world_cam is None else np.asarray(T_world_cam, float).tolist(),
                "num_grasps": num_grasps, "seed": seed}
        parts = self.request([json.dumps(head).encode(), depth.tobytes(), mask.tobytes()])
        reply = json.loads(parts[0].decode())
        if not reply.get("ok"):
            raise ServerError(reply.get("error", "unknown error"))
        n = reply["count"]
        reply["poses"] = np.frombuffer(parts[1], np.float64).reshape(n, 4, 4) if n else np.zeros((0, 4, 4))
        reply["widths"] = np.frombuffer(parts[2], np.float64) if n else np.zeros(0)
        reply["scores"] = np.frombuffer(parts[3], np.float64) if n else np.zeros(0)
        return reply
