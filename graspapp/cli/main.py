"""Entry point of the ``graspapp`` command."""

from __future__ import annotations

import argparse
import os
import sys

from graspapp import __version__
from graspapp.errors import GraspAppError


def build_parser() -> argparse.ArgumentParser:
    from graspapp.cli import bench, calibrate, data, evaluate, grasp, info, pick, report, serve, train, trial, view

    parser = argparse.ArgumentParser(prog="graspapp", description="GraspLDM grasp synthesis carried to a robot.")
    parser.add_argument("--version", action="version", version=f"graspapp {__version__}")
    sub = parser.add_subparsers(dest="verb", required=True)
    trial.add_parser(sub)
    grasp.add_parser(sub)
    pick.add_parser(sub)
    calibrate.add_parser(sub)
    serve.add_parser(sub)
    view.add_parser(sub)
    report.add_parser(sub)
    info.add_parser(sub)
    bench.add_parser(sub)
    data.add_parser(sub)
    train.add_parser(sub)
    evaluate.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run one command; returns its exit code (2: bad input, with a one-line message)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        code = args.func(args)
    except GraspAppError as e:
        print(f"graspapp: error: {e}", file=sys.stderr)
        code = 2
    except KeyboardInterrupt:
        print("graspapp: interrupted; finished work is saved, rerun the same command to resume", file=sys.stderr)
        code = 130
    return code or 0


def run() -> None:
    """The console command: ``main`` then a hard exit, because OMPL's nanobind bindings
    print "leaked instance" noise at interpreter exit. Call ``main`` from Python: this
    ends the process."""
    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":
    run()
