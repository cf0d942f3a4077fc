"""One lab server (one process): its life cycle, its clients, its lesson and robot menus.

:mod:`.launch` runs one of these, or several behind one URL (:mod:`.multi`).

* Warm-up first: the compiled simulator is built (and, on the first run after an
  install, compiled: about a minute) before any client is accepted.
* Binds 127.0.0.1 unless told otherwise (viser's own default is 0.0.0.0); port 8080
  or the next free one; prints the URL it really serves, with the launch's key when the
  network can reach it, and the instructor's URL.
* Lets in only its own pages (:mod:`.access`, checked at each handshake by :mod:`.gate`),
  at most ``limits.max_students`` students, and refuses every share-tunnel request.
* One :class:`~afe_lab.server.session.LabSession` per browser tab (freed when the tab
  closes: nothing the tab's widgets keep refers to it), or one for everyone with
  ``shared=True``, driven by the instructor's connections only (the presenter); one
  stepping loop (:mod:`.stepper`) and one publisher (:mod:`.view`) for all of them.
* Logs which of viser's fast paths are on (:mod:`._viser_compat`), and warns for each
  one that is off.

Hooks for views of other pages (the instructor's): :meth:`LabServer.add_page`,
:meth:`LabServer.role_of`, :meth:`LabServer.connection`, :attr:`LabServer.keys`.
"""

from __future__ import annotations

import contextlib
import gc
import os
import sys
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

import viser

from ..config.scenario import Scenario
from ..model.jit import JIT_ENABLED
from ..simulation import Simulation
from ._viser_compat import (
    FastPaths,
    connection_decision,
    gated_viser,
    log_fast_paths,
    probe_fast_paths,
)
from .access import INSTRUCTOR, STUDENT, AccessPolicy, Decision, LabKeys, lab_hosts, needs_key
from .console import banner, log, loop_exception_handler, quiet_stdout, setup_logging
from .gate import LabGate
from .gui import PANEL_ICONS
from .instructor import PAGE, page_link
from .lessons import LessonMenu, lesson_scenario, read_ahead, scenario_with_robot
from .limits import FRAME_RATE_HZ, LabLimits
from .session import LabSession
from .stepper import Stepper
from .view import LabView, Publisher
from .warmup import preload, warm_up

__all__ = ["LabServer", "lesson_scenario", "scenario_with_robot", "start_server"]

#: sessions opened this long after a restart of the lab process are told about it [s]
RESTART_NOTICE_S = 120.0


class _LabViser(viser.ViserServer):
    """viser, minus the public share tunnel, with the lab's message guard."""

    def __init__(self, *args: Any, on_share: Any = None, guard: Any = None,
                 **kwargs: Any) -> None:
        self._afe_on_share = on_share
        self.afe_guard = guard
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
    role: str = STUDENT
    page: str = "/"
    lock: threading.Lock = field(default_factory=threading.Lock)
    closed: bool = False
    full: bool = False  # admitted to a full lab: told so, no session
    session: LabSession | None = None
    view: LabView | None = None


