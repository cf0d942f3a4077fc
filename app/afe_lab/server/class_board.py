"""The class as the instructor sees it, across every lab process of one ``afe-lab serve``.

The lab processes share nothing (:mod:`.multi`), so they meet in a private folder that
``afe-lab serve`` creates for the launch (mode 700, removed at the end):

* every second each lab process writes ``lab-<port>.json``: one row per student it
  holds (:func:`student_row`) — lesson, simulated time, status, the lesson's checks on
  the last finished run, the time of the student's last change;
* the instructor's page, in whichever process the front sent it to, reads every file
  written in the last :data:`STALE_S` seconds (:meth:`ClassBoard.class_rows`): the whole
  class, whichever process holds each student;
* a push (a lesson, or a lesson's task preset, for everyone) is ``push.json`` with a
  new sequence number; every process applies it once to its own students, and a student
  who arrives later (or whose lab process was restarted) starts where the push put the
  class (:meth:`ClassBoard.arrival_start`).

A push names a lesson of the lab's menu and, optionally, one of that lesson's task
presets (by its title): both are checked against the catalog where the instructor's
page receives them and again where each process applies them; nothing else is accepted.
The lesson's checks are evaluated once per run, when the simulated time reaches the
lesson's end time (the lab's simulation runs on past it) or the run diverges, on the
trace from t = 0 to that time (:mod:`.class_checks`, off the lab's hot paths): before
that a row shows none.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import logging
import os
import threading
import time
from pathlib import Path
from typing import Any

from ..errors import ConfigError, short_repr
from .access import STUDENT
from .class_checks import RunChecker
from .class_reveal import add_reveal, apply_reveals, checked_reveal, read_reveals

log = logging.getLogger("afe_lab.server")

#: how often each lab process writes its rows and looks for a push [s]
BOARD_PERIOD_S = 1.0
#: a lab process's rows older than this are not shown (the process died or hangs) [s]
STALE_S = 5.0
PUSH_FILE = "push.json"


def lesson_presets(menu: Any, lesson: str) -> list[str]:
    """The titles of the task presets of ``lesson`` (a name of the lab's menu)."""
    from ..course.catalog import load_lesson

    path = menu.paths.get(lesson) if isinstance(lesson, str) else None
    if path is None:
        return []
    try:
        return [t.title for t in load_lesson(path, render=False).presets]
    except ConfigError:
        return []


def checked_push(menu: Any, lesson: Any, preset: Any) -> tuple[str, str | None]:
    """``(lesson, preset title or None)`` if both are the catalog's (a value from a
    browser), else ConfigError naming the valid values."""
    if not isinstance(lesson, str) or lesson not in menu.paths:
        raise ConfigError("lesson", f"no lesson {short_repr(lesson, 60)}; lessons: "
                          f"{menu.names}")
    if preset in (None, ""):
        return lesson, None
    presets = lesson_presets(menu, lesson)
    if not isinstance(preset, str) or preset not in presets:
        raise ConfigError("preset", f"lesson {lesson!r} has no task preset "
                          f"{short_repr(preset, 60)}; presets: {presets}")
    return lesson, preset


def student_sessions(lab: Any) -> list[tuple[int, Any]]:
    """``(client id, session)`` of every student tab of the lab (connected with the
    students' key to the lab's own page; in shared mode they share one session)."""
    out = []
    for cid, session in lab.sessions.items():
        decision = lab.connection(cid)
        if decision is not None and decision.role == STUDENT and decision.page == "/":
            out.append((cid, session))
    return out


def session_status(session: Any) -> str:
    """running | paused | completed | diverged."""
    status = session.sim.state.status
    if status in ("diverged", "completed"):
        return str(status)
    return "running" if session.playing else "paused"


def _write_json(path: Path, data: Any) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(data))
    os.replace(tmp, path)


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


