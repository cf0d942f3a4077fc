"""``afe-lab serve --controller FILE.py[:Class]``: a private lab that runs a student's
controller beside the built-in AFE (:class:`StudentLab`).

The student's code runs in this process, so it only ever comes from the command line of
the machine the lab runs on, and only a lab on that machine may run it:

* :func:`refuse_student_code` — ``--controller`` is refused (a one-line ConfigError,
  exit status 2) with a host beyond loopback, and with every option that serves a class
  (``--shared``, ``--processes`` other than 1, ``--max-students``, ``--keys``,
  ``--require-key``, ``--public-url``, ``--allow-origin``);
* nothing a browser sends names a file: the lab's TOML upload carries settings only (the
  schema has no key for code), and the file is the one given at launch.

:class:`StudentLab` is a :class:`~.lab.LabServer` whose sessions are
:class:`~.pair_session.PairSession` s (the student's class and the built-in law in
lockstep on the same settings, the file followed as it is saved) drawn by
:class:`~.pair_view.PairView` s.  It reads the file once before it binds: a first
version that does not load stops the launch with its file and line.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

from ..config.scenario import Scenario
from ..errors import ConfigError
from .access import is_loopback
from .console import banner
from .lab import LabServer
from .pair_session import POLL_PERIOD_S, PairSession, StudentSource
from .pair_view import PairView
from .session import LabSession

_WHY = "runs your code in a private lab on this machine only"


def refuse_student_code(host: str = "127.0.0.1", shared: bool = False,
                        processes: int | None = None, max_students: int | None = None,
                        keys_file: str | None = None, require_key: bool | None = None,
                        public_url: str | None = None,
                        allow_origins: Iterable[str] = ()) -> None:
    """Raise a one-line :class:`ConfigError` if a lab with these options may be reached
    by anyone but the user of this machine (``--controller`` needs a private lab)."""
    refused = [
        (not is_loopback(host), f"--host {host} (bind 127.0.0.1)"),
        (shared, "--shared"),
        (processes is not None and processes != 1, f"--processes {processes}"),
        (max_students is not None, "--max-students"),
        (keys_file is not None, "--keys"),
        (bool(require_key), "--require-key"),
        (public_url is not None, "--public-url"),
        (bool(tuple(allow_origins)), "--allow-origin"),
    ]
    found = [text for bad, text in refused if bad]
    if found:
        raise ConfigError("--controller", f"{_WHY}: not with {', '.join(found)} (a lab "
                          "that serves a class never runs a student's file)")


class StudentLab(LabServer):
    """A lab on loopback whose every tab runs ``controller`` (``FILE.py[:Class]``)
    beside the built-in AFE; the other arguments are :class:`~.lab.LabServer`'s (no
    ``shared``; the host must be loopback).  ``poll_period`` [s]: how often the file is
    read for changes."""

    view_class = PairView

    def __init__(self, controller: str | Path, lesson: str = "paper-sim1",
                 robot: str | None = None, host: str = "127.0.0.1", port: int = 8080,
                 *, poll_period: float = POLL_PERIOD_S, **options: Any) -> None:
        if options.pop("shared", False):
            refuse_student_code(shared=True)
        refuse_student_code(host, public_url=options.get("public_url"),
                            allow_origins=options.get("allow_origins", ()))
        super().__init__(lesson, robot, host, port, False, **options)
        self.controller = str(controller)
        self.poll_period = float(poll_period)
        self.source: StudentSource | None = None

    def start(self) -> StudentLab:
        # the first version must load: a broken file stops here, with its file and line
        self.source = StudentSource(self.controller, "controller", self.poll_period)
        from ..exercises.runner import warm_up

        warm_up()  # the external step compiled before a tab waits for it
        super().start()
        return self

    def make_session(self, scenario: Scenario) -> LabSession:
        assert self.source is not None, "the lab is not started"
        return PairSession(scenario, self.source, ring_seconds=self.ring_seconds,
                           window=self.window, points=self.points, limits=self.limits,
                           dt_floor=self.dt_floor)

    def _banner(self, workers: int) -> None:
        """The lab's banner (no instructor's link: nobody else drives a private lab), with
        the student's file and class."""
        assert self.scenario is not None and self.source is not None
        text = banner(self.scenario, False, self.url, self.host, self.port,
                      f"{workers} stepping loop{'s' if workers > 1 else ''}",
                      key_required=self.require_key)
        mine = (f"  yours    {self.source.name}: {self.source.cls.__name__}, beside the "
                "built-in AFE; save the file and the lab reloads it\n")
        print(text.replace("  stop     Ctrl-C", mine + "  stop     Ctrl-C"), flush=True)


def start_student_lab(controller: str | Path, lesson: str = "paper-sim1",
                      robot: str | None = None, host: str = "127.0.0.1", port: int = 8080,
                      **options: Any) -> StudentLab:
    """Start a :class:`StudentLab` and return at once (for tests and :mod:`.launch`)."""
    return StudentLab(controller, lesson, robot, host, port, **options).start()
