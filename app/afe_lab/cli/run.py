"""``afe-lab run SCENARIO``: one scenario headless, its output folder written, the exit
status for grading (0: completed and every check passed; 1: diverged or a check failed)."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path

from .run_worksheet import add_worksheet_arguments, plan_worksheet, write_run_worksheet


def add_parser(commands: argparse._SubParsersAction) -> None:
    """The ``run`` sub-command and its options."""
    p = commands.add_parser("run", help="run a scenario headless")
    p.add_argument("scenario", help="a scenario or lesson name, or a TOML file")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a key")
    p.add_argument("--out", default="out", help="output folder (default ./out)")
    p.add_argument("--no-report", action="store_true", help="skip report.html")
    p.add_argument("--format", choices=("csv", "parquet"), default="csv",
                   help="the tables: trace.csv + joints.csv (default), or trace.parquet + "
                        "joints.parquet for long runs (needs pyarrow: the parquet extra)")
    p.add_argument("--quiet", action="store_true", help="no progress or summary on stderr")
    p.add_argument("--controller", metavar="FILE.py[:CLASS]",
                   help="your controller in place of the built-in law (docs/exercises.md)")
    p.add_argument("--observer", metavar="FILE.py[:CLASS]",
                   help="your force observer beside the controller (f_<a>_hat_mob)")
    add_worksheet_arguments(p)
    # the program ends as soon as the outputs are closed (cli.end_process)
    p.set_defaults(func=cmd_run, end_at_once=True)


def cmd_run(args: argparse.Namespace) -> int:
    """Run, write trace.csv, joints.csv, summary.json (and report.html); the exit status."""
    from ..import_costs import collector_paused

    with collector_paused():  # start-up: imports and the kernel's loading (import_costs)
        from ..analysis.summary import summarize
        from ..config.scenario import load_scenario
        from ..outputs import CsvStream, table_names, write_outputs
        from ..simulation import Simulation
        from ..warmup import ensure_compiled, kernel_cached

        fmt = getattr(args, "format", "csv")
        if fmt == "parquet":
            from ..trace import parquet_modules

            parquet_modules()  # pyarrow missing: say so before the run, not after
        scenario = load_scenario(args.scenario, args.set or [])
        worksheet = plan_worksheet(args)
        if args.controller or args.observer:  # a student's file: refused before it runs
            from ..exercises.runner import simulation_with

            sim = simulation_with(scenario, args.controller, args.observer)
        else:
            sim = Simulation(scenario)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if not args.quiet:
        print(f"afe-lab: {scenario.name} ({scenario.get('robot')}), "
              f"{scenario.get('sim.duration'):g} s at dt = {scenario.get('sim.dt'):g} s",
              file=sys.stderr)
    if not kernel_cached():
        if not args.quiet:
            print("afe-lab: compiling the simulator (once per version; under a minute on "
                  "two cores)", file=sys.stderr)
        ensure_compiled()
    bar = None if args.quiet else _progress_bar(scenario.name)
    # CSV tables are written while the run goes on (a writer thread); Parquet at the end
    stream = CsvStream(out, sim) if fmt == "csv" else None

    def on_chunk(fraction: float) -> None:
        if stream is not None:
            stream.feed(sim.trace)
        if bar is not None:
            bar(fraction)

    # The compiled step releases the GIL; between chunks this thread takes it back
    # from the writer.  Python hands the GIL over only every switch interval (5 ms by
    # default): with 1000-step chunks (~7 ms) the step waited nearly as long as it ran,
    # so: chunks of 5000 steps, and a 0.5 ms switch interval while the run lasts.
    interval = sys.getswitchinterval()
    if stream is not None:
        sys.setswitchinterval(5e-4)
    try:
        trace = sim.run(progress=on_chunk, chunk=5000)
        if stream is not None:
            stream.feed(trace)
    except BaseException:
        if stream is not None:
            stream.close(keep=False)
        raise
    finally:
        sys.setswitchinterval(interval)
    if stream is not None:
        stream.close()
    summary = summarize(sim, trace)
    write_outputs(out, sim, trace, summary, report=not args.no_report, fmt=fmt,
                  tables=stream is None)
    if not args.quiet:
        print(f"{summary['status']}: {summary['message']}", file=sys.stderr)
        for c in summary["checks"]:
            mark = "ok  " if c["passed"] else "FAIL"
            print(f"  [{mark}] {c['name']}: {check_value_text(c['value'])} "
                  f"({limit_text(c['limit'])})", file=sys.stderr)
        written = [*table_names(fmt), "summary.json"] + ([] if args.no_report else ["report.html"])
        print(f"wrote {out}/: {', '.join(written)}", file=sys.stderr)
    if worksheet is not None:
        write_run_worksheet(worksheet, sim, trace, summary, out, args.quiet)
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
