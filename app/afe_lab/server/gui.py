"""The control panel of one view: run controls, readouts, the condition (12) indicator,
every control of :mod:`.controls`, and the export / upload buttons.

Three kinds (``mode``): ``"full"`` — a student's own tab, everything; ``"watch"`` — the
shared view every browser sees in ``--shared`` mode: the lesson, the readouts and the
downloads, nothing that drives; ``"drive"`` — the presenter's own controls beside it
(the instructor's connections only: each callback checks the client's role again).

Callbacks never touch the simulation: they hand the change to the session (which
coalesces and applies it at the stepper's next tick) and return.  A value set from
Python (``handle.value = …``, ``event.client is None``) is a display sync, not a
request, so twin widgets (K_e's log slider and its exact box) cannot loop.
"""

from __future__ import annotations

import contextlib
import html
import logging
import math
import threading
from collections.abc import Callable
from typing import Any

import viser

from ..colours import ESTIMATE, REAL, REFERENCE
from ..course.catalog import load_lesson
from ..course.markdown import render_markdown
from ..errors import ConfigError, shorten
from . import export
from .condition import condition_html, gain_condition
from .controls import Control
from .course_note import course_note, course_order
from .excitation_live import ExcitationPanel
from .lesson_controls import LESSON_GROUP, NAVIGATION, panel_controls
from .session import REFUSED, Frame, LabSession, refusal
from .tasks_panel import TasksPanel, tasks_folder

log = logging.getLogger("afe_lab.server")

EXPANDED = (LESSON_GROUP, "Controller gains", "Environment")
#: every icon the panel shows (the lab reads them before the first client connects)
PANEL_ICONS = (viser.Icon.PLAYER_PAUSE, viser.Icon.PLAYER_PLAY, viser.Icon.REFRESH,
               viser.Icon.RESTORE, viser.Icon.FILE_DOWNLOAD, viser.Icon.CHART_LINE,
               viser.Icon.DOWNLOAD, viser.Icon.UPLOAD)
_COLOURS = {"diverged": "red", "error": "orange", "warning": "yellow", "info": "blue"}


_LESSON_STYLE = ("<style>.afe-lesson h1{font-size:1.25em;margin:0.4em 0}"
                 ".afe-lesson h2{font-size:1.1em;margin:0.6em 0 0.3em}"
                 ".afe-lesson h3{font-size:1em}.afe-lesson pre{white-space:pre-wrap}</style>")


def _inline_html(text: str) -> str:
    """One line of lesson Markdown (with $…$ maths) as inline HTML."""
    out = render_markdown(text).strip()
    if out.startswith("<p>") and out.endswith("</p>"):
        out = out[3:-4]
    return out


def _nothing(*_args: Any) -> None:
    return None


