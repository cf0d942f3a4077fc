"""The command line: ``afe-lab serve | run | lessons | exercises | exercise | grade | sweep |
bench | schema``.

One module per command (:mod:`.serve`, :mod:`.run`, :mod:`.lessons`, :mod:`.exercises`
(``exercises`` and ``exercise new``), :mod:`.grade`, :mod:`.sweep`, :mod:`.bench`,
:mod:`.schema`), each with ``add_parser`` (its sub-parser and options) and its command
function; the machinery a command needs (the simulator, plotly, viser,
Dask) is imported when the command runs, so ``afe-lab --help`` imports none of it.

Every user error (bad scenario, key, value, file) is one line ``error: …`` on stderr
and exit status 2; no tracebacks.  ``afe-lab run`` exits 0 when the run completed and
every check passed, 1 when it diverged or a check failed (``summary.json`` says which);
Ctrl-C exits 130.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from ..errors import AfeLabError
from . import bench, exercises, grade, lessons, run, schema, serve, sweep

#: The sub-commands, in the order ``afe-lab --help`` lists them.
COMMANDS = (serve, run, lessons, exercises, grade, sweep, bench, schema)


def build_parser() -> argparse.ArgumentParser:
    """The ``afe-lab`` parser: every sub-command's ``func`` is set as a default."""
    parser = argparse.ArgumentParser(
        prog="afe-lab",
        description="Sensorless hybrid force/position control with an adaptive force "
                    "estimator (Dehghan, Danesh & Sheikholeslam, 2015).")
    commands = parser.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        command.add_parser(commands)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """``afe-lab``: parse ``argv`` (default ``sys.argv[1:]``), run the command, return its
    exit status; a user error is one line ``error: …`` and status 2."""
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
