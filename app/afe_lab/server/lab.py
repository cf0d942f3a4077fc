"""One lab server (one process): its life cycle, its clients, its lesson and robot menus.

:mod:`.launch` runs one of these, or several behind one URL (:mod:`.multi`).

* Warm-up first: the compiled simulator is built (and, on the first run after an
  install, compiled: about a minute) before any client is accepted.
* Binds 127.0.0.1 unless told otherwise (viser's own default is 0.0.0.0); port 8080
  or the next free one; prints the URL it really serves, and says plainly when the lab
  is reachable from the network.
* Refuses every share-tunnel request: viser lets any connected client ask the server
  to open a public tunnel (share.viser.studio), even with the share button hidden.
* One :class:`~afe_lab.server.session.LabSession` per browser tab (freed when the tab
  closes), or one for everyone with ``shared=True``; one stepping loop
  (:mod:`.stepper`) and one publisher (:mod:`.view`) for all of them.
* Logs which of viser's fast paths are on (:mod:`._viser_compat`), and warns for each
  one that is off.
"""

from __future__ import annotations

import gc
import os
import sys
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import viser

from ..config.scenario import Scenario, available_scenarios, load_scenario
from ..errors import ConfigError
from ..model.jit import JIT_ENABLED
from ..model.robot import available_robots, load_robot
from ..simulation import Simulation
from ._viser_compat import FastPaths, log_fast_paths, probe_fast_paths
from .console import (
    banner,
    install_warning_filter,
    log,
    loop_exception_handler,
    quiet_stdout,
    setup_logging,
)
from .gui import PANEL_ICONS
from .scene import parsed_urdf
from .session import LabSession
from .stepper import Stepper
from .view import LabView, Publisher


class _LabViser(viser.ViserServer):
    """viser, minus the public share tunnel."""

    def __init__(self, *args: Any, on_share: Any = None, **kwargs: Any) -> None:
        self._afe_on_share = on_share
        super().__init__(*args, **kwargs)

    def request_share_url(self, verbose: bool = True) -> str | None:
        if self._afe_on_share is not None:
            self._afe_on_share()
        return None

    def disconnect_share_url(self) -> None:
        return None


@dataclass
class _Client:
    handle: Any
    lock: threading.Lock = field(default_factory=threading.Lock)
    closed: bool = False
    session: LabSession | None = None
    view: LabView | None = None


