"""A view: one session drawn in one place (a student's tab, or every tab in shared mode),
and the publisher thread that redraws every view at a fixed rate.

Per frame a view copies what it needs from its session (:meth:`LabSession.frame`, a
few hundred decimated rows), then poses the robot, moves the arrows and trails, and
feeds the charts the rows new since the last frame (:mod:`.live_charts`).  When the
session's layout changes (another robot, an uploaded scenario) the view removes its
widgets and builds them again; the panel it replaces is detached first (its widgets'
callbacks must not keep the session).

In shared mode one view draws for every browser (a "watch" panel, :mod:`.gui`), and each
of the instructor's connections gets a "drive" panel of its own (:meth:`add_presenter`).
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from typing import Any

import viser

from ._viser_compat import WakeBatch, scripts_available
from .gui import LabPanel
from .live_charts import LiveCharts
from .plots import LivePlots, PlotSpec, plot_specs
from .scene import LabScene
from .session import LabSession

log = logging.getLogger("afe_lab.server")

#: How long a pass waits, at most, for a session's step in progress once the other views
#: are drawn [s] (a session's step of one tick takes about 0.2 ms; the heaviest setting
#: a few ms)
LATE_FRAME_WAIT_S = 0.005


class LabView:
    """Panel, plots and scene of one session on one target.

    Args:
        lab: the :class:`~afe_lab.server.app.LabServer` (lesson menu, robot switch).
        target: a ``ClientHandle`` or, in shared mode, the ``ViserServer``.
    """

    def __init__(self, lab: Any, target: Any, session: LabSession, shared: bool,
                 frame_hz: float = 22.0, plot_hz: float = 22.0, trail_hz: float = 5.0,
                 text_hz: float = 5.0) -> None:
        self.lab = lab
        self.target = target
        self.session = session
        self.shared = shared
        self.closed = False
        self.lock = threading.Lock()
        self.panel: LabPanel | None = None
        self.plots: LiveCharts | LivePlots | None = None
        self.scene: LabScene | None = None
        self.plot_panel: Any = None
        self.frames = 0
        self.plot_updates = 0
        self.layout = -1
        self.values = -1
        self.resets = -1
        self.timing = {"frame": 0.0, "scene": 0.0, "plots": 0.0, "panel": 0.0}
        self._last_t = -1.0
        self._last_scenario = -1
        #: per-frame increments of the cadence accumulators (1.0: every frame)
        self.rates = {"plots": min(1.0, plot_hz / frame_hz),
                      "trails": min(1.0, trail_hz / frame_hz),
                      "text": min(1.0, text_hz / frame_hz)}
        self._phase_plot = self._phase_trail = self._phase_text = 1.0
        self._force = True
        self._status = ""
        #: the presenters of a shared view: client id -> (client, its "drive" panel)
        self.presenters: dict[int, tuple[Any, LabPanel | None]] = {}

    def clients(self) -> list[Any]:
        if self.shared:
            return list(self.target.get_clients().values())
        return [] if self.closed else [self.target]

    # ---------------------------------------------------------------- build
    def build(self) -> None:
        with self.lock:
            self._build()

    def _build(self) -> None:
        s = self.session
        frame = s.frame()
        self.layout, self.values, self.resets = frame.layout, frame.values, frame.resets
        self._last_t = -1.0
        self._force = True
        gui = self.target.gui
        self.panel = LabPanel(
            self.target, s, lesson=self.lab.lesson_of(s), lessons=self.lab.lesson_names,
            robots=self.lab.robot_names,
            on_lesson=self._switch_lesson, on_robot=self._switch_robot,
            clients=self.clients, mode="watch" if self.shared else "full")
        self.panel.build()
        for cid, (client, _) in list(self.presenters.items()):
            self.presenters[cid] = (client, self._presenter_panel(client))
        self.plot_panel = gui.add_panel()
        with self.plot_panel.add_tab("Live plots", viser.Icon.CHART_LINE):
            self.build_plots(gui, frame)
        self.plot_panel.dock_left()
        self.plot_panel.set_width(470)
        main = gui.main_panel
        main.dock_right()
        main.set_width(390)
        self.scene = LabScene(self.target, s.sim, prefix="/lab")
        if self.shared:
            cam, look, up = self.scene.camera
            ic = self.target.initial_camera
            ic.position, ic.look_at, ic.up = tuple(cam), tuple(look), tuple(up)
            for c in self.clients():
                self.scene.configure_camera(c)
        else:
            self.scene.configure_camera(self.target)

    def build_plots(self, gui: Any, frame: Any) -> None:
        """The contents of the "Live plots" tab (a view of another session adds its own)."""
        self.plots = self.make_plots(gui, plot_specs(self.session.sim), frame)

    def make_plots(self, gui: Any, specs: list[PlotSpec], frame: Any) -> LiveCharts | LivePlots:
        """A tab's own view gets :class:`~.live_charts.LiveCharts` (one small message a
        frame); a shared view, or a viser without the script path, viser's uPlot
        elements (:class:`~.plots.LivePlots`)."""
        if not self.shared and scripts_available():
            s = self.session
            period = s.row_period()
            return LiveCharts(self.target, gui, specs, frame,
                              window=(s.window_rows() - 1) * period, row_period=period)
        return LivePlots(gui, specs, frame, frame.wall)

    def _switch_lesson(self, name: str) -> None:
        if self.lab is not None and self.session is not None:
            self.lab.switch_lesson(self.session, name)

    def _switch_robot(self, robot: str) -> None:
        if self.lab is not None and self.session is not None:
            self.lab.switch_robot(self.session, robot)

    def _presenter_panel(self, client: Any) -> LabPanel:
        s = self.session
        panel = LabPanel(client, s, lesson=self.lab.lesson_of(s),
                         lessons=self.lab.lesson_names, robots=self.lab.robot_names,
                         on_lesson=self._switch_lesson, on_robot=self._switch_robot,
                         clients=lambda: [client], mode="drive", may_drive=self._may_drive)
        panel.build()
        return panel

    def _may_drive(self, client: Any) -> bool:
        lab = self.lab
        return lab is not None and lab.role_of(client.client_id) == "instructor"

    def add_presenter(self, client: Any) -> None:
        """An instructor's connection to a shared view: its own controls ("drive")."""
        with self.lock:
            if self.closed or self.session is None:
                return
            self.presenters[client.client_id] = (client, self._presenter_panel(client))

    def remove_presenter(self, client_id: int) -> None:
        with self.lock:
            _, panel = self.presenters.pop(client_id, (None, None))
            if panel is not None:
                panel.detach()
                panel.remove()

    def configure_client(self, client: Any) -> None:
        """A client joined a shared view: point its camera at the workspace."""
        if self.scene is not None:
            self.scene.configure_camera(client)

    def _teardown(self) -> None:
        if self.panel is not None:
            self.panel.detach()
        for cid, (client, panel) in list(self.presenters.items()):
            if panel is not None:
                panel.detach()
                panel.remove()
            self.presenters[cid] = (client, None)
        for part in (self.plots, self.panel, self.scene):
            if part is not None:
                part.remove()
        if self.plot_panel is not None:
            with contextlib.suppress(Exception):
                self.plot_panel.remove()
        self.plots = self.panel = self.scene = self.plot_panel = None

    # -------------------------------------------------------------- publish
    def publish(self, wakes: WakeBatch | None = None, wait_s: float = 0.0) -> bool:
        """Draw a frame; with ``wakes``, viser's loop is woken for it with the other
        views of the pass (:meth:`WakeBatch.wake`) instead of at once.  The session's
        step in progress is waited for ``wait_s`` at most; by default not at all, and
        then nothing is drawn and True returned: ask again later in the pass."""
        if self.closed:
            return False
        with self.lock:
            if self.closed:
                return False
            t0 = time.perf_counter()
            s = self.session
            frame = s.latest_frame(wait_s)
            if wait_s <= 0.0 and s.frame_behind:
                return True
            if frame.layout != self.layout or frame.values != self.values:
                self._teardown()
                self._build()
                frame = s.latest_frame()
            assert self.panel is not None and self.scene is not None and self.plots is not None
            for ev in s.take_events():
                self.panel.notify(ev.kind, ev.title, ev.body)
            if frame.resets != self.resets:
                self.resets = frame.resets
                self.scene.reset_trails()
            moved = frame.t != self._last_t or frame.scenario_id != self._last_scenario
            self._last_t, self._last_scenario = frame.t, frame.scenario_id
            # cadences: the scene every frame, the plots at plot_hz, trails and readouts
            # less often (every message costs ~0.1 ms of viser's Python per client)
            rates = self.rates
            self._phase_plot += rates["plots"]
            self._phase_trail += rates["trails"]
            self._phase_text += rates["text"]
            do_plot = self._phase_plot >= 1.0 or self._force
            do_trail = self._phase_trail >= 1.0 or self._force
            do_text = self._phase_text >= 1.0 or self._force or frame.status != self._status
            self._phase_plot -= float(do_plot and self._phase_plot >= 1.0)
            self._phase_trail -= float(do_trail and self._phase_trail >= 1.0)
            self._phase_text -= float(do_text and self._phase_text >= 1.0)
            self._force = False
            self._status = frame.status
            t1 = time.perf_counter()
            # one wake-up of viser's event loop per frame, and the pose, arrows and plots
            # of a frame reach the browser together
            with (wakes.atomic(self.target) if wakes is not None else self.target.atomic()):
                if moved:
                    self.scene.update(frame, trails=do_trail)
                t2 = time.perf_counter()
                if moved and do_plot and self.plots.update(frame, frame.wall):
                    self.plot_updates += 1
                t3 = time.perf_counter()
                if do_text:
                    self.panel.refresh(frame)
                    for _, presenter in self.presenters.values():
                        if presenter is not None:
                            presenter.refresh(frame)
            t4 = time.perf_counter()
            tm = self.timing
            tm["frame"] += t1 - t0
            tm["scene"] += t2 - t1
            tm["plots"] += t3 - t2
            tm["panel"] += t4 - t3
            self.frames += 1
        return False

    def close(self, remove_widgets: bool = False) -> None:
        """Stop drawing.  The widgets of a departed client stay in viser's hands (with
        our callbacks in them): drop every reference from them to the session."""
        self.closed = True
        with self.lock:
            if remove_widgets:
                self._teardown()
            if self.panel is not None:
                self.panel.detach()
            for _, presenter in self.presenters.values():
                if presenter is not None:
                    presenter.detach()
            self.presenters = {}
            self.panel = self.plots = self.scene = self.plot_panel = None
            self.session = None  # type: ignore[assignment]
            self.lab = None


