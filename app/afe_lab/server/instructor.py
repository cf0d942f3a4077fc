"""The instructor's page of the lab: ``/instructor``, opened with the instructor's link
that ``afe-lab serve`` prints.

It heads with "N students" and shows a row per student of the whole class (every lab
process: :mod:`.class_board`): the lesson, the simulated time, the status (running,
paused, completed, diverged), which of the lesson's checks the last finished run
passes, and when the student last changed something.  Below it the instructor pushes a
lesson, or one of its task presets, to every student, and downloads the class's results
as CSV.

A page opened without the instructor's key shows a one-line note and nothing of the
class; every action checks the client's role again, and every value the page sends is
checked against the catalog (:func:`~.class_board.checked_push`).

:func:`install_instructor_view` is the lab's ``on_start`` hook (``functools.partial``
with the launch's board folder, so that :mod:`.multi` can hand it to each process).
"""

from __future__ import annotations

import contextlib
import html
import logging
import threading
import time
from pathlib import Path
from typing import Any

import viser

from ..errors import ConfigError
from .access import INSTRUCTOR
from .class_board import ClassBoard, class_csv, lesson_presets
from .class_reveal import ALL_ANSWERS, answer_tasks

log = logging.getLogger("afe_lab.server")

PAGE = "/instructor"
NO_PRESET = "(the lesson's own settings)"
_STATUS_COLOURS = {"running": "#2b8a3e", "paused": "#e67700", "completed": "#555555",
                   "diverged": "#c92a2a"}


def install_instructor_view(folder: str, lab: Any) -> InstructorView:
    """``on_start`` hook: serve :data:`PAGE` in this lab process and join the board."""
    view = InstructorView(Path(folder), lab)
    lab.add_page(PAGE, view.connect, view.disconnect)
    view.board.start()
    return view


def page_link(link: str) -> str:
    """The instructor's link (``…/?token=K``) to the instructor's page
    (``…/instructor?token=K``)."""
    base, sep, query = link.partition("?")
    return f"{base.rstrip('/')}{PAGE}{sep}{query}"


def _ago(seconds: float) -> str:
    if seconds < 60:
        return f"{seconds:.0f} s ago"
    if seconds < 3600:
        return f"{seconds / 60:.0f} min ago"
    return f"{seconds / 3600:.1f} h ago"


def class_table(rows: list[dict[str, Any]], now: float | None = None) -> str:
    """The page's table: "N students", then a row per student."""
    now = time.time() if now is None else now
    n = len(rows)
    head = f"<div style='font-size:1.15em;font-weight:600;margin:0.2em 0 0.5em'>{n} " \
           f"student{'' if n == 1 else 's'}</div>"
    if not rows:
        return head + "<div style='font-size:0.85em;color:#555'>Nobody has opened the " \
            "lab yet: give the students the link afe-lab serve printed.</div>"
    labs = {port: k for k, port in enumerate(sorted({int(r["lab"]) for r in rows}), start=1)}
    cells = []
    for r in rows:
        status = html.escape(r["status"])
        colour = _STATUS_COLOURS.get(r["status"], "#222222")
        checks = r.get("checks")
        if r.get("checking"):
            check_html = "<span style='color:#888'>checking…</span>"
        elif checks is None:
            check_html = "<span style='color:#888'>—</span>"
        elif not checks:
            check_html = "<span style='color:#888'>no checks</span>"
        else:
            passed = sum(1 for _, ok in checks if ok)
            marks = "".join(
                f"<span title='{html.escape(name)}' style='color:"
                f"{'#2b8a3e' if ok else '#c92a2a'}'>{'✔' if ok else '✖'}</span>"
                for name, ok in checks)
            failed = ", ".join(html.escape(name) for name, ok in checks if not ok)
            check_html = f"{passed}/{len(checks)} {marks}" + (
                f"<br><small style='color:#c92a2a'>failed: {failed}</small>" if failed else "")
        changed = time.strftime("%H:%M:%S", time.localtime(r["last_change"]))
        cells.append(
            "<tr style='border-top:1px solid #e6e6e6'>"
            f"<td>#{int(r['session'])}<br><small style='color:#888' title='port "
            f"{int(r['lab'])}'>lab {labs[int(r['lab'])]}</small></td>"
            f"<td>{html.escape(str(r['lesson']))}</td>"
            f"<td style='font-family:monospace;text-align:right'>{r['t_s']:.1f}&nbsp;s</td>"
            f"<td><span style='color:{colour};font-weight:600'>{status}</span></td>"
            f"<td>{check_html}</td>"
            f"<td>{changed}<br><small style='color:#888'>"
            f"{_ago(max(0.0, now - r['last_change']))}</small></td></tr>")
    return (head + "<table style='font-size:0.8em;border-collapse:collapse;width:100%;"
            "line-height:1.3' cellpadding='3'><tr style='text-align:left;color:#555'>"
            "<th>student</th><th>lesson</th><th>sim time</th><th>status</th>"
            "<th>checks passed</th><th>last change</th></tr>" + "".join(cells) + "</table>")


