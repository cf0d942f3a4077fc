"""``afe-lab sweep SCENARIO --grid …``: a grid of settings simulated in parallel
(DIR/results.csv, DIR/map.html), or with ``--bench`` the sweep's throughput; what it
prints, and what Ctrl-C keeps."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..report.sweep_map import DEFAULT_METRIC  # a constant: plotly is not imported


def add_parser(commands: argparse._SubParsersAction) -> None:
    """The ``sweep`` sub-command and its options."""
    parser = commands.add_parser("sweep", help="simulate a grid of settings in parallel")
    parser.description = ("Simulate every point of a grid of settings in parallel and write "
                          "DIR/results.csv and DIR/map.html.")
    parser.add_argument("scenario", help="a scenario or lesson name, or a TOML file")
    parser.add_argument("--grid", action="append", metavar="KEY=START:STOP:N[:log]",
                        help="a grid axis (repeat for more axes); KEY=A,B,C lists values")
    parser.add_argument("--set", action="append", metavar="KEY=VALUE",
                        help="override a key at every point")
    parser.add_argument("--workers", type=int, default=None,
                        help="worker processes (default: every core)")
    parser.add_argument("--executor", choices=("local", "dask"), default=None,
                        help="local process pool (default) or a Dask cluster")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="a running Dask scheduler, e.g. tcp://10.0.0.5:8786 (implies "
                             "--executor dask; without it a local Dask cluster starts)")
    parser.add_argument("--resume", action="store_true",
                        help="keep the finished rows of DIR/results.csv, run the rest")
    parser.add_argument("--out", default="out", metavar="DIR",
                        help="output folder (default ./out)")
    parser.add_argument("--metric", default=DEFAULT_METRIC,
                        help=f"the metric of map.html (default {DEFAULT_METRIC})")
    parser.add_argument("--no-map", action="store_true", help="skip map.html")
    parser.add_argument("--quiet", action="store_true", help="no progress or summary")
    parser.add_argument("--bench", type=int, default=None, metavar="POINTS",
                        help="instead of a sweep: points per minute of POINTS full runs with "
                             "1 and --workers workers, and the speed-up")
    parser.set_defaults(func=cmd_sweep)


def cmd_sweep(args: argparse.Namespace) -> int:
    """Run the sweep (or the bench); the exit status (130 after Ctrl-C, rows kept)."""
    from ..errors import ConfigError
    from ..report.sweep_map import map_summary, summary_text
    from ..sweep import bench, sweep
    from ..sweep.executors import default_workers
    from ..sweep.grid import SPEC_HELP
    from ..sweep.results import MAP, RESULTS, read_results

    executor = args.executor or ("dask" if args.scheduler else "local")
    if args.bench is not None:
        if args.bench < 1:
            raise ConfigError("--bench", f"must be >= 1 point, got {args.bench}")
        top = args.workers or default_workers()
        bench(args.bench, tuple(sorted({1, top})), args.scenario, args.set or [], executor)
        return 0
    if not args.grid:
        raise ConfigError("--grid", f"give at least one grid axis ({SPEC_HELP})")
    out = Path(args.out)
    try:
        rows = sweep(args.scenario, args.grid, overrides=args.set or [], workers=args.workers,
                     executor=executor, scheduler=args.scheduler, out=out, resume=args.resume,
                     metric=args.metric, progress=False if args.quiet else None,
                     write_map=not args.no_map)
    except KeyboardInterrupt:
        done = len(read_results(out / RESULTS)) if (out / RESULTS).is_file() else 0
        if done:
            print(f"interrupted: {done} finished rows kept in {out / RESULTS}; run the same "
                  "command with --resume to complete the sweep", file=sys.stderr)
        else:
            print("interrupted before any point finished", file=sys.stderr)
        return 130
    if not args.quiet:
        print(summary_text(map_summary(rows)), file=sys.stderr)
        errors = [r for r in rows if r["status"] == "error"]
        if errors:
            print(f"{len(errors)} points raised, e.g. {errors[0]['message']}", file=sys.stderr)
        print(f"wrote {out / RESULTS}" + ("" if args.no_map else f", {out / MAP}"),
              file=sys.stderr)
    return 0
