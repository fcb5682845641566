"""Headless Chromium driven over the DevTools protocol (Debian's chromium-headless-shell):
open a page and take screenshots until one passes a check, so a slow, loaded machine
waits for the page instead of shooting it half-drawn. The browser is started here and
stopped by its PID."""

from __future__ import annotations

import base64
import io
import json
import os
import shutil
import signal
import socket
import subprocess
import time
import urllib.request

import numpy as np

CHROMIUM = shutil.which("chromium-headless-shell") or shutil.which("chromium")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def shoot_until(url: str, check, path, seconds: float = 180.0) -> np.ndarray:
    """Load ``url`` (1280 x 800) and screenshot it every 2 s until ``check(image)`` passes;
    returns that image (also written to ``path``), or raises check's last AssertionError."""
    from PIL import Image
    from websockets.sync.client import connect

    port = free_port()
    browser = subprocess.Popen([CHROMIUM, "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
                                "--use-angle=swiftshader", "--window-size=1280,800", f"--remote-debugging-port={port}",
                                "--remote-debugging-address=127.0.0.1", "about:blank"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        t_end = time.monotonic() + seconds
        targets = None
        while targets is None:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=5) as r:
                    targets = [t for t in json.load(r) if t["type"] == "page"] or None
            except OSError:
                if time.monotonic() > t_end:
                    raise
                time.sleep(0.3)
        with connect(targets[0]["webSocketDebuggerUrl"], max_size=None, open_timeout=30) as ws:
            ids = iter(range(1, 10**6))

            def call(method: str, **params):
                i = next(ids)
                ws.send(json.dumps({"id": i, "method": method, "params": params}))
                while True:
                    msg = json.loads(ws.recv(timeout=60))
                    if msg.get("id") == i:
                        return msg.get("result", {})

            call("Page.navigate", url=url)
            while True:
                time.sleep(2.0)
                png = base64.b64decode(call("Page.captureScreenshot", format="png")["data"])
                img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)
                try:
                    check(img)
                    path.write_bytes(png)
                    return img
                except AssertionError:
                    if time.monotonic() > t_end:
                        path.write_bytes(png)
                        raise
    finally:
        os.killpg(browser.pid, signal.SIGKILL)  # the browser started above, and its children
        browser.wait()
