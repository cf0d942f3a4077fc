"""The command line: ``afe-lab serve | run | lessons | sweep | bench | schema``.

Every user error (bad scenario, key, value, file) is one line ``error: …`` on stderr
and exit status 2; no tracebacks.  ``afe-lab run`` exits 0 when the run completed and
every check passed, 1 when it diverged or a check failed (``summary.json`` says which).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..errors import AfeLabError


def _progress_bar(label: str) -> Any:
    """A one-line progress bar on a terminal; silent otherwise."""
    if not sys.stderr.isatty():
        return None
    start = time.perf_counter()

    def show(fraction: float) -> None:
        width = 30
        done = int(round(fraction * width))
        elapsed = time.perf_counter() - start
        sys.stderr.write(f"\r{label} [{'#' * done}{'.' * (width - done)}] "
                         f"{100 * fraction:5.1f}%  {elapsed:5.1f} s")
        if fraction >= 1.0:
            sys.stderr.write("\n")
        sys.stderr.flush()

    return show


def cmd_run(args: argparse.Namespace) -> int:
    from ..analysis.summary import summarize
    from ..config.scenario import load_scenario
    from ..outputs import write_outputs
    from ..simulation import Simulation

    scenario = load_scenario(args.scenario, args.set or [])
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if not args.quiet:
        print(f"afe-lab: {scenario.name} ({scenario.get('robot')}), "
              f"{scenario.get('sim.duration'):g} s at dt = {scenario.get('sim.dt'):g} s",
              file=sys.stderr)
    sim = Simulation(scenario)
    progress = None if args.quiet else _progress_bar(scenario.name)
    trace = sim.run(progress=progress)
    summary = summarize(sim, trace)
    write_outputs(out, sim, trace, summary, report=not args.no_report)
    if not args.quiet:
        print(f"{summary['status']}: {summary['message']}", file=sys.stderr)
        for c in summary["checks"]:
            mark = "ok  " if c["passed"] else "FAIL"
            print(f"  [{mark}] {c['name']}: {c['value']!r} (limit {c['limit']})", file=sys.stderr)
        print(f"wrote {out}/trace.csv, summary.json" + ("" if args.no_report else ", report.html"),
              file=sys.stderr)
    # exit status for grading: 0 completed with every check passed, 1 otherwise
    passed = summary["status"] == "completed" and all(c["passed"] for c in summary["checks"])
    return 0 if passed else 1






def cmd_bench(args: argparse.Namespace) -> int:
    if args.clients:
        from ..server.bench import run_bench

        run_bench(args.clients, args.seconds, args.processes)
        return 0
    from ..config.values import parse_override
    from ..simulation import Simulation

    sim = Simulation(args.scenario, dict(parse_override(text) for text in args.set or []))
    sim.step(10)  # compilation and start-up are not timed
    sim.reset()
    steps = int(round(sim.duration / sim.dt))
    start = time.perf_counter()
    cpu0 = time.process_time()
    sim.run()
    wall = time.perf_counter() - start
    cpu = time.process_time() - cpu0
    print(f"scenario          {sim.scenario.name} ({sim.definition.name}), "
          f"control = {sim.scenario.get('sim.control')}")
    print(f"simulated         {sim.t:.3f} s in {steps} steps of {sim.dt * 1e3:g} ms "
          f"({sim.state.status})")
    print(f"wall time         {wall:.3f} s  (CPU {cpu:.3f} s)")
    print(f"time per step     {wall / steps * 1e6:.1f} µs")
    print(f"real-time factor  {sim.t / wall:.1f}x   (target >= 20x)")
    return 0


def cmd_schema(args: argparse.Namespace) -> int:
    from ..config.schema import schema_markdown

    text = schema_markdown()
    if args.out:
        Path(args.out).write_text(text)
    else:
        print(text, end="")
    return 0


def cmd_lessons(args: argparse.Namespace) -> int:
    from ..course.catalog import list_lessons

    lessons = list_lessons()
    if args.json:
        print(json.dumps([{k: les[k] for k in ("name", "title", "robot", "summary")}
                          for les in lessons], indent=2))
    else:
        width = max((len(les["name"]) for les in lessons), default=10)
        for les in lessons:
            print(f"{les['name']:<{width}}  [{les['robot']}]  {les['title']}")
    return 0


def cmd_serve(args: argparse.Namespace) -> int:
    from ..server.app import serve

    serve(lesson=args.lesson, robot=args.robot, host=args.host, port=args.port,
          shared=args.shared, processes=args.processes)
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from .sweep_cmd import main as sweep_main

    return sweep_main(args)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="afe-lab",
        description="Sensorless hybrid force/position control with an adaptive force "
                    "estimator (Dehghan, Danesh & Sheikholeslam, 2015).")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("serve", help="start the browser lab")
    p.add_argument("--lesson", default="paper-sim1", help="lesson to open (default paper-sim1)")
    p.add_argument("--robot", default=None, help="robot to start with (scara, phantom)")
    p.add_argument("--host", default="127.0.0.1",
                   help="address to bind (default 127.0.0.1; 0.0.0.0 for a classroom)")
    p.add_argument("--port", type=int, default=8080, help="port (default 8080, next free)")
    p.add_argument("--shared", action="store_true", help="one simulation for every browser")
    p.add_argument("--processes", type=int, default=None,
                   help="lab processes behind the one URL (default: 2 on a machine with "
                        "two cores or more, 1 with --shared)")
    p.set_defaults(func=cmd_serve)

    p = sub.add_parser("run", help="run a scenario headless")
    p.add_argument("scenario", help="a scenario or lesson name, or a TOML file")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a key")
    p.add_argument("--out", default="out", help="output folder (default ./out)")
    p.add_argument("--no-report", action="store_true", help="skip report.html")
    p.add_argument("--quiet", action="store_true", help="no progress or summary on stderr")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("lessons", help="list the lessons")
    p.add_argument("--json", action="store_true", help="machine-readable list")
    p.set_defaults(func=cmd_lessons)

    from .sweep_cmd import add_arguments

    p = sub.add_parser("sweep", help="simulate a grid of settings in parallel")
    add_arguments(p)
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("bench", help="measure the simulator's speed")
    p.add_argument("scenario", nargs="?", default="paper-sim1")
    p.add_argument("--set", action="append", metavar="KEY=VALUE")
    p.add_argument("--clients", type=int, nargs="*", default=None,
                   help="benchmark the lab server with N simulated clients (e.g. 1 10 30)")
    p.add_argument("--seconds", type=float, default=10.0, help="duration of a server bench")
    p.add_argument("--processes", type=int, default=None,
                   help="lab processes of a server bench (default: as afe-lab serve)")
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser("schema", help="print the scenario reference (Markdown)")
    p.add_argument("--out", default=None)
    p.set_defaults(func=cmd_schema)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except AfeLabError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
