"""``graspapp serve``: the pipeline kept loaded behind a ZeroMQ REP socket (schema:
``graspapp.server``; a client: ``graspapp.client``).

    graspapp serve [--bind 127.0.0.1:5555] [--robot fr3] [--generator G] [--ranker R] [--set ...]

It binds 127.0.0.1 unless ``--bind`` names another address (``0.0.0.0:5555`` for every
interface: only on a network you trust).
"""

from __future__ import annotations

import sys

from graspapp.cli.common import add_config_args, pipeline_config
from graspapp.errors import InputError


def add_parser(sub) -> None:
    p = sub.add_parser("serve", help="a warm grasp server (ZeroMQ): captures in, ranked grasps out")
    p.add_argument("--bind", default="127.0.0.1:5555", help="HOST:PORT to listen on (default 127.0.0.1:5555)")
    p.add_argument("--robot", help="robot whose gripper the grasps are for (default: config, fr3)")
    p.add_argument("--generator", help="grasp generator backend (default: config)")
    p.add_argument("--ranker", help="grasp ranker (default: config)")
    p.add_argument("--max-requests", type=int, default=None, help="stop after this many (default: serve forever)")
    add_config_args(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from graspapp.pipeline import Pipeline
    from graspapp.server import GraspServer

    host, _, port = args.bind.rpartition(":")
    if not host or not port.isdigit():
        raise InputError(f"--bind '{args.bind}' must be HOST:PORT, e.g. 127.0.0.1:5555")
    try:
        import zmq  # noqa: F401
    except ImportError:
        raise InputError("graspapp serve needs pyzmq: pip install 'graspapp[serve]'") from None
    cfg = pipeline_config(args, robot=args.robot, **{"generator.name": args.generator, "ranking.name": args.ranker})
    pipe = Pipeline(cfg)
    pipe.warm_up()  # the first request should not pay the model's first call
    server = GraspServer(pipe, f"tcp://{host}:{port}")
    print(f"graspapp serve: {cfg.generator.name} + {cfg.ranking.name} for {cfg.robot}, listening on tcp://{host}:{port}",
          file=sys.stderr, flush=True)
    try:
        server.serve(args.max_requests)
    finally:
        server.close()
    return 0
