"""The lab's "Tasks" folder: each task of the lesson with its checks passing/failing as
the run goes, and, for a task with ``predict``, the prediction asked before the run
(a number box or a menu of the task's options), the result after it, and the answer
once the student has attempted it (:mod:`.course_progress` does the work; this module
only draws it).

Every value the browser sends is checked against the widget's own menu or range
(:meth:`~.course_progress.LessonProgress.parse`); a refused one is told in one line.
"""

from __future__ import annotations

import contextlib
import html
import time
from collections.abc import Callable
from typing import Any

import viser

from ..course.grading import answer_revealed
from ..course.lesson import Lesson, Task
from ..errors import ConfigError
from .course_progress import (
    PREDICTION_LIMIT,
    WORKER,
    LessonProgress,
    progress_for,
    session_job,
)
from .worksheet_button import WorksheetButton

#: the menu's first entry: no option chosen yet
CHOOSE = "— choose —"


def _mark(result: dict[str, Any] | None) -> str:
    if result is None:
        return "<span style='color:#777'>… (at the end of the run)</span>"
    if result.get("passed"):
        return "<span style='color:#1b7f3a;font-weight:600'>✓ passing</span>"
    return "<span style='color:#b3541e;font-weight:600'>✗ failing</span>"


def _value(result: dict[str, Any] | None) -> str:
    if result is None or result.get("value") is None:
        return ""
    return f" <span style='color:#777'>({result['value']:.4g})</span>"


