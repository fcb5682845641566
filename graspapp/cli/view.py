"""``graspapp view``: the 3D viewer (viser) in the browser.

    graspapp view RUN_DIR | SCENE.npz | GRASPS.npz [--bind 127.0.0.1:8080] [--seconds S]

A trial folder shows each trial (chosen in the panel), a ``*_scene.npz`` one trial, and a
``graspapp grasp`` output its cloud and grasps. It listens on 127.0.0.1 unless ``--bind``
names another address. ``graspapp trial --view`` shows each trial as it finishes.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from graspapp.errors import InputError


def add_parser(sub) -> None:
    p = sub.add_parser("view", help="3D viewer (browser): cloud, grasps, robot and trajectories of a run")
    p.add_argument("path", type=Path, help="trial folder, *_scene.npz or a graspapp grasp output NPZ")
    add_view_args(p, "--bind")
    p.add_argument("--seconds", type=float, default=None, help="stop after this long (default: until Ctrl-C)")
    p.set_defaults(func=run)


def add_view_args(p, flag: str) -> None:
    p.add_argument(flag, dest="view_bind", default="127.0.0.1:8080", metavar="HOST:PORT",
                   help="where the viewer listens (default 127.0.0.1:8080)")


def open_viewer(bind: str):
    """A Viewer on HOST:PORT, with a one-line error when viser is missing or the port is taken."""
    host, _, port = bind.rpartition(":")
    if not host or not port.isdigit():
        raise InputError(f"'{bind}' must be HOST:PORT, e.g. 127.0.0.1:8080")
    try:
        from graspapp.viewer import Viewer
    except ImportError:
        raise InputError("graspapp view needs viser: pip install 'graspapp[view]'") from None
    try:
        viewer = Viewer(host, int(port))
    except OSError as e:
        raise InputError(f"cannot listen on {bind}: {e.strerror or e}; pick another port with HOST:PORT") from None
    print(f"graspapp view: open {viewer.url} in a browser (Ctrl-C to stop)", file=sys.stderr, flush=True)
    return viewer


def hold(viewer, seconds: float | None) -> None:
    """Serve until Ctrl-C (or ``seconds``), then stop the viewer."""
    try:
        t_end = time.monotonic() + (seconds if seconds is not None else float("inf"))
        while time.monotonic() < t_end:
            time.sleep(0.2)
    except KeyboardInterrupt:
        pass
    finally:
        viewer.close()


def run(args) -> int:
    from graspapp.viewer import load_scenes

    scenes = load_scenes(args.path)
    viewer = open_viewer(args.view_bind)
    for name, scene in scenes.items():
        viewer.add(scene, name)
    hold(viewer, args.seconds)
    return 0