class LabServer:
    """The lab server.  ``start()`` returns once it accepts clients; ``stop()`` ends it.

    Args:
        lesson: lesson (scenario) name or TOML path to open.
        robot: robot to use instead of the lesson's (None: the lesson's).
        host: address to bind; 127.0.0.1 by default (0.0.0.0: the whole network).
        port: first port to try (the next free one is used if it is taken; 0: any).
        shared: one simulation for everybody (a lecture demo) instead of one per tab.
        tick: period of the stepping loop [s]; publish_hz: scene redraws per second;
            plot_hz: plot refreshes per second (at most publish_hz).
        ring_seconds: simulated seconds kept per session (plots, CSV export) [s].
        workers: stepping loops (None: 2 when the compiled step releases the GIL, else 1).
        verbose: print the banner and log the fast paths (``.fast_paths`` has them
            either way, once started).
        parallel: allow two stepping loops (False: one, whatever the step).
    """

    def __init__(self, lesson: str = "paper-sim1", robot: str | None = None,
                 host: str = "127.0.0.1", port: int = 8080, shared: bool = False, *,
                 tick: float = 0.02, publish_hz: float = 30.0, plot_hz: float = 22.0,
                 ring_seconds: float = 60.0,
                 window: float = 10.0, points: int = 250, workers: int | None = None,
                 verbose: bool = True, parallel: bool = True) -> None:
        self.lesson = lesson
        self.robot = robot
        self.host = host
        self.requested_port = int(port)
        self.shared = bool(shared)
        self.tick = tick
        self.publish_hz = publish_hz
        self.plot_hz = plot_hz
        self.ring_seconds = ring_seconds
        self.window = window
        self.points = points
        self.workers = workers
        self.verbose = verbose
        self.parallel = parallel
        self.share_requests_refused = 0
        self.viser: _LabViser | None = None
        self.stepper: Stepper | None = None
        self.publisher: Publisher | None = None
        self._clients: dict[int, _Client] = {}
        self._lock = threading.Lock()
        self._lesson_of: dict[int, str] = {}
        self.shared_session: LabSession | None = None
        self.shared_view: LabView | None = None
        self.sessions_opened = 0
        self._stopped = False
        self.fast_paths: FastPaths | None = None
        self._switch_interval: float | None = None
        self.scenario: Scenario | None = None
        self.lesson_names: list[str] = []
        self.robot_names: list[str] = []
        self._lessons_by_robot: dict[str, list[str]] = {}

    # ------------------------------------------------------------- life cycle
    def start(self) -> LabServer:
        setup_logging()
        self.scenario = self._initial_scenario()
        self._discover_lessons()
        # the compiled step releases the GIL (nogil): two stepping loops use two cores
        parallel = self.parallel and JIT_ENABLED
        workers = self.workers or (min(2, os.cpu_count() or 1) if parallel else 1)
        self._warm_up()
        urdf = self._preload()
        self.stepper = Stepper(self.tick, workers)
        self.publisher = Publisher(self.publish_hz)
        with quiet_stdout():
            self.viser = _LabViser(host=self.host, port=self.requested_port, verbose=False,
                                   on_share=self._refuse_share)
        self.viser.get_event_loop().call_soon_threadsafe(
            self.viser.get_event_loop().set_exception_handler, loop_exception_handler)
        # the per-frame messages' serializer (~4× cheaper), the icons, and a check of
        # every other fast path (viser's private internals: see _viser_compat)
        self.fast_paths = probe_fast_paths(self.viser, urdf, PANEL_ICONS)
        if self.verbose:
            log_fast_paths(self.fast_paths)
        # What is alive now (modules, numba, pinocchio, viser) lives as long as the lab:
        # keep it out of the cyclic collector's full passes, which otherwise stalled
        # every thread for up to 80 ms (measured; with 30 students they made sessions
        # fall 50–130 ms behind, against ~20 ms with the freeze)
        gc.collect()
        gc.freeze()
        self.viser.gui.configure_theme(show_share_button=False, show_logo=False,
                                       control_width="large", brand_color=(31, 119, 180))
        self.viser.gui.set_panel_label("afe-lab")
        if self.shared:
            self.shared_session = self._new_session(self.scenario, self.lesson)
            self.shared_view = LabView(self, self.viser, self.shared_session, shared=True,
                                       **self._view_rates())
            self.shared_view.build()
            self.stepper.add(self.shared_session)
            self.publisher.add(self.shared_view)
        self.viser.on_client_connect(self._on_connect)
        self.viser.on_client_disconnect(self._on_disconnect)
        # hand the GIL over every 0.5 ms instead of 5 ms: a stepping loop that comes
        # back from the GIL-free step would otherwise wait up to 5 ms behind the
        # publisher, once per session per tick (measured: 10 sessions + a busy
        # publisher kept 0.60× real time at 5 ms, 0.87× at 0.5 ms)
        self._switch_interval = sys.getswitchinterval()
        sys.setswitchinterval(min(self._switch_interval, 0.0005))
        self.stepper.start()
        self.publisher.start()
        if self.verbose:
            self._banner(workers)
        return self

    def stop(self) -> None:
        if self._stopped:
            return
        self._stopped = True
        if self.publisher is not None:
            self.publisher.stop()
        if self.stepper is not None:
            self.stepper.stop()
        if self.viser is not None:
            with quiet_stdout():
                self.viser.stop()
        if self._switch_interval is not None:
            sys.setswitchinterval(self._switch_interval)
        with self._lock:
            clients = list(self._clients.values())
            self._clients.clear()
        for rec in clients:
            if rec.session is not None:
                rec.session.close()
        if self.shared_session is not None:
            self.shared_session.close()

    def __enter__(self) -> LabServer:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.stop()

    @property
    def port(self) -> int:
        assert self.viser is not None, "the server is not started"
        return int(self.viser.get_port())

    @property
    def url(self) -> str:
        host = self.host
        if host in ("0.0.0.0", "", "::"):
            host = "localhost"
        if ":" in host:
            host = f"[{host}]"
        return f"http://{host}:{self.port}"

    # ---------------------------------------------------------------- setup
    def _initial_scenario(self) -> Scenario:
        return lesson_scenario(self.lesson, self.robot, self._lessons_by_robot)

    def _discover_lessons(self) -> None:
        self.robot_names = available_robots()
        names = []
        for name, path in available_scenarios().items():
            robot = robot_of(path)
            if robot is None:
                continue
            names.append(name)
            self._lessons_by_robot.setdefault(robot, []).append(name)
        self.lesson_names = names

    def _warm_up(self) -> None:
        """Build and step a throwaway simulation of every lesson's kind before accepting
        clients: the first step of a fresh install compiles the simulator."""
        done = threading.Event()

        def note() -> None:
            if not done.is_set() and self.verbose:
                print("afe-lab: compiling the simulator (first run only)…", flush=True)

        timer = threading.Timer(4.0, note)  # loading the compiled code takes ~1-2 s
        timer.daemon = True
        timer.start()
        t0 = time.perf_counter()
        try:
            seen = set()
            scenarios = [self.scenario] + [load_scenario(n) for n in self.lesson_names]
            for sc in scenarios:
                assert sc is not None
                kind = (sc.get("robot"), sc.get("environment.type"))
                if kind in seen:
                    continue
                seen.add(kind)
                try:
                    sim = Simulation(sc, {"sim.duration": 1.0}, ring_capacity=100)
                    sim.step(20)
                    sim.run()  # also the end-of-run path
                except ConfigError:
                    continue
        finally:
            done.set()
            timer.cancel()
        elapsed = time.perf_counter() - t0
        if elapsed > 4.0 and self.verbose:
            print(f"afe-lab: simulator ready ({elapsed:.0f} s)", flush=True)

    def _preload(self) -> Any:
        """Imports and files a first client would otherwise wait for (trimesh takes
        seconds to import; parsing a URDF 0.1–0.2 s); returns the lesson's parsed URDF."""
        import viser.extras  # noqa: F401 - the import is the point

        install_warning_filter()
        assert self.scenario is not None
        return parsed_urdf(load_robot(str(self.scenario.get("robot"))).urdf_path)

    def _banner(self, workers: int) -> None:
        assert self.scenario is not None
        print(banner(self.scenario, self.shared, self.url, self.host, self.port,
                     f"{workers} stepping loop{'s' if workers > 1 else ''}"), flush=True)

    def _view_rates(self) -> dict[str, float]:
        return {"frame_hz": self.publish_hz, "plot_hz": self.plot_hz}

    def _refuse_share(self) -> None:
        self.share_requests_refused += 1
        log.warning("refused a request to open a public share tunnel (the lab never "
                    "opens one)")

    # --------------------------------------------------------------- sessions
    def _new_session(self, scenario: Scenario, lesson: str) -> LabSession:
        s = LabSession(scenario, ring_seconds=self.ring_seconds, window=self.window,
                       points=self.points)
        self._lesson_of[s.id] = lesson
        self.sessions_opened += 1
        return s

    def _on_connect(self, client: Any) -> None:
        cid = client.client_id
        rec = _Client(client)
        with self._lock:
            if self._stopped:
                return
            self._clients[cid] = rec
        try:
            if self.shared:
                assert self.shared_view is not None
                self.shared_view.configure_client(client)
                return
            assert self.scenario is not None
            session = self._new_session(self.scenario, self.lesson)
            view = LabView(self, client, session, shared=False, **self._view_rates())
            with rec.lock:
                if rec.closed:
                    return
                rec.session, rec.view = session, view
            view.build()
            with rec.lock:
                if rec.closed:
                    view.close()
                    session.close()
                    return
                assert self.stepper is not None and self.publisher is not None
                self.stepper.add(session)
                self.publisher.add(view)
        except Exception as exc:
            if rec.closed or self._stopped:
                return  # the tab closed while its lab was being built
            log.warning("could not open a lab for client %s: %r", cid, exc)

    def _on_disconnect(self, client: Any) -> None:
        with self._lock:
            rec = self._clients.pop(client.client_id, None)
        if rec is None:
            return
        with rec.lock:
            rec.closed = True
            if rec.view is not None:
                rec.view.close()
                if self.publisher is not None:
                    self.publisher.remove(rec.view)
            if rec.session is not None:
                rec.session.close()
                if self.stepper is not None:
                    self.stepper.remove(rec.session)
                self._lesson_of.pop(rec.session.id, None)
            rec.view = None
            rec.session = None

    @property
    def sessions(self) -> dict[int, LabSession]:
        """Live sessions by viser client id (in shared mode, every client shares one)."""
        with self._lock:
            recs = dict(self._clients)
        if self.shared:
            return {cid: self.shared_session for cid in recs if self.shared_session}
        return {cid: r.session for cid, r in recs.items()
                if r.session is not None and not r.closed and r.view is not None}

    def session_for(self, client_id: int) -> LabSession | None:
        return self.sessions.get(client_id)

    @property
    def views(self) -> list[LabView]:
        return self.publisher.views if self.publisher is not None else []

    def wait_for_sessions(self, n: int, timeout: float = 30.0) -> dict[int, LabSession]:
        """Block until exactly ``n`` sessions are live (for tests and the bench)."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            s = self.sessions
            drawn = {id(v.session) for v in self.views if v.frames > 0}
            if len(s) == n and all(id(x) in drawn for x in s.values()):
                return s
            time.sleep(0.05)
        raise TimeoutError(f"{len(self.sessions)} sessions live, expected {n}")

    # ------------------------------------------------------ lesson / robot
    def lesson_of(self, session: LabSession) -> str:
        return self._lesson_of.get(session.id, self.lesson)

    def switch_lesson(self, session: LabSession, name: str) -> None:
        scenario = load_scenario(name)
        Simulation(scenario)  # refuse it here, with its message, if it does not build
        self._lesson_of[session.id] = name
        session.replace_scenario(scenario)

    def switch_robot(self, session: LabSession, robot: str) -> None:
        with session.lock:
            current = session.sim.scenario
        if robot == current.get("robot"):
            return
        lessons = self._lessons_by_robot.get(robot)
        if lessons:
            self.switch_lesson(session, lessons[0])
            session.post("info", f"Robot {robot}", f"opened the lesson {lessons[0]!r}, "
                         f"written for the {robot}.")
            return
        scenario = scenario_with_robot(current.with_overrides(
            {"sim.duration": session.lesson_duration}), robot, self._lessons_by_robot)
        session.replace_scenario(scenario)


def robot_of(path: Any) -> str | None:
    """The robot of the scenario at ``path`` (None if it does not load)."""
    try:
        return str(load_scenario(path).get("robot"))
    except ConfigError:
        return None


def scenario_with_robot(scenario: Scenario, robot: str,
                        lessons_by_robot: dict[str, list[str]] | None = None) -> Scenario:
    """The lesson's settings on another robot; the robot's own defaults where the
    lesson's do not fit it (initial pose and estimates).  ConfigError naming the lessons
    written for that robot when neither builds."""
    attempts = [{"robot": robot},
                {"robot": robot, "initial.tool_position": None, "initial.q": None,
                 "initial.phi_hat": {}}]
    error: ConfigError | None = None
    for overrides in attempts:
        try:
            candidate = scenario.with_overrides(overrides)
            Simulation(candidate)
            return candidate
        except ConfigError as exc:
            error = exc
    others = (lessons_by_robot or {}).get(robot) or [
        n for n, p in available_scenarios().items() if robot_of(p) == robot]
    hint = f"; lessons for {robot}: {others}" if others else ""
    raise ConfigError("robot", f"lesson {scenario.name!r} does not run on robot {robot!r}"
                      f" ({error}){hint}")


def lesson_scenario(lesson: str, robot: str | None = None,
                    lessons_by_robot: dict[str, list[str]] | None = None) -> Scenario:
    """The scenario the lab opens: ``lesson`` (a name or TOML path), on ``robot`` if
    given; a lesson that does not build is refused here (ConfigError), before anybody
    connects."""
    scenario = load_scenario(lesson)
    if robot and robot != scenario.get("robot"):
        scenario = scenario_with_robot(scenario, robot, lessons_by_robot)
    Simulation(scenario)
    return scenario


def start_server(lesson: str = "paper-sim1", robot: str | None = None,
                 host: str = "127.0.0.1", port: int = 8080, shared: bool = False,
                 **options: Any) -> LabServer:
    """Start the lab and return at once (for tests): ``.url``, ``.port``, ``.sessions``,
    ``.session_for(client_id)``, ``.stop()``.  Options: see :class:`LabServer`."""
    return LabServer(lesson, robot, host, port, shared, **options).start()
