"""``afe-lab run SCENARIO``: one scenario headless, its output folder written, the exit
status for grading (0: completed and every check passed; 1: diverged or a check failed)."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path


def add_parser(commands: argparse._SubParsersAction) -> None:
    """The ``run`` sub-command and its options."""
    p = commands.add_parser("run", help="run a scenario headless")
    p.add_argument("scenario", help="a scenario or lesson name, or a TOML file")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a key")
    p.add_argument("--out", default="out", help="output folder (default ./out)")
    p.add_argument("--no-report", action="store_true", help="skip report.html")
    p.add_argument("--quiet", action="store_true", help="no progress or summary on stderr")
    p.set_defaults(func=cmd_run)


def cmd_run(args: argparse.Namespace) -> int:
    """Run, write trace.csv, joints.csv, summary.json (and report.html); the exit status."""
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
            print(f"  [{mark}] {c['name']}: {check_value_text(c['value'])} "
                  f"({limit_text(c['limit'])})", file=sys.stderr)
        print(f"wrote {out}/trace.csv, summary.json" + ("" if args.no_report else ", report.html"),
              file=sys.stderr)
    # exit status for grading: 0 completed with every check passed, 1 otherwise
    passed = summary["status"] == "completed" and all(c["passed"] for c in summary["checks"])
    return 0 if passed else 1


def check_value_text(value: float | None) -> str:
    """A check's value for a terminal: 6 significant digits, "n/a" when it has none."""
    return "n/a" if value is None else f"{float(value):.6g}"


def limit_text(limit: float | dict[str, float] | None) -> str:
    """A check's limit for a terminal: ``limit 0.3``, ``limit 0.3 … 1.1``."""
    if isinstance(limit, dict):
        if "min" in limit and "max" in limit:
            return f"limit {limit['min']:.6g} … {limit['max']:.6g}"
        return "no limit"
    return "limit n/a" if limit is None else f"limit {float(limit):.6g}"


def _progress_bar(label: str) -> Callable[[float], None] | None:
    """A one-line progress bar on a terminal (``fn(fraction done)``); None otherwise."""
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
