"""The lab's "Download worksheet" button: the student's name (a text field, untrusted:
letters, digits, spaces and dashes only, at most :data:`NAME_MAX` characters) and the
same HTML worksheet ``afe-lab run LESSON --worksheet --student NAME`` writes
(:func:`afe_lab.course.worksheet.worksheet_html`: predictions, answers, check status,
the lesson's plots), from the runs this session graded
(:meth:`~.course_progress.LessonProgress.worksheet`), named ``worksheet-<name>.html``.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

import viser

from ..errors import ConfigError, shorten
from .course_progress import LessonProgress

#: the longest student name accepted [characters]
NAME_MAX = 60


def student_name(raw: Any) -> str:
    """The name typed into the lab, checked: letters (any alphabet), digits, spaces and
    dashes, 1–:data:`NAME_MAX` characters after trimming; ConfigError otherwise."""
    if not isinstance(raw, str):
        raise ConfigError("name", "must be text")
    if len(raw) > 4 * NAME_MAX:
        raise ConfigError("name", f"at most {NAME_MAX} characters, got {len(raw)}")
    bad = sorted({c for c in raw if not (c.isalpha() or c.isdigit() or c in " -")})
    if bad:
        shown = shorten("".join(bad[:10]), 20)
        raise ConfigError("name", f"only letters, digits, spaces and dashes; not {shown!r}")
    name = " ".join(raw.split(" ")).strip()
    name = " ".join(name.split())
    if not name:
        raise ConfigError("name", "type your name first (letters, digits, spaces, dashes)")
    if len(name) > NAME_MAX:
        raise ConfigError("name", f"at most {NAME_MAX} characters, got {len(name)}")
    return name


class WorksheetButton:
    """The name field and the download button (one worksheet at a time per panel)."""

    def __init__(self, gui: Any, session: Any, progress: LessonProgress,
                 notify: Callable[[str, str, str], None]) -> None:
        self.session: Any = session
        self.progress = progress
        self.notify = notify
        self._busy = threading.Lock()
        self.name = gui.add_text("Your name (worksheet)", "",
                                 hint="Letters, digits, spaces and dashes; at most "
                                      f"{NAME_MAX} characters.")
        self.button = gui.add_button(
            "Download worksheet (HTML)", icon=viser.Icon.FILE_DOWNLOAD,
            hint="Your predictions, the answers, the checks and the lesson's plots, in "
                 "one HTML file to hand in.")
        self.button.on_click(self._on_click)
        self.handles = [self.name, self.button]

    def _on_click(self, event: Any) -> None:
        s = self.session
        client = event.client
        if client is None or s is None:
            return
        try:
            name = student_name(self.name.value)
        except ConfigError as exc:
            self.notify("error", "Name refused", str(exc))
            return
        if not self._busy.acquire(blocking=False):
            return  # one worksheet at a time: it costs about a second of CPU
        try:
            filename, data = self.progress.worksheet(s, name)
            client.send_file_download(filename, data, save_immediately=True)
        except Exception as exc:
            self.notify("error", "Worksheet failed", shorten(repr(exc), 200))
        finally:
            self._busy.release()

    def detach(self) -> None:
        self.session = None
