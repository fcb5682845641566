"""graspapp serve with graspapp.client, the server in its own process on 127.0.0.1: grasps for
a capture, an error reply for a bad request (and it serves on), concurrent clients never
mixed up, an oversized message refused."""

import json
import socket
import subprocess
import sys
import threading

import numpy as np
import pytest

pytest.importorskip("zmq", reason="pyzmq is not installed: pip install -e '.[test]'")

from graspapp.client import GraspClient, ServerError  # noqa: E402
from conftest import in_pipeline_order  # noqa: E402


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def server():
    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "graspapp.cli.main", "serve", "--bind", f"127.0.0.1:{port}",
                             "--generator", "antipodal", "--ranker", "analytic"], stderr=subprocess.PIPE, text=True)
    line = proc.stderr.readline()
    assert "listening on tcp://127.0.0.1" in line, line
    yield f"tcp://127.0.0.1:{port}"
    proc.terminate()
    proc.wait(10)


def test_grasps_for_a_capture(server, box_scene):
    obs, half, centre = box_scene
    with GraspClient(server) as c:
        r = c.grasps(obs.depth, obs.mask, obs.intrinsics.K, obs.T_world_cam, num_grasps=40)
    assert r["ok"] and r["frame"] == "world" and r["convention"] == "acronym" and 0 < r["count"] <= 40
    tcp = r["poses"][:, :3, 3] + r["poses"][:, :3, 2] * 0.1034
    assert np.all(np.abs(tcp - centre) <= half + 0.015) and in_pipeline_order(r)
    assert set(r["seconds"]) >= {"perceive", "generate", "rank"}


def test_a_bad_request_gets_an_error_and_the_server_serves_on(server, box_scene):
    obs, _, _ = box_scene
    with GraspClient(server) as c:
        with pytest.raises(ServerError, match="mask has 0 pixels"):
            c.grasps(obs.depth, np.zeros_like(obs.mask), obs.intrinsics.K)
        bad = c.request([b"not json", b"", b""])
        assert json.loads(bad[0])["ok"] is False
        assert c.grasps(obs.depth, obs.mask, obs.intrinsics.K)["count"] > 0   # still serving


def test_concurrent_clients_are_never_mixed_up(server, box_scene):
    """Four clients at once, each asking for a different number of grasps with a camera
    pose or without: each reply is its own request's."""
    obs, _, _ = box_scene
    results = {}

    def ask(k):
        with GraspClient(server) as c:
            results[k] = c.grasps(obs.depth, obs.mask, obs.intrinsics.K, obs.T_world_cam if k % 2 else None,
                                  num_grasps=10 + k)

    threads = [threading.Thread(target=ask, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(120)
    assert sorted(results) == [0, 1, 2, 3]
    for k, r in results.items():
        assert r["count"] <= 10 + k and r["frame"] == ("world" if k % 2 else "camera")


def test_an_oversized_message_is_refused(server):
    with GraspClient(server, timeout_ms=3000) as c:
        with pytest.raises(TimeoutError):
            c.request([b"{}", bytes(40 * 1024 * 1024), b""])   # over the 32 MB limit: dropped
    with GraspClient(server) as c:                                 # others are still served
        assert json.loads(c.request([b"{}", b"", b""])[0])["ok"] is False