class Publisher:
    """One thread that publishes every view at ``hz`` frames per second."""

    def __init__(self, hz: float = 22.0) -> None:
        self.period = 1.0 / float(hz)
        self._views: list[LabView] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._run, name="afe-lab-publisher", daemon=True)
        self.busy = 0.0
        self.frames = 0
        self.overruns = 0
        self.errors = 0

    def add(self, view: LabView) -> None:
        with self._lock:
            self._views.append(view)

    def remove(self, view: LabView) -> None:
        with self._lock:
            if view in self._views:
                self._views.remove(view)

    @property
    def views(self) -> list[LabView]:
        with self._lock:
            return list(self._views)

    def start(self) -> None:
        self.thread.start()

    def stop(self, timeout: float = 5.0) -> None:
        self._stop.set()
        if self.thread.is_alive():
            self.thread.join(timeout)

    def _publish_all(self) -> None:
        # a method of its own: no loop variable outlives the tick and keeps a closed
        # view (and its session) alive
        wakes = WakeBatch()  # one wake-up of viser's loop for the whole pass
        try:
            later = [v for v in self.views if self._publish_one(v, wakes, 0.0)]
            # the views whose session was stepping: once more, after the others, waiting
            # a moment for the step (they were skipped till the next pass: 8 % of the
            # frames at 22 a second, a third at 10, where the passes fall on the
            # stepping loop's ticks)
            for v in later:
                self._publish_one(v, wakes, LATE_FRAME_WAIT_S)
        finally:
            wakes.wake()

    def _publish_one(self, view: LabView, wakes: WakeBatch, wait_s: float) -> bool:
        """``view.publish``; a failure is counted and logged (the first five), not raised.
        Returns whether the view asks to be published again later in the pass."""
        if view.closed:
            return False
        try:
            return bool(view.publish(wakes, wait_s))
        except Exception as exc:
            if not view.closed:  # a tab closed mid-update: nothing to report
                self.errors += 1
                if self.errors <= 5:
                    log.warning("a view failed to update: %r", exc)
            return False

    def _run(self) -> None:
        next_t = time.monotonic()
        while not self._stop.is_set():
            t0 = time.monotonic()
            self._publish_all()
            self.busy += time.monotonic() - t0
            self.frames += 1
            next_t += self.period
            delay = next_t - time.monotonic()
            if delay < 0:
                self.overruns += 1
                next_t = time.monotonic()
                delay = 0.0
            self._stop.wait(delay)
