"""The command line: ``afe-lab serve | run | lessons | exercises | exercise | grade | sweep |
bench | schema``.

One module per command (:mod:`.serve`, :mod:`.run`, :mod:`.lessons`, :mod:`.exercises`
(``exercises`` and ``exercise new``), :mod:`.grade`, :mod:`.sweep`, :mod:`.bench`,
:mod:`.schema`), each with ``add_parser`` (its sub-parser and options) and its command
function; the machinery a command needs (the simulator, plotly, viser,
Dask) is imported when the command runs, so ``afe-lab --help`` imports none of it.

Every user error (bad scenario, key, value, file; an input so large or deeply nested
that Python runs out of memory or recursion) is one line ``error: …`` on stderr and exit
status 2; no tracebacks.  ``afe-lab run`` exits 0 when the run completed and every check
passed, 1 when it diverged or a check failed (``summary.json`` says which); Ctrl-C exits
130; a bug of afe-lab is one line ``error: internal error …`` and status 3
(``AFE_LAB_TRACEBACK=1`` prints its traceback).
"""

from __future__ import annotations

import argparse
import os
import sys
import traceback
from collections.abc import Sequence

from ..errors import AfeLabError, shorten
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
        print(f"error: {shorten(str(exc))}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
    except (RecursionError, MemoryError) as exc:
        print(f"error: the input is too large or nested too deeply ({type(exc).__name__})",
              file=sys.stderr)
        return 2
    except OSError as exc:  # a file or folder that cannot be read or written
        where = f": {exc.filename}" if exc.filename else ""
        print(f"error: {exc.strerror or exc}{where}", file=sys.stderr)
        return 2
    except Exception as exc:
        if os.environ.get("AFE_LAB_TRACEBACK"):
            traceback.print_exc()
        print(f"error: internal error ({type(exc).__name__}: {shorten(str(exc), 200)}); "
              "AFE_LAB_TRACEBACK=1 shows where", file=sys.stderr)
        return 3
