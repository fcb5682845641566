"""``graspapp list``: the registered robots, grippers, objects, generators and rankers."""

from __future__ import annotations


def add_parser(sub) -> None:
    p = sub.add_parser("list", help="list robots, grippers, objects, generators, rankers")
    p.add_argument("what", nargs="?", default="all",
                   choices=["all", "robots", "grippers", "objects", "generators", "rankers"])
    p.add_argument("--options", action="store_true", help="also list each generator's and ranker's options")
    p.set_defaults(func=run)


def run(args) -> int:
    from graspapp.generators import list_generators
    from graspapp.generators.base import REGISTRY as GENERATORS
    from graspapp.ranking import list_rankers
    from graspapp.ranking.rankers import REGISTRY as RANKERS
    from graspapp.robots import list_grippers, list_robots
    from graspapp.sim.objects import list_objects

    tables = {"robots": list_robots(), "grippers": list_grippers(), "objects": list_objects(),
              "generators": list_generators(), "rankers": list_rankers()}
    for name, items in tables.items():
        if args.what in ("all", name):
            print(f"{name}: {', '.join(items)}")
            registry = {"generators": GENERATORS, "rankers": RANKERS}.get(name)
            if args.options and registry:
                for item in items:
                    opts = ", ".join(f"{k}={v!r}" for k, v in registry.options(item).items())
                    print(f"    {item}: {opts or '(no options)'}")
    return 0