class ClassBoard:
    """One lab process's side of the board (see the module docstring).

    Args:
        folder: the launch's board folder.
        lab: the started :class:`~.lab.LabServer`.
        on_tick: called after every period (the instructor pages refresh).
    """

    def __init__(self, folder: Path, lab: Any, on_tick: Any = None) -> None:
        self.folder = Path(folder)
        self.lab = lab
        self.on_tick = on_tick
        self.file = self.folder / f"lab-{lab.port}.json"
        self._seen: dict[int, tuple[Any, float]] = {}  # session id -> (signature, time)
        self.checker = RunChecker(self.folder)
        push = _read_json(self.folder / PUSH_FILE)
        self.applied_seq = int(push.get("seq", 0)) if isinstance(push, dict) else 0
        self.pushes_applied = 0
        #: the last push (lesson, preset): where a student who arrives later starts
        self.pushed: tuple[str, str | None] | None = None
        self._arrival: tuple[tuple[str, str | None], Any] | None = None  # cached start
        self._arrival_lock = threading.Lock()
        if isinstance(push, dict):  # a restarted lab process: the push stands
            with contextlib.suppress(ConfigError):
                self.pushed = checked_push(lab.menu, push.get("lesson"), push.get("preset"))
        lab.arrival = self.arrival_start
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="afe-lab-class-board",
                                        daemon=True)

    def start(self) -> ClassBoard:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self.checker.stop()
        with contextlib.suppress(OSError):
            self.file.unlink()

    # ------------------------------------------------------------ this process
    def student_rows(self) -> list[dict[str, Any]]:
        """One row per student of this lab process (the instructor's tabs not)."""
        lab = self.lab
        rows = []
        now = time.time()
        students = student_sessions(lab)
        live = set()
        for _cid, session in students:
            live.add(session.id)
            sim = session.sim
            signature = (session.resets, session.layout, session.values, session.playing,
                         id(sim.scenario))
            seen = self._seen.get(session.id)
            if seen is None or seen[0] != signature:
                seen = (signature, now)
                self._seen[session.id] = seen
            checks: list[tuple[str, bool]] | None = None
            checking = False
            if sim.finished or sim.t >= session.lesson_duration:
                checks = self.checker.result(session, (session.resets, id(sim)))
                checking = checks is None
            rows.append({
                "student": f"{lab.port}-{session.id}", "session": session.id,
                "lab": lab.port, "lesson": lab.lesson_of(session),
                "t_s": round(float(sim.t), 3), "duration_s": float(session.lesson_duration),
                "status": session_status(session), "checks": checks, "checking": checking,
                "last_change": seen[1],
            })
        for gone in set(self._seen) - live:
            self._seen.pop(gone, None)
            self.checker.forget(gone)
        return rows

    def publish(self) -> None:
        _write_json(self.file, {"lab": self.lab.port, "at": time.time(),
                                "rows": self.student_rows()})

    # ---------------------------------------------------------------- the class
    def class_rows(self) -> list[dict[str, Any]]:
        """Every lab process's rows written in the last :data:`STALE_S` seconds."""
        rows: list[dict[str, Any]] = []
        now = time.time()
        for path in sorted(self.folder.glob("lab-*.json")):
            data = _read_json(path)
            if isinstance(data, dict) and now - float(data.get("at", 0)) < STALE_S:
                rows.extend(data.get("rows", []))
        rows.sort(key=lambda r: (r["lab"], r["session"]))
        return rows

    def push(self, lesson: Any, preset: Any) -> tuple[str, str | None]:
        """Push a lesson (and maybe one of its task presets) to every student of the
        class (values from the instructor's browser: checked against the catalog)."""
        lesson, preset = checked_push(self.lab.menu, lesson, preset)
        _write_json(self.folder / PUSH_FILE, {"seq": time.time_ns(), "lesson": lesson,
                                              "preset": preset})
        return lesson, preset

    def reveal(self, lesson: Any, title: Any) -> tuple[str, list[str]]:
        """Reveal a task's answer (a title, or every answer of the lesson) to the whole
        class (values from the instructor's browser: checked against the catalog)."""
        lesson, names = checked_reveal(self.lab.menu, lesson, title)
        add_reveal(self.folder, lesson, names)
        return lesson, names

    def apply_push(self) -> None:
        """Apply a new ``push.json`` to this process's students, once."""
        push = _read_json(self.folder / PUSH_FILE)
        if not isinstance(push, dict) or int(push.get("seq", 0)) <= self.applied_seq:
            return
        self.applied_seq = int(push["seq"])
        try:
            lesson, preset = checked_push(self.lab.menu, push.get("lesson"),
                                          push.get("preset"))
        except ConfigError as exc:
            log.warning("class board: ignored a push: %s", exc)
            return
        self.pushed = (lesson, preset)
        sessions = {id(s): s for _, s in student_sessions(self.lab)}
        scenario = self._pushed_scenario() if preset is not None else None
        for session in sessions.values():
            try:
                self.lab.switch_lesson(session, lesson)
                if scenario is not None:
                    session.replace_scenario(scenario)
                session.post("info", "From the instructor", f"opened the lesson {lesson!r}"
                             + (f" with the task preset {preset!r}" if preset else "") + ".")
            except ConfigError as exc:
                log.warning("class board: push to session %s refused: %s", session.id, exc)
        self.pushes_applied += 1
        log.info("the instructor pushed %s%s to %d students", lesson,
                 f" (preset {preset!r})" if preset else "", len(sessions))

    def arrival_start(self) -> tuple[Any, str, str] | None:
        """Where a student who arrives now starts: (scenario, lesson, note) of the last
        push, or None before any (the lab's own lesson)."""
        pushed = self.pushed
        if pushed is None:
            return None
        lesson, preset = pushed
        note = f"the class is on the lesson {lesson!r}" + (
            f" with the task preset {preset!r}" if preset else "") + "."
        return self._pushed_scenario(), lesson, note

    def _pushed_scenario(self) -> Any:
        """The scenario of the last push (its lesson's, or its task preset's), built once
        per push."""
        pushed = self.pushed
        assert pushed is not None
        with self._arrival_lock:
            if self._arrival is None or self._arrival[0] != pushed:
                lesson, preset = pushed
                if preset is None:
                    scenario = self.lab.menu.scenario(lesson)
                else:
                    from ..course.catalog import load_lesson

                    scenario = load_lesson(self.lab.menu.paths[lesson], render=False) \
                        .preset_scenario(preset)
                self._arrival = (pushed, scenario)
            return self._arrival[1]

    def _run(self) -> None:
        while not self._stop.wait(BOARD_PERIOD_S):
            if self.lab.stopped or not self.folder.is_dir():  # the launch has ended
                self.stop()
                return
            try:
                self.apply_push()
                apply_reveals(read_reveals(self.folder),
                              [s for _, s in student_sessions(self.lab)])
                self.publish()
                if self.on_tick is not None:
                    self.on_tick()
            except Exception as exc:  # the board must not end: log and go on
                log.warning("class board: %r", exc)


def class_csv(rows: list[dict[str, Any]]) -> bytes:
    """The class's results: one row per student, one column per check of any lesson
    (pass | fail | empty: the run has not finished, or its lesson has no such check)."""
    names: list[str] = []
    for r in rows:
        for name, _ in r.get("checks") or []:
            if name not in names:
                names.append(name)
    out = io.StringIO()
    w = csv.writer(out)
    w.writerow(["student", "lab_port", "lesson", "sim_time_s", "duration_s", "status",
                "checks_passed", "checks_total", "last_change_utc",
                *(f"check: {n}" for n in names)])
    for r in rows:
        checks = dict(r.get("checks") or [])
        w.writerow([r["student"], r["lab"], r["lesson"], f"{r['t_s']:.3f}",
                    f"{r['duration_s']:g}", r["status"],
                    sum(checks.values()) if r.get("checks") is not None else "",
                    len(checks) if r.get("checks") is not None else "",
                    time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(r["last_change"])),
                    *("" if n not in checks else ("pass" if checks[n] else "fail")
                      for n in names)])
    return out.getvalue().encode()