class LabPanel:
    """Widgets of one view.

    Args:
        target: a ``ClientHandle`` (one student) or the ``ViserServer`` (shared mode).
        session: the session the widgets drive.
        lessons: lesson names for the lesson menu; robots: robot names.
        on_lesson: called with a lesson name, on_robot with a robot name (both restart).
        clients: returns the clients to notify (all of them in shared mode).
        mode: "full", "watch" or "drive" (see the module docstring).
        may_drive: whether a client may drive (checked on every action of a "drive"
            panel).
    """

    def __init__(self, target: Any, session: LabSession, *, lesson: str,
                 lessons: list[str], robots: list[str],
                 on_lesson: Callable[[str], None], on_robot: Callable[[str], None],
                 clients: Callable[[], list[Any]], mode: str = "full",
                 may_drive: Callable[[Any], bool] | None = None) -> None:
        if mode not in ("full", "watch", "drive"):
            raise ValueError(f"mode: {mode!r} is not full, watch or drive")
        self.mode = mode
        self.may_drive = may_drive
        self.status: Any = None
        self.play: Any = None
        self.reset_button: Any = None
        self.condition: Any = None
        self.lesson_obj: Any = None  # the Lesson (None: a plain scenario)
        self.tasks: TasksPanel | None = None
        self.excitation: ExcitationPanel | None = None
        self.target = target
        self.gui = target.gui
        self.session = session
        self.lesson = lesson
        self.lessons = lessons
        self.robots = robots
        self.on_lesson = on_lesson
        self.on_robot = on_robot
        self.clients = clients
        self.handles: list[Any] = []
        self.widgets: dict[str, Any] = {}
        self.controls: dict[str, Control] = {}
        self._status = ""
        self._condition_for: int | None = None
        self._playing: bool | None = None
        self._diverged_notes: list[Any] = []
        self._diverged = False
        self._resets = session.resets
        self._download_lock = threading.Lock()

    # ---------------------------------------------------------------- build
    def build(self) -> None:
        gui = self.gui
        sim = self.session.sim
        sc = sim.scenario
        title = sc.get("title") or sc.name
        drives, watches = self.mode != "watch", self.mode != "drive"
        if watches:
            self._add(gui.add_markdown(
                f"**{html.escape(str(title))}**  \n"
                f"<small>robot: {html.escape(sim.definition.title)} · session "
                f"#{self.session.id}</small>  \n<small>Arrows at the tool: <b "
                f"style='color:{REAL}'>real F</b>, <b style='color:{ESTIMATE}'>F̂ (AFE "
                f"estimate)</b>, <b style='color:{REFERENCE}'>F_d</b>; the wall turns "
                "orange in contact.</small>"
                + ("  \n<small><b>Shared lab</b>: the instructor drives this simulation; "
                   "everyone watches it.</small>" if self.mode == "watch" else "")))
        else:
            self._add(gui.add_markdown("**Presenter controls**  \n<small>Only your link "
                                       "drives the shared simulation; everyone sees it."
                                       "</small>"))
        self._add_lesson_text()
        if watches:
            self.status = self._add(gui.add_html(self._status_html(self.session.frame())))
        # the lesson's [[lesson.controls]] first; its settings decide the generic ones
        self.cs = panel_controls(sim, self.robots, self.lesson_obj)
        if drives:
            self.play = self._add(gui.add_button("Pause", icon=viser.Icon.PLAYER_PAUSE,
                                                 hint="Pause / resume the simulation."))
            self.play.on_click(self._on_play)
            self.reset_button = self._add(gui.add_button(
                "Reset", icon=viser.Icon.REFRESH,
                hint="Back to t = 0 with the current settings."))
            self.reset_button.on_click(self._on_reset)
            self.controls = self.cs.by_name()
            for c in self.cs.controls:
                if c.group == "Run":
                    self._add_control(c)
        if watches:
            self.condition = self._add(gui.add_html(""))
            self._refresh_condition(force=True)
            self.excitation = ExcitationPanel(gui)  # (6), at a low rate off the step loop
            self._add(self.excitation.handle)
        if drives:  # the lesson's own controls, before its tasks
            self._add_group(LESSON_GROUP)
        if watches:
            # the lesson's tasks, checks live, predictions (a student's own tab)
            self.tasks = tasks_folder(gui, self.session, self.lesson_obj, self._add,
                                      predict=self.mode == "full", notify=self.notify,
                                      inline=_inline_html)
        for group in self.cs.groups() if drives else ():
            if group not in ("Run", NAVIGATION, LESSON_GROUP):
                self._add_group(group)
        label = {"full": "Lesson, export and upload", "watch": "Export",
                 "drive": "Lesson and upload"}[self.mode]
        with self._add(gui.add_folder(label, expand_by_default=False)):
            if drives:
                self._add_menus()
            if watches:
                self._add_downloads()
            if drives:
                up = self._add(gui.add_upload_button(
                    "Upload setup (TOML)", icon=viser.Icon.UPLOAD,
                    mime_type=".toml,text/plain,application/toml",
                    hint="Restore a setup downloaded from the lab."))
                up.on_upload(self._on_upload)

    def _add_group(self, group: str) -> None:
        """A folder of the controls of ``group`` (nothing when it has none)."""
        controls = [c for c in self.cs.controls if c.group == group]
        if controls:
            with self._add(self.gui.add_folder(group, expand_by_default=group in EXPANDED)):
                for c in controls:
                    self._add_control(c)

    def _add_menus(self) -> None:
        gui = self.gui
        if self.lessons:
            ordered = tuple(course_order(self.lessons))  # the course's path first
            menu = self._add(gui.add_dropdown(
                "Lesson (restarts)", ordered,
                initial_value=self.lesson if self.lesson in ordered else ordered[0],
                hint="Open another lesson: restarts the run. The lessons of the course's "
                "recommended path come first, in its order (afe-lab lessons)."))
            menu.on_update(lambda e, h=menu: self._guard(e, self.on_lesson, h.value))
            note = course_note(self.lesson)
            if note is not None:
                self._add(gui.add_markdown(note))
        for c in self.cs.controls:  # the robot menu, beside the lesson menu
            if c.group == NAVIGATION:
                self._add_control(c)
        b = self._add(gui.add_button("Restore lesson settings", icon=viser.Icon.RESTORE,
                                     hint="Back to the lesson's own settings, t = 0."))
        b.on_click(lambda e: self._guard(e, self.on_lesson, self.lesson, programmatic=True))

    def _add_downloads(self) -> None:
        for label, fn, icon in (
            ("Download run (CSV)", export.csv_file, viser.Icon.FILE_DOWNLOAD),
            ("Download plots (HTML report)", export.html_file, viser.Icon.CHART_LINE),
            ("Download setup (TOML)", export.toml_file, viser.Icon.DOWNLOAD),
        ):
            btn = self._add(self.gui.add_button(label, icon=icon))
            btn.on_click(lambda e, fn=fn: self._download(e, fn))

    def _add_lesson_text(self) -> None:
        """The lesson's text and its tasks, with a button per preset (if it is a lesson);
        a "drive" panel has the presets only, a "watch" panel the text only."""
        try:
            lesson = load_lesson(self.lesson)
        except (ConfigError, OSError, ValueError):
            return  # a plain scenario or an uploaded file: no text to show
        self.lesson_obj = lesson
        gui = self.gui
        if self.mode == "drive" and not any(task.preset for task in lesson.tasks):
            return
        label = "Task presets" if self.mode == "drive" else f"Lesson: {lesson.title}"
        with self._add(gui.add_folder(label, expand_by_default=False)):
            if self.mode != "drive":
                self._add(gui.add_html(f"{_LESSON_STYLE}<div class='afe-lesson' "
                                       f"style='font-size:0.85em'>{lesson.html}</div>"))
            for i, task in enumerate(lesson.tasks, start=1):
                body = task.html or html.escape(task.text)
                title = _inline_html(task.title)
                if self.mode != "drive":
                    self._add(gui.add_html(
                        f"<div class='afe-task' style='font-size:0.85em'><b>Task {i}: "
                        f"{title}</b><br>{body}</div>"))
                if task.preset and self.mode != "watch":
                    keys = ", ".join(f"{k} = {v}" for k, v in task.preset.items())
                    b = self._add(gui.add_button(f"Load task {i} preset",
                                                 icon=viser.Icon.PLAYER_PLAY,
                                                 hint=f"Restart with {keys}"))
                    b.on_click(lambda e, t=task: self._guard(e, self._load_preset, lesson, t))

    def _load_preset(self, lesson: Any, task: Any) -> None:
        s = self.session
        if s is None:
            return
        s.replace_scenario(lesson.preset_scenario(task.name or task.title))
        s.post("info", f"Task preset: {task.title}",
               ", ".join(f"{k} = {v}" for k, v in task.preset.items()))

    def _add(self, handle: Any) -> Any:
        self.handles.append(handle)
        return handle

    def _add_control(self, c: Control) -> None:
        gui = self.gui
        hint, off = c.hint or None, c.locked  # a locked control: shown, disabled
        if c.kind in ("slider", "log_slider"):
            h = gui.add_slider(c.label, min=c.min, max=c.max, step=c.step,
                               initial_value=float(c.initial), marks=c.marks, hint=hint,
                               disabled=off)
        elif c.kind == "number":
            h = gui.add_number(c.label, float(c.initial), min=c.min, max=c.max, step=c.step,
                               hint=hint, disabled=off)
        elif c.kind == "checkbox":
            h = gui.add_checkbox(c.label, bool(c.initial), hint=hint, disabled=off)
        elif c.kind == "dropdown":
            h = gui.add_dropdown(c.label, c.options, initial_value=str(c.initial), hint=hint,
                                 disabled=off)
        elif c.kind == "text":
            h = gui.add_text(c.label, str(c.initial), hint=hint, disabled=off)
        else:  # pragma: no cover - a new kind without a widget
            raise ValueError(f"unknown control kind {c.kind!r}")
        self._add(h)
        self.widgets[c.name] = h
        h.on_update(lambda e, c=c, h=h: self._on_control(e, c, h))

    # ------------------------------------------------------------- callbacks
    def _allowed(self, event: Any) -> bool:
        """Whether the client behind ``event`` may drive this panel's session (a "drive"
        panel asks ``may_drive`` at every action: the role, not the widget, decides)."""
        if self.mode == "watch":
            return False
        if self.mode == "drive":
            client = getattr(event, "client", None)
            return client is not None and self.may_drive is not None and \
                bool(self.may_drive(client))
        return True

    def _guard(self, event: Any, fn: Callable[..., None], *args: Any,
               programmatic: bool = False) -> None:
        if (event.client is None and not programmatic) or not self._allowed(event):
            return
        try:
            fn(*args)
        except ConfigError as exc:
            self.notify("error", "Setting refused", str(exc))
        except Exception as exc:
            log.warning("GUI action failed: %r", exc)
            self.notify("error", "Action failed", shorten(repr(exc), 200))

    def _on_control(self, event: Any, c: Control, h: Any) -> None:
        s = self.session
        if event.client is None or s is None:  # a display sync, or the client has gone
            return
        if not self._allowed(event):
            return
        try:
            value = c.to_value(h.value)
        except (TypeError, ValueError, OverflowError) as exc:
            text = str(exc)
            self.notify("error", "Value refused", shorten(
                text if text.startswith(c.label) else f"{c.label}: {text}", 200))
            return
        kind = c.target[0]
        try:
            if kind == "key":
                s.request({c.target[1]: value})
            elif kind == "signal":
                s.request_signal(c.target[1], c.target[2], value)
            elif kind == "table":
                s.request_table(c.target[1], c.target[2], value)
            elif kind == "axis":
                s.request_axis(c.target[1], c.target[2], bool(value))
            elif kind == "speed":
                s.set_speed(value)
            elif kind == "robot":
                self._guard(event, self.on_robot, str(value))
        except (ConfigError, TypeError, ValueError) as exc:
            self.notify("error", "Value refused", f"{c.label}: {exc}")
            return
        if c.pair and c.pair in self.widgets:
            twin = self.controls[c.pair]
            with contextlib.suppress(Exception):
                self.widgets[c.pair].value = twin.to_display(value)

    def _on_play(self, event: Any) -> None:
        s = self.session
        if s is None or not self._allowed(event):
            return
        if s.sim.finished:  # nothing to resume: a diverged or completed run restarts
            s.request_reset()
            s.set_playing(True)
        else:
            s.set_playing(not s.playing)

    def _on_reset(self, event: Any) -> None:
        s = self.session
        if s is None or not self._allowed(event):
            return
        s.request_reset()
        s.set_playing(True)

    def _download(self, event: Any, fn: Callable[[LabSession], tuple[str, bytes]]) -> None:
        client = event.client if event.client is not None else self.target
        s = self.session
        if s is None:
            return
        # one download at a time per panel: a report costs about a second of CPU, and a
        # client clicking (or scripting clicks) faster must not queue hundreds of them
        if not self._download_lock.acquire(blocking=False):
            return
        try:
            name, data = fn(s)
            client.send_file_download(name, data, save_immediately=True)
        except Exception as exc:
            log.warning("download failed: %r", exc)
            self.notify("error", "Download failed", repr(exc))
        finally:
            self._download_lock.release()

    def _on_upload(self, event: Any) -> None:
        s = self.session
        if s is None or not self._allowed(event):
            return
        f = event.target.value
        try:
            scenario = export.scenario_from_upload(f.name, f.content, self.robots)
            s.limits.check_dt(float(scenario.get("sim.dt")), s.dt_floor,
                              str(f.name)[:60])
        except REFUSED as exc:  # ConfigError, or a value Python could not handle
            self.notify("error", "Upload refused", refusal(exc))
            return
        s.replace_scenario(scenario)

    # ---------------------------------------------------------- notifications
    def notify(self, kind: str, title: str, body: str) -> None:
        for client in self.clients():
            try:
                h = client.add_notification(
                    title, body, color=_COLOURS.get(kind, "blue"), with_close_button=True,
                    auto_close_seconds=None if kind == "diverged" else 10.0)
            except Exception:
                continue
            if kind == "diverged":
                self._diverged_notes.append(h)

    # ------------------------------------------------------------- refresh
    def refresh(self, frame: Frame) -> None:
        text = self._status_html(frame)
        if text != self._status and self.status is not None:
            self._status = text
            self.status.content = text
        if frame.resets != self._resets:
            self._resets = frame.resets
            for h in self._diverged_notes:
                with contextlib.suppress(Exception):
                    h.remove()
            self._diverged_notes = []
        if frame.playing != self._playing and self.play is not None:
            self._playing = frame.playing
            self.play.label = "Pause" if frame.playing else "Play"
            self.play.icon = viser.Icon.PLAYER_PAUSE if frame.playing else viser.Icon.PLAYER_PLAY
        diverged = frame.status == "diverged"
        if diverged != self._diverged and self.reset_button is not None:
            self._diverged = diverged
            self.reset_button.color = "red" if diverged else None
        self._refresh_condition()
        if self.tasks is not None:
            self.tasks.refresh()
        if self.excitation is not None:
            self.excitation.refresh(self.session)

    def _refresh_condition(self, force: bool = False) -> None:
        s = self.session
        if s is None or self.condition is None:
            return
        sid = id(s.sim.scenario)
        if not force and sid == self._condition_for:
            return
        self._condition_for = sid
        try:
            with s.lock:
                rows = gain_condition(s.sim)
            text = condition_html(rows)
        except Exception as exc:
            text = f"<div style='font-size:0.8em'>Condition (12): unavailable ({exc!r})</div>"
        self.condition.content = text

    def _status_html(self, f: Frame) -> str:
        if f.status == "diverged":
            line = f"<span style='color:#c92a2a;font-weight:600'>✖ {html.escape(f.message)}"\
                   "</span><br><small>Press Reset to start again.</small>"
        elif f.status == "completed":
            line = f"<span style='color:#555'>■ {html.escape(f.message)}</span>"
        elif f.playing:
            rate = f" · {f.rtf:.2f}× real time" if f.rtf > 0 else ""
            if f.limit == "cpu":
                rate += " (held to a student's CPU budget: a larger dt runs faster)"
            elif 0 < f.rtf < 0.95 * f.speed:
                rate += " (the server is busy: the simulation runs slower)"
            line = f"<span style='color:#2b8a3e'>● running at {f.speed:.1f}×</span>" \
                   f"<small>{rate}</small>"
        else:
            line = "<span style='color:#e67700'>❚❚ paused</span>"
        extra = ""
        if f.pending_reset:
            extra = "<br><small>changed: " + ", ".join(html.escape(k) for k in f.pending_reset)\
                    + " (applies at the next Reset)</small>"
        contact = " · <b>in contact</b>" if f.contact else ""
        t = math.floor(f.t * 10) / 10
        return (f"<div style='font-size:0.85em;line-height:1.4'>"
                f"<span style='font-family:monospace;font-size:1.1em'>t = {t:8.1f} s</span>"
                f"{contact}<br>{line}{extra}</div>")

    def detach(self) -> None:
        """Forget the session and the callbacks' targets (the client has gone, or the
        panel is being replaced): the widgets' callbacks and this panel form a reference
        cycle, which must not hold the session while it waits for the collector."""
        self.session = None  # type: ignore[assignment]
        if self.tasks is not None:
            self.tasks.detach()
        self.on_lesson = self.on_robot = _nothing
        self.clients = list
        self.may_drive = None
        self.controls = {}
        self.widgets = {}

    def remove(self) -> None:
        for h in reversed(self.handles):
            with contextlib.suppress(Exception):
                h.remove()
        self.handles = []
        self.widgets = {}