class LabServer:
    """The lab server.  ``start()`` returns once it accepts clients; ``stop()`` ends it.

    Args:
        lesson: lesson (scenario) name or TOML path to open.
        robot: robot to use instead of the lesson's (None: the lesson's).
        host: address to bind; 127.0.0.1 by default (0.0.0.0: the whole network).
        port: first port to try (the next free one is used if it is taken; 0: any).
        shared: one simulation for everybody (a lecture demo) instead of one per tab,
            driven by the instructor's connections (the presenter) only.
        tick: period of the stepping loop [s]; publish_hz: frames per second (the
            scene); plot_hz: plot refreshes per second (at most publish_hz; None: the
            same).  One clock for both by default, 22 Hz: each frame carries the pose,
            the arrows and the charts in one batch (measured, 30 students: 30 scene
            frames a second beside 22 plot refreshes cost 0.09 core more, in viser's
            event loop, the publisher and every student's browser, for a pose 8 times
            more a second).
        ring_seconds: simulated seconds kept per session (plots, CSV export) [s].
        workers: stepping loops (None: 2 when the compiled step releases the GIL, else 1).
        verbose: print the banner and log the fast paths (``.fast_paths`` has them
            either way, once started).
        parallel: allow two stepping loops (False: one, whatever the step).
        keys: the launch's keys (None: new random ones).
        require_key: whether a page needs the key (None: when bound beyond loopback or
            given a public URL).
        allow_origins: other origins whose pages may open the lab (``--allow-origin``).
        public_url: the URL students use, when a reverse proxy serves the lab.
        limits: what one student may cost (:class:`~.limits.LabLimits`).
        restarted_at: wall-clock time this process replaced one that stopped (its
            students are told when they reconnect).
        on_start: called with the started server (a module-level function, so that
            :mod:`.multi` can hand it to every lab process): where another view adds its
            pages (:meth:`add_page`).
    """

    #: the view of a student's tab (:mod:`.student_lab` draws two runs in one)
    view_class: type[LabView] = LabView

    def __init__(self, lesson: str = "paper-sim1", robot: str | None = None,
                 host: str = "127.0.0.1", port: int = 8080, shared: bool = False, *,
                 tick: float = 0.02, publish_hz: float = FRAME_RATE_HZ,
                 plot_hz: float | None = None,
                 ring_seconds: float = 60.0,
                 window: float = 10.0, points: int = 250, workers: int | None = None,
                 verbose: bool = True, parallel: bool = True, keys: LabKeys | None = None,
                 require_key: bool | None = None, allow_origins: Iterable[str] = (),
                 public_url: str | None = None, limits: LabLimits | None = None,
                 restarted_at: float | None = None,
                 on_start: Callable[[LabServer], None] | None = None) -> None:
        self.lesson = lesson
        self.robot = robot
        self.host = host
        self.requested_port = int(port)
        self.shared = bool(shared)
        self.tick = tick
        self.publish_hz = publish_hz
        self.plot_hz = publish_hz if plot_hz is None else plot_hz
        self.ring_seconds = ring_seconds
        self.window = window
        self.points = points
        self.workers = workers
        self.verbose = verbose
        self.parallel = parallel
        self.keys = keys or LabKeys.generate()
        self.public_url = public_url
        self.require_key = needs_key(host, public_url) if require_key is None \
            else bool(require_key)
        self.allow_origins = tuple(allow_origins)
        self.policy = AccessPolicy(self.keys, self.require_key, lab_hosts(self.host),
                                   allowed_origins=frozenset(self.allow_origins),
                                   public_url=self.public_url)
        self.limits = limits or LabLimits()
        self.restarted_at = restarted_at
        self.on_start = on_start
        #: where a student who arrives now starts: None (the lab's lesson), or a callable
        #: giving (scenario, lesson name, a note for the student) or None (the class
        #: board sets it: a push also decides where later arrivals start)
        self.arrival: Any = None
        self.share_requests_refused = 0
        self.viser: _LabViser | None = None
        self.stepper: Stepper | None = None
        self.publisher: Publisher | None = None
        self.gate: LabGate | None = None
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
        self.menu: LessonMenu | None = None
        self.lesson_names: list[str] = []
        self.robot_names: list[str] = []
        self.dt_floor = self.limits.dt_floor
        self._pages: dict[str, tuple[Callable[[Any, Decision], None],
                                     Callable[[Any], None] | None]] = {}

    # ------------------------------------------------------------- life cycle
    def start(self) -> LabServer:
        setup_logging()
        self.menu = LessonMenu()
        self.lesson_names, self.robot_names = self.menu.names, self.menu.robots
        self.scenario = lesson_scenario(self.lesson, self.robot, self.menu.by_robot)
        self.dt_floor = min(self.limits.dt_floor, self.menu.smallest_dt(),
                            float(self.scenario.get("sim.dt")))
        # the compiled step releases the GIL (nogil): two stepping loops use two cores
        parallel = self.parallel and JIT_ENABLED
        workers = self.workers or (min(2, os.cpu_count() or 1) if parallel else 1)
        warm_up([self.scenario] + [self.menu.scenario(n) for n in self.menu.names],
                self.verbose)
        urdf = preload(self.scenario)
        read_ahead(self.lesson)
        self.stepper = Stepper(self.tick, workers)
        self.publisher = Publisher(self.publish_hz)
        self.gate = LabGate(self.policy, self.limits, self.student_count, self.role_of,
                            self._notify_client)
        with quiet_stdout(), gated_viser(self.gate.check, self.limits.message_bytes):
            self.viser = _LabViser(host=self.host, port=self.requested_port, verbose=False,
                                   on_share=self._refuse_share, guard=self.gate)
        self.policy.port = self.port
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
        # fall 50–130 ms behind, against ~20 ms with the freeze).  A closed tab's session
        # is freed by reference counting alone (tests/server/test_lab.py)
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
        if self.on_start is not None:
            self.on_start(self)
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

    @property
    def stopped(self) -> bool:
        """Whether :meth:`stop` has been called."""
        return self._stopped

    def __enter__(self) -> LabServer:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.stop()

    @property
    def port(self) -> int:
        assert self.viser is not None, "the server is not started"
        return int(self.viser.get_port())

    @property
    def base_url(self) -> str:
        """The lab's address without a key (``--public-url`` when given)."""
        if self.public_url:
            return self.public_url.rstrip("/")
        host = self.host
        if host in ("0.0.0.0", "", "::"):
            host = "localhost"
        if ":" in host:
            host = f"[{host}]"
        return f"http://{host}:{self.port}"

    @property
    def url(self) -> str:
        """The students' link (with the key when one is needed)."""
        link = self.policy.link(self.base_url)
        return link.rstrip("/") if "?" not in link else link

    @property
    def instructor_url(self) -> str:
        """The instructor's link (always with the instructor's key)."""
        return self.policy.link(self.base_url, INSTRUCTOR)

    # ---------------------------------------------------------------- setup
    def _initial_scenario(self) -> Scenario:
        return lesson_scenario(self.lesson, self.robot)

    def _banner(self, workers: int) -> None:
        assert self.scenario is not None
        print(banner(self.scenario, self.shared, self.url, self.host, self.port,
                     f"{workers} stepping loop{'s' if workers > 1 else ''}, "
                     f"{self.publish_hz:g} frames a second",
                     instructor=self.instructor_url, key_required=self.require_key,
                     class_view=page_link(self.instructor_url) if PAGE in self._pages
                     else None),
              flush=True)

    def _view_rates(self) -> dict[str, float]:
        return {"frame_hz": self.publish_hz, "plot_hz": self.plot_hz}

    def _refuse_share(self) -> None:
        self.share_requests_refused += 1
        log.warning("refused a request to open a public share tunnel (the lab never "
                    "opens one)")

    # --------------------------------------------------------------- clients
    def role_of(self, client_id: int) -> str | None:
        """The role (``"student"`` or ``"instructor"``) of a connected client, from the key
        its handshake carried; None for a client the gate did not admit."""
        decision = self.connection(client_id)
        return None if decision is None else decision.role

    def connection(self, client_id: int) -> Decision | None:
        """The handshake decision of a connected client: ``role``, ``page`` (the page path
        it was opened from), ``peer`` (its address)."""
        return None if self.viser is None else connection_decision(self.viser, client_id)

    def add_page(self, path: str, on_connect: Callable[[Any, Decision], None],
                 on_disconnect: Callable[[Any], None] | None = None) -> None:
        """Serve viser's client at ``path`` too (``"/instructor"``): a client connecting
        from that page goes to ``on_connect(client, decision)`` instead of getting a
        session (the callback checks the role; the gate has checked origin and key)."""
        self.policy.pages.add(path)
        self._pages[path] = (on_connect, on_disconnect)

    def student_count(self) -> int:
        """Student sessions open now (tabs being built included; a full lab's extra
        tabs and the instructor's not)."""
        with self._lock:
            return sum(1 for r in self._clients.values()
                       if r.role == STUDENT and not r.full and not r.closed)

    def _notify_client(self, client_id: int, title: str, text: str) -> None:
        with self._lock:
            rec = self._clients.get(client_id)
        if rec is not None and rec.handle is not None:
            with contextlib.suppress(Exception):  # the client has just gone
                rec.handle.add_notification(title, text, color="orange",
                                            with_close_button=True, auto_close_seconds=15.0)

    # --------------------------------------------------------------- sessions
    def make_session(self, scenario: Scenario) -> LabSession:
        """A new session on ``scenario`` with the lab's options (:mod:`.student_lab`'s
        runs a student's class beside the built-in law)."""
        return LabSession(scenario, ring_seconds=self.ring_seconds, window=self.window,
                          points=self.points, limits=self.limits, dt_floor=self.dt_floor)

    def _new_session(self, scenario: Scenario, lesson: str) -> LabSession:
        s = self.make_session(scenario)
        self._lesson_of[s.id] = lesson
        self.sessions_opened += 1
        if self.restarted_at is not None and time.time() - self.restarted_at < \
                RESTART_NOTICE_S:
            at = time.strftime("%H:%M:%S", time.localtime(self.restarted_at))
            s.post("warning", "The lab restarted", "the lab process serving this page "
                   f"stopped and was started again at {at}; your simulation started "
                   "again from the lesson's settings.")
        return s

    def _arriving_session(self) -> LabSession:
        """A new student's session: on the lab's lesson, or where :attr:`arrival` says
        the class is (told in a notification)."""
        assert self.scenario is not None
        start = None
        if self.arrival is not None:
            try:
                start = self.arrival()
            except Exception as exc:  # the board's file went bad: the lab's own lesson
                log.warning("where a new student starts: %r; the lab's lesson instead", exc)
        if start is None:
            return self._new_session(self.scenario, self.lesson)
        scenario, lesson, note = start
        session = self._new_session(scenario, lesson)
        session.post("info", "From the instructor", note)
        return session

    def _on_connect(self, client: Any) -> None:
        cid = client.client_id
        decision = self.connection(cid)
        if decision is None or decision.role is None:  # not through the gate: no lab
            log.warning("client %s connected without a handshake decision", cid)
            return
        rec = _Client(client, decision.role, decision.page)
        with self._lock:
            if self._stopped:
                return
            full = rec.role == STUDENT and sum(
                1 for r in self._clients.values()
                if r.role == STUDENT and not r.full) >= self.limits.max_students
            rec.full = full
            self._clients[cid] = rec
        try:
            if rec.page in self._pages:
                self._pages[rec.page][0](client, decision)
                return
            if full:
                assert self.gate is not None
                title, _, text = self.gate.full_text().partition(": ")
                client.add_notification(title, text, color="red", with_close_button=False,
                                        auto_close_seconds=None)
                return
            if self.shared:
                assert self.shared_view is not None
                self.shared_view.configure_client(client)
                if rec.role == INSTRUCTOR:
                    self.shared_view.add_presenter(client)
                return
            assert self.scenario is not None
            session = self._arriving_session()
            view = self.view_class(self, client, session, shared=False,
                                   **self._view_rates())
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
            log.warning("could not open a lab for client %s: %r", cid, exc,
                        exc_info=bool(os.environ.get("AFE_LAB_TRACEBACK")))

    def _on_disconnect(self, client: Any) -> None:
        with self._lock:
            rec = self._clients.pop(client.client_id, None)
        if rec is None:
            return
        if rec.page in self._pages and self._pages[rec.page][1] is not None:
            self._pages[rec.page][1](client)  # type: ignore[misc]
        if self.shared and self.shared_view is not None:
            self.shared_view.remove_presenter(client.client_id)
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
            rec.handle = None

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

    def switch_lesson(self, session: LabSession, name: Any) -> None:
        """Open the lesson ``name`` (a value from a client: a name of the menu only, or
        the lab's own lesson) in ``session``; ConfigError naming the valid lessons."""
        assert self.menu is not None and self.scenario is not None
        if name == self.lesson:  # the lesson the lab was started with (maybe a file)
            scenario = self.scenario
        else:
            scenario = self.menu.scenario(name)
            Simulation(scenario)  # refuse it here, with its message, if it does not build
        self._lesson_of[session.id] = str(name)
        session.replace_scenario(scenario)

    def switch_robot(self, session: LabSession, robot: Any) -> None:
        """Put ``session`` on the shipped robot ``robot`` (a value from a client)."""
        assert self.menu is not None
        robot = self.menu.robot(robot)
        with session.lock:
            current = session.sim.scenario
        if robot == current.get("robot"):
            return
        lessons = self.menu.by_robot.get(robot)
        if lessons:
            self.switch_lesson(session, lessons[0])
            session.post("info", f"Robot {robot}", f"opened the lesson {lessons[0]!r}, "
                         f"written for the {robot}.")
            return
        scenario = scenario_with_robot(current.with_overrides(
            {"sim.duration": session.lesson_duration,
             "sim.log_every": session.lesson_log_every}), robot, self.menu.by_robot)
        session.replace_scenario(scenario)


def start_server(lesson: str = "paper-sim1", robot: str | None = None,
                 host: str = "127.0.0.1", port: int = 8080, shared: bool = False,
                 **options: Any) -> LabServer:
    """Start the lab and return at once (for tests): ``.url``, ``.port``, ``.sessions``,
    ``.session_for(client_id)``, ``.stop()``.  Options: see :class:`LabServer`."""
    return LabServer(lesson, robot, host, port, shared, **options).start()
