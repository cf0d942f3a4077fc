"""``afe-lab bench``: speed as a user meets it, in one table (µs per step, end-to-end
real-time factor of ``afe-lab run``, warm start, cold compile, a sweep against the
machine's parallel ceiling; :mod:`afe_lab.speed`), or with ``--clients`` the lab
server's under N simulated browsers."""

from __future__ import annotations

import argparse
import json
import sys

#: ``--only`` choices (the table's rows; the default is all of them).
FIGURE_NAMES = ("step", "end-to-end", "warm", "cold", "sweep")


def add_parser(commands: argparse._SubParsersAction) -> None:
    """The ``bench`` sub-command and its options."""
    p = commands.add_parser("bench", help="measure the simulator's speed")
    p.add_argument("scenario", nargs="?", default="paper-sim1")
    p.add_argument("--set", action="append", metavar="KEY=VALUE")
    p.add_argument("--only", action="append", choices=FIGURE_NAMES, default=None,
                   help="measure only this figure (repeat for more): step, end-to-end, "
                        "warm, cold (compiles the kernel afresh, about a minute), sweep")
    p.add_argument("--json", metavar="FILE", default=None,
                   help="also write the figures to FILE as JSON")
    p.add_argument("--clients", type=int, nargs="*", default=None,
                   help="benchmark the lab server with N simulated clients (e.g. 1 10 30)")
    p.add_argument("--seconds", type=float, default=10.0, help="duration of a server bench")
    p.add_argument("--processes", type=int, default=None,
                   help="lab processes of a server bench (default: as afe-lab serve)")
    p.add_argument("--controller", metavar="FILE.py[:CLASS]",
                   help="time a Python controller (or observer) instead of the built-in law")
    p.add_argument("--frame-rate", type=float, default=None, metavar="HZ",
                   help="frames a second of a server bench's lab, as afe-lab serve "
                        "--frame-rate (default 22)")
    p.add_argument("--heavy", type=int, default=0, metavar="K",
                   help="of the --clients, K run the heaviest setting the lab allows; the "
                        "table reports the others")
    p.set_defaults(func=cmd_bench)


def cmd_bench(args: argparse.Namespace) -> int:
    """Print the table (each figure as it is measured), or run the server bench."""
    if args.frame_rate is not None and not args.clients:
        from ..errors import ConfigError

        raise ConfigError("--frame-rate", "is the lab's, for a server bench: give "
                          "--clients N too")
    if args.clients:
        from ..server.bench import run_bench

        run_bench(args.clients, args.seconds, args.processes, args.heavy, args.frame_rate)
        return 0
    from ..config.scenario import load_scenario
    from ..config.values import parse_override
    from ..speed import as_dict, speed_table

    if args.controller:
        from ..exercises.bench import bench_controller

        bench_controller(args.scenario, args.controller,
                         dict(parse_override(text) for text in args.set or []))
        return 0
    overrides = list(args.set or [])
    for text in overrides:
        parse_override(text)  # a bad --set is one error line, before anything runs
    load_scenario(args.scenario, overrides)
    figures = speed_table(args.scenario, overrides, args.only, sys.stdout)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(as_dict(figures), fh, indent=2)
    return 0
