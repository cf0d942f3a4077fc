"""``afe-lab serve``: the browser lab (one simulation per browser, or ``--shared``)."""

from __future__ import annotations

import argparse


def add_parser(commands: argparse._SubParsersAction) -> None:
    """The ``serve`` sub-command and its options."""
    p = commands.add_parser(
        "serve", help="start the browser lab",
        description="Start the browser lab. Bound beyond loopback (or behind a reverse "
                    "proxy) it needs the link it prints, which carries this launch's key; "
                    "the instructor's link (printed too) carries the instructor's key. "
                    "See docs/classroom.md.")
    p.add_argument("--lesson", default="paper-sim1", help="lesson to open (default paper-sim1)")
    p.add_argument("--robot", default=None, help="robot to start with (scara, phantom)")
    p.add_argument("--host", default="127.0.0.1",
                   help="address to bind (default 127.0.0.1; 0.0.0.0 for a classroom)")
    p.add_argument("--port", type=int, default=8080, help="port (default 8080, next free)")
    p.add_argument("--shared", action="store_true",
                   help="one simulation for every browser, driven from the presenter link")
    p.add_argument("--processes", type=int, default=None,
                   help="lab processes behind the one URL (default: 3 on a machine with "
                        "two cores or more, 1 with --shared or --public-url)")
    p.add_argument("--max-students", type=int, default=None, metavar="N",
                   help="students the lab takes (default 60 over the default processes; "
                        "30 per lab process with --processes); more get 'the lab is "
                        "full'")
    p.add_argument("--frame-rate", type=float, default=None, metavar="HZ",
                   help="frames a second each page gets, the arm and the charts (default "
                        "22, 5 to 30); a large class on a small machine keeps its "
                        "simulations in real time at a lower rate (docs/classroom.md)")
    p.add_argument("--allow-origin", action="append", default=[], metavar="URL",
                   help="another origin whose pages may open the lab (repeatable), e.g. "
                        "https://course.example.edu")
    p.add_argument("--public-url", default=None, metavar="URL",
                   help="the URL students use when a reverse proxy serves the lab, e.g. "
                        "https://labs.example.edu/lab1/ (a path prefix is fine)")
    p.add_argument("--keys", default=None, metavar="FILE",
                   help="read the student and instructor keys from FILE (created if "
                        "missing), to share them between lab hosts; default: new keys")
    p.add_argument("--require-key", action="store_true", default=None,
                   help="need the key on loopback too (a shared login machine)")
    p.add_argument("--controller", default=None, metavar="FILE.py[:CLASS]",
                   help="run your controller live beside the built-in AFE, reloaded when "
                        "the file is saved (docs/exercises.md); a private lab: loopback "
                        "only, none of the options above that serve a class")
    p.set_defaults(func=cmd_serve)


def cmd_serve(args: argparse.Namespace) -> int:
    """Serve until Ctrl-C."""
    # at once, before the imports (seconds) and a first compile (minutes)
    print(f"afe-lab: starting the lab (lesson {args.lesson})…", flush=True)
    from ..server.launch import serve

    serve(lesson=args.lesson, robot=args.robot, host=args.host, port=args.port,
          shared=args.shared, processes=args.processes, allow_origins=args.allow_origin,
          public_url=args.public_url, keys_file=args.keys, require_key=args.require_key,
          max_students=args.max_students, controller=args.controller,
          frame_rate=args.frame_rate)
    return 0