class TasksPanel:
    """The "Tasks" folder of one panel.

    Args:
        gui: the target's GUI api (inside the folder it builds).
        session: the session (dropped by :meth:`detach`).
        lesson: the lesson (validated, with its answers: kept on the server).
        predict: whether to ask for predictions (a student's own tab, not a shared view).
        notify: ``notify(kind, title, body)`` of the panel.
        inline: renders one line of lesson Markdown as inline HTML.
    """

    def __init__(self, gui: Any, session: Any, lesson: Lesson, *, predict: bool,
                 notify: Callable[[str, str, str], None],
                 inline: Callable[[str], str]) -> None:
        self.gui = gui
        self.session: Any = session
        self.lesson = lesson
        self.progress: LessonProgress = progress_for(session, lesson)
        self.predict = predict
        self.notify = notify
        self.inline = inline
        self.handles: list[Any] = []
        self.header: Any = None
        self.rows: dict[str, dict[str, Any]] = {}
        self.worksheet: WorksheetButton | None = None
        self._shown = -1
        self._content: dict[int, str] = {}  # id(handle) -> what it shows (send changes only)

    def build(self) -> None:
        gui = self.gui
        self.header = self._add(gui.add_html(""))
        for i, task in enumerate(self.lesson.tasks, start=1):
            row: dict[str, Any] = {"task": task}
            row["title"] = self._add(gui.add_html(
                f"<div style='font-size:0.85em;margin-top:0.4em'><b>Task {i}: "
                f"{self.inline(task.title)}</b></div>"))
            row["checks"] = self._add(gui.add_html(""))
            if task.predict is not None and self.predict:
                row["input"] = self._add(self._input(task))
                button = self._add(gui.add_button(
                    "Predict and run", icon=viser.Icon.PLAYER_PLAY,
                    hint="Lock in your prediction and run the task's run from t = 0; "
                         "the result and the answer appear when it ends."))
                button.on_click(lambda e, t=task: self._on_predict(e, t))
                row["button"] = button
                row["result"] = self._add(gui.add_html(""))
            elif task.answer.strip() and self.predict:
                row["answer"] = self._add(gui.add_html(""))
            self.rows[task.name] = row
        if self.predict:  # a student's own tab: the worksheet to hand in
            self.worksheet = WorksheetButton(gui, self.session, self.progress, self.notify)
            self.handles += self.worksheet.handles
        self.refresh(force=True)

    def _input(self, task: Task) -> Any:
        pred = task.predict
        assert pred is not None
        if pred.kind == "choice":
            menu = [CHOOSE] + [f"({pred.option_key(i)}) {o.label}"
                               for i, o in enumerate(pred.options)]
            return self.gui.add_dropdown("Your prediction", tuple(menu), initial_value=CHOOSE,
                                         hint="What will the run show?")
        unit = f" [{pred.unit}]" if pred.unit else ""
        return self.gui.add_number(f"Your prediction{unit}", 0.0, min=-PREDICTION_LIMIT,
                                   max=PREDICTION_LIMIT, step=0.001,
                                   hint=f"Predict {pred.source} before the run.")

    def _add(self, handle: Any) -> Any:
        self.handles.append(handle)
        return handle

    def _set(self, handle: Any, content: str) -> None:
        """Show ``content`` (a message to the browser only when it changed)."""
        if self._content.get(id(handle)) != content:
            self._content[id(handle)] = content
            handle.content = content

    # ------------------------------------------------------------- actions
    def _on_predict(self, event: Any, task: Task) -> None:
        s = self.session
        if event.client is None or s is None:
            return
        raw = self.rows[task.name]["input"].value
        try:
            if raw == CHOOSE:
                raise ConfigError(task.name, "choose one of the task's options first")
            self.progress.start_attempt(s, task.name, raw)
        except ConfigError as exc:
            self.notify("error", "Prediction refused", str(exc))
            return
        self.refresh(force=True)

    # ------------------------------------------------------------- refresh
    def refresh(self, force: bool = False) -> None:
        """Queue an evaluation when one is due, and redraw what changed."""
        s, p = self.session, self.progress
        if s is None:
            return
        if p.due(time.monotonic()) and not WORKER.pending(id(p)):
            WORKER.submit(id(p), session_job(s, p.evaluate))
        if p.version == self._shown and not force:
            return
        self._shown = p.version
        with p.lock:
            live, attempt, grades = p.live, p.attempt, dict(p.grades)
            notice, revealed = p.notice, set(p.revealed)
        self._set(self.header, self._header(live, attempt, notice))
        results = {}
        if live is not None:
            results = {c["name"]: r for c, r in zip(self.lesson.checks, live.results,
                                                      strict=True)}
        for name, row in self.rows.items():
            task: Task = row["task"]
            self._set(row["checks"], self._checks_html(task, results, attempt, grades))
            if "result" in row:
                self._predict_row(row, task, attempt, grades.get(name), revealed)
            if "answer" in row:
                ended = live is not None and live.final and attempt is None
                self._set(row["answer"], self._answer_html(task, ended, revealed))

    def _header(self, live: Any, attempt: Any, notice: str) -> str:
        p = self.progress
        if attempt is not None:
            task = p.lesson.task(attempt.task)
            text = (f"Testing your prediction for “{html.escape(task.title)}”: the run goes "
                    f"to t = {attempt.duration:g} s; the checks and the result are hidden "
                    "until it ends.")
        elif live is None:
            text = "Checks: waiting for the run." if p.lesson.checks else ""
        else:
            state = "final" if live.final else "so far"
            text = (f"Checks of this run at t = {min(live.t, p.duration):.1f} s of "
                    f"{p.duration:g} s ({state}).")
        if notice:
            text += f"<br><span style='color:#b3541e'>{html.escape(notice)}</span>"
        return f"<div style='font-size:0.8em;color:#444'>{text}</div>"

    def _checks_html(self, task: Task, results: dict[str, Any], attempt: Any,
                     grades: dict[str, Any]) -> str:
        names = self.progress.check_names(task)
        if not names:
            return ""
        if attempt is not None:
            return "<div style='font-size:0.8em;color:#777'>checks hidden until the run " \
                   "ends</div>"
        if task.predict is not None and task.name not in grades:
            return "<div style='font-size:0.8em;color:#777'>checks shown after your " \
                   "prediction's run</div>"
        if not results:
            return ""
        lines = "".join(f"<div>{html.escape(n)}: {_mark(results.get(n))}"
                        f"{_value(results.get(n))}</div>" for n in names)
        return f"<div style='font-size:0.8em'>{lines}</div>"

    def _answer_html(self, task: Task, ended: bool, revealed: set[str]) -> str:
        """A task without a prediction: its answer once the run has reached the lesson's
        end (``reveal = "attempt"``), at once (``"always"``) or once the instructor has
        revealed it (``"instructor"``)."""
        if answer_revealed(task, ended, revealed):
            return ("<div style='font-size:0.85em;background:#f7f7ee;padding:4px'>"
                    f"<b>Answer:</b> {task.answer_html or html.escape(task.answer)}</div>")
        when = ("when the instructor reveals it" if task.reveal == "instructor"
                else "when the run reaches the lesson's end")
        return f"<div style='font-size:0.8em;color:#777'>the answer is shown {when}</div>"

    def _predict_row(self, row: dict[str, Any], task: Task, attempt: Any,
                     grade: dict[str, Any] | None, revealed: set[str]) -> None:
        ask = grade is None
        if row.get("asking") != ask:
            row["asking"] = ask
            for key in ("input", "button"):
                with contextlib.suppress(Exception):
                    row[key].visible = ask
        if grade is None:
            pred = task.predict
            running = attempt is not None and attempt.task == task.name
            what = "a number" if pred is not None and pred.kind == "number" else "an option"
            text = ("your prediction is being tested: the result appears when the run ends"
                    if running else f"predict ({what}) before the run; the result and the "
                    "answer are shown after it")
            shown = ""
            if task.name in revealed and task.answer.strip():  # the instructor chose to
                shown = ("<div style='font-size:0.85em;background:#f7f7ee;padding:4px'>"
                         "<b>Answer</b> (revealed by the instructor): "
                         f"{task.answer_html or html.escape(task.answer)}</div>")
            self._set(row["result"],
                      f"<div style='font-size:0.8em;color:#777'>{text}</div>{shown}")
            return
        ok = grade["status"] == "right"
        colour = "#1b7f3a" if ok else ("#b3541e" if grade["status"] == "wrong" else "#777")
        tol = f" (within {html.escape(grade['tolerance'])})" if grade["tolerance"] else ""
        parts = [f"<div style='font-size:0.85em'>Your prediction: "
                 f"<b>{html.escape(grade['prediction_text'])}</b><br>observed: "
                 f"<b>{html.escape(grade['observed_text'])}</b><br>"
                 f"<span style='color:{colour};font-weight:600'>"
                 f"{html.escape(grade['status'])}</span>{tol}"]
        if grade["message"]:
            parts.append(f"<br><small>{html.escape(grade['message'])}</small>")
        if grade["revealed"] and grade["answer"]:
            parts.append("<div style='background:#f7f7ee;padding:4px;margin-top:3px'>"
                         f"<b>Answer:</b> {grade['answer_html'] or html.escape(grade['answer'])}"
                         "</div>")
        elif grade["has_answer"]:
            parts.append("<br><small>the answer is revealed by the instructor</small>")
        parts.append("</div>")
        self._set(row["result"], "".join(parts))

    # -------------------------------------------------------------- cleanup
    def detach(self) -> None:
        self.session = None
        self.notify = _nothing
        if self.worksheet is not None:
            self.worksheet.detach()
            self.worksheet.notify = _nothing


def _nothing(*_args: Any) -> None:
    return None


def tasks_folder(gui: Any, session: Any, lesson: Lesson | None, add: Callable[[Any], Any], *,
                 predict: bool, notify: Callable[[str, str, str], None],
                 inline: Callable[[str], str]) -> TasksPanel | None:
    """The "Tasks" folder (expanded) of a lesson's panel; None for a plain scenario or a
    lesson without tasks.  ``add`` registers the folder with the panel (removed with it)."""
    if lesson is None or not lesson.tasks:
        return None
    panel = TasksPanel(gui, session, lesson, predict=predict, notify=notify, inline=inline)
    with add(gui.add_folder("Tasks", expand_by_default=True)):
        panel.build()
    return panel
