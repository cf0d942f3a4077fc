"""``afe-lab serve``: the browser lab (one simulation per browser, or ``--shared``)."""

from __future__ import annotations

import argparse


def add_parser(commands: argparse._SubParsersAction) -> None:
    """The ``serve`` sub-command and its options."""
    p = commands.add_parser("serve", help="start the browser lab")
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


def cmd_serve(args: argparse.Namespace) -> int:
    """Serve until Ctrl-C."""
    from ..server.app import serve

    serve(lesson=args.lesson, robot=args.robot, host=args.host, port=args.port,
          shared=args.shared, processes=args.processes)
    return 0