class InstructorView:
    """The instructor's pages of one lab process and its side of the class board."""

    def __init__(self, folder: Path, lab: Any) -> None:
        self.lab = lab
        self.board = ClassBoard(folder, lab, on_tick=self.refresh)
        self.pages: dict[int, InstructorPage] = {}
        self._lock = threading.Lock()

    def connect(self, client: Any, decision: Any) -> None:
        if decision.role != INSTRUCTOR:
            client.gui.add_markdown("**The instructor's page**  \n<small>It opens with the "
                                    "instructor's link (afe-lab serve prints it); the "
                                    "students' lab is at the address without "
                                    "/instructor.</small>")
            return
        page = InstructorPage(self, client)
        with self._lock:
            self.pages[client.client_id] = page
        page.build()
        page.show(class_table(self.board.class_rows()))

    def disconnect(self, client: Any) -> None:
        with self._lock:
            self.pages.pop(client.client_id, None)

    def is_instructor(self, event: Any) -> bool:
        client = getattr(event, "client", None)
        return client is not None and self.lab.role_of(client.client_id) == INSTRUCTOR

    def refresh(self) -> None:
        """Every board period: the table of every instructor page of this process."""
        with self._lock:
            pages = list(self.pages.values())
        if not pages:
            return
        table = class_table(self.board.class_rows())
        for page in pages:
            page.show(table)


class InstructorPage:
    """One instructor tab: the class table, the push controls, the CSV download."""

    def __init__(self, view: InstructorView, client: Any) -> None:
        self.view = view
        self.client = client
        self.table: Any = None
        self.lesson: Any = None
        self.preset: Any = None
        self.answer: Any = None
        self._shown = ""
        self._busy = threading.Lock()

    def build(self) -> None:
        gui = self.client.gui
        lab = self.view.lab
        gui.add_markdown("**The class** <small>· afe-lab, the instructor's view</small>")
        self.table = gui.add_html("")
        lessons = tuple(lab.menu.names) if lab.menu is not None else ()
        with gui.add_folder("Push to every student"):
            first = lab.lesson if lab.lesson in lessons else (lessons[0] if lessons else "")
            self.lesson = gui.add_dropdown("Lesson", lessons or ("",), initial_value=first)
            self.preset = gui.add_dropdown("Task preset", self._presets(first),
                                           initial_value=NO_PRESET)
            self.lesson.on_update(self._on_lesson)
            push = gui.add_button("Push to every student",
                                  hint="Every student's lab opens this lesson (with the "
                                  "preset, if one is chosen) and restarts.")
            push.on_click(self._on_push)
        with gui.add_folder("Reveal an answer to every student"):
            self.answer = gui.add_dropdown("Answer to reveal", self._answers(first),
                                           initial_value=ALL_ANSWERS,
                                           hint="Of the lesson chosen above: every "
                                           "student's panel shows it within a second.")
            reveal = gui.add_button("Reveal to every student",
                                    hint="The answer appears in every student's Tasks "
                                    "folder and worksheet, for this lesson.")
            reveal.on_click(self._on_reveal)
        download = gui.add_button("Download the class's results (CSV)",
                                  icon=viser.Icon.FILE_DOWNLOAD)
        download.on_click(self._on_download)

    def _answers(self, lesson: str) -> tuple[str, ...]:
        return (ALL_ANSWERS, *(t for _, t in answer_tasks(self.view.lab.menu, lesson)))

    def _presets(self, lesson: str) -> tuple[str, ...]:
        return (NO_PRESET, *lesson_presets(self.view.lab.menu, lesson))

    def show(self, table: str) -> None:
        if table != self._shown and self.table is not None:
            self._shown = table
            with contextlib.suppress(Exception):  # the tab has just gone
                self.table.content = table

    def _notify(self, title: str, body: str, colour: str = "blue") -> None:
        with contextlib.suppress(Exception):
            self.client.add_notification(title, body, color=colour, with_close_button=True,
                                         auto_close_seconds=15.0)

    # -------------------------------------------------------------- actions
    def _on_lesson(self, event: Any) -> None:
        if not self.view.is_instructor(event):
            return
        with contextlib.suppress(Exception):
            self.preset.options = self._presets(str(self.lesson.value))
            self.preset.value = NO_PRESET
            self.answer.options = self._answers(str(self.lesson.value))
            self.answer.value = ALL_ANSWERS

    def _on_push(self, event: Any) -> None:
        if not self.view.is_instructor(event):
            return
        preset = self.preset.value
        try:
            lesson, preset = self.view.board.push(self.lesson.value,
                                                  None if preset == NO_PRESET else preset)
        except ConfigError as exc:
            self._notify("Push refused", str(exc), "red")
            return
        n = len(self.view.board.class_rows())
        self._notify("Pushed to the class", f"{lesson}" + (f", preset {preset!r}" if preset
                     else "") + f": every student's lab ({n} now) opens it within a "
                     "second.")

    def _on_reveal(self, event: Any) -> None:
        if not self.view.is_instructor(event):
            return
        try:
            lesson, names = self.view.board.reveal(self.lesson.value, self.answer.value)
        except ConfigError as exc:
            self._notify("Reveal refused", str(exc), "red")
            return
        self._notify("Revealed to the class", f"{lesson}: {len(names)} answer(s) shown in "
                     "every student's panel within a second.")

    def _on_download(self, event: Any) -> None:
        if not self.view.is_instructor(event) or not self._busy.acquire(blocking=False):
            return
        try:
            data = class_csv(self.view.board.class_rows())
            stamp = time.strftime("%Y%m%d-%H%M%S")
            self.client.send_file_download(f"afe-lab-class-{stamp}.csv", data,
                                           save_immediately=True)
        except Exception as exc:
            log.warning("class download failed: %r", exc)
            self._notify("Download failed", repr(exc), "red")
        finally:
            self._busy.release()
