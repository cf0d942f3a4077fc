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
import atexit
import contextlib
import gc
import os
import sys
import traceback
from collections.abc import Sequence
from typing import NoReturn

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
    program = argv is None  # the program itself, not a call from a test or a script
    if program:
        atexit.register(skip_final_collection)
    parser = build_parser()
    args = parser.parse_args(argv)
    status = run_command(args)
    if program and status in (0, 1) and getattr(args, "end_at_once", False):
        end_process(status)
    return status


def run_command(args: argparse.Namespace) -> int:
    """Run the parsed command; its exit status, every error one line on stderr."""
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


def end_process(status: int) -> NoReturn:
    """End a command that has closed everything it opened (``afe-lab run``: its tables
    written by a joined thread, its files closed) without Python's teardown, which clears
    the thousands of objects numba, llvmlite and pinocchio keep: 0.07 s of a warm 10 ms
    run (``afe-lab bench --only warm``).  Output streams are flushed first; exit handlers
    are not run (none of the command's output depends on one)."""
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError):  # a closed pipe: nothing to add
            stream.flush()
    os._exit(status)


def skip_final_collection() -> None:
    """At the program's exit, spare Python's last garbage collection of every object
    numba and pinocchio made (about 0.15 s of a 10 ms run's 1.2 s, measured with
    ``afe-lab bench --only warm``): the process ends, so the memory goes back to the
    system anyway.  Files are closed and threads joined before this runs (every command
    closes what it opens); objects still die by reference count as modules are cleared."""
    gc.freeze()
