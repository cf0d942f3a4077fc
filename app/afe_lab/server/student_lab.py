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

import sys
import threading
import time
from collections.abc import Iterable
from pathlib import Path
from types import FrameType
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

#: a stepping pass that has not returned after this long is reported as stuck [s]
HANG_S = 3.0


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


def line_in(frame: FrameType | None, path: Path) -> str | None:
    """``FILE:LINE in FUNCTION`` of the innermost frame of ``frame``'s stack that runs in
    the file ``path`` (None when the stack is not in it)."""
    target = path.resolve()
    while frame is not None:
        code = frame.f_code
        try:
            here = Path(code.co_filename).resolve() == target
        except (OSError, ValueError):
            here = False
        if here:
            return f"{target.name}:{frame.f_lineno} in {code.co_name}"
        frame = frame.f_back
    return None


class StepWatch:
    """Tells the student when their code does not return: every half second it looks at
    the stepping loop, and a pass that has lasted :data:`HANG_S` seconds is reported to
    the tabs of that loop with the line of the student's file it is at (the lab cannot
    stop Python code that does not return; the tabs say how to go on), and again when
    it returns."""

    def __init__(self, lab: StudentLab, period: float = 0.5, hang_s: float = HANG_S) -> None:
        self.lab = lab
        self.period = float(period)
        self.hang_s = float(hang_s)
        #: thread ident -> (start of the reported pass, that loop's sessions)
        self.reported: dict[int | None, tuple[float, list[Any]]] = {}
        self.thread = threading.Thread(target=self._run, name="afe-lab-step-watch",
                                       daemon=True)

    def start(self) -> None:
        self.thread.start()

    def _run(self) -> None:
        lab = self.lab
        while not lab.stopped:
            time.sleep(self.period)
            if lab.stepper is not None:
                self.check(lab.stepper.ticks_in_progress(), time.monotonic())

    def check(self, ticks: list[tuple[threading.Thread, float, list[Any]]],
              now: float) -> None:
        """Report the passes stuck for :attr:`hang_s`, and the end of reported ones."""
        source = self.lab.source
        busy = {th.ident: (started, sessions) for th, started, sessions in ticks}
        for ident, (started, sessions) in list(self.reported.items()):
            if ident in busy and busy[ident][0] == started:
                continue  # still in that pass
            del self.reported[ident]
            for s in sessions:
                s.post("info", "Your code returned", f"after {now - started:.1f} s; the "
                       "lab goes on")
        for ident, (started, sessions) in busy.items():
            if now - started < self.hang_s or ident in self.reported:
                continue
            self.reported[ident] = (started, sessions)
            frame = sys._current_frames().get(ident) if ident is not None else None
            where = line_in(frame, source.path) if source is not None else None
            at = f" It is at {where}." if where else ""
            for s in sessions:
                s.post("error", "Your code has not returned",
                       f"the simulation's step has waited {now - started:.0f} s for your "
                       f"controller.{at} Save a fixed file; if the step never returns, stop "
                       "the lab (Ctrl-C) and start it again.")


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
        self.watch: StepWatch | None = None  # tells the tabs about a step that hangs

    def start(self) -> StudentLab:
        # the first version must load: a broken file stops here, with its file and line
        self.source = StudentSource(self.controller, "controller", self.poll_period)
        from ..exercises.runner import warm_up

        warm_up()  # the external step compiled before a tab waits for it
        super().start()
        self.watch = StepWatch(self)
        self.watch.start()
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
