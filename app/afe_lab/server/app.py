"""``afe-lab serve``: the lab server's life cycle.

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
"""

from __future__ import annotations

import contextlib
import gc
import io
import logging
import os
import socket
import sys
import threading
import time
import warnings
import webbrowser
from dataclasses import dataclass, field
from typing import Any

import viser

from ..config.scenario import Scenario, available_scenarios, load_scenario
from ..errors import ConfigError
from ..model.jit import JIT_ENABLED
from ..simulation import Simulation
from . import _fastwire
from .session import LabSession
from .stepper import Stepper
from .view import LabView, Publisher

log = logging.getLogger("afe_lab.server")
_STDOUT_LOCK = threading.Lock()


def _setup_logging() -> None:
    if not log.handlers:
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("afe-lab: %(message)s"))
        log.addHandler(handler)
        log.setLevel(logging.INFO)
        log.propagate = False
    # A browser that closes mid-handshake makes the websockets library log a traceback
    # ("opening handshake failed"); that is normal use, not an error of the lab.
    logging.getLogger("websockets").addFilter(_one_line_filter)
    logging.getLogger("websockets.server").addFilter(_one_line_filter)


def _one_line_filter(record: logging.LogRecord) -> bool:
    if record.exc_info:
        exc = record.exc_info[1]
        record.msg = f"{record.getMessage()} ({type(exc).__name__}: {exc})"
        record.args = None
        record.exc_info = None
        record.exc_text = None
        record.levelno, record.levelname = logging.DEBUG, "DEBUG"
        return logging.getLogger(record.name).isEnabledFor(logging.DEBUG)
    return True


def _loop_exception_handler(loop: Any, context: dict[str, Any]) -> None:
    """viser's event loop: a malformed message from a client (a value of the wrong
    type, an unknown message) fails the task that handles it; say so in one line."""
    global _malformed
    _malformed += 1
    if _malformed > 20 and _malformed % 1000:  # a flood: one line per thousand
        return
    exc = context.get("exception")
    log.warning("ignored a malformed message from a client (%s)%s",
                f"{type(exc).__name__}: {exc}" if exc is not None else context.get("message"),
                f" [{_malformed} so far]" if _malformed >= 20 else "")


_malformed = 0


@contextlib.contextmanager
def _quiet_stdout() -> Any:
    """viser prints its own banner (with "localhost" even when bound elsewhere) and a
    "Server stopped" line; the lab prints its own."""
    with _STDOUT_LOCK, contextlib.redirect_stdout(io.StringIO()):
        yield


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


def _network_addresses() -> list[str]:
    """This machine's IPv4 addresses other than loopback (no packet is sent)."""
    found: set[str] = set()
    with contextlib.suppress(OSError):
        for info in socket.getaddrinfo(socket.gethostname(), None, socket.AF_INET):
            found.add(str(info[4][0]))
    with contextlib.suppress(OSError), socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.connect(("10.254.254.254", 9))  # UDP connect: picks the outgoing interface only
        found.add(s.getsockname()[0])
    return sorted(a for a in found if not a.startswith("127.") and a != "0.0.0.0")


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
        self._switch_interval: float | None = None
        self.scenario: Scenario | None = None
        self.lesson_names: list[str] = []
        self.robot_names: list[str] = []
        self._lessons_by_robot: dict[str, list[str]] = {}

    # ------------------------------------------------------------- life cycle
    def start(self) -> LabServer:
        _setup_logging()
        self.scenario = self._initial_scenario()
        self._discover_lessons()
        # the compiled step releases the GIL (nogil): two stepping loops use two cores
        parallel = self.parallel and JIT_ENABLED
        workers = self.workers or (min(2, os.cpu_count() or 1) if parallel else 1)
        self._warm_up()
        _preload_gui()
        _fastwire.install()  # the per-frame messages' serializer, ~4× cheaper
        # What is alive now (modules, numba, pinocchio, viser) lives as long as the lab:
        # keep it out of the cyclic collector's full passes, which otherwise stalled
        # every thread for up to 80 ms (measured; with 30 students they made sessions
        # fall 50–130 ms behind, against ~20 ms with the freeze)
        gc.collect()
        gc.freeze()
        self.stepper = Stepper(self.tick, workers)
        self.publisher = Publisher(self.publish_hz)
        with _quiet_stdout():
            self.viser = _LabViser(host=self.host, port=self.requested_port, verbose=False,
                                   on_share=self._refuse_share)
        self.viser.get_event_loop().call_soon_threadsafe(
            self.viser.get_event_loop().set_exception_handler, _loop_exception_handler)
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
            with _quiet_stdout():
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
        scenario = load_scenario(self.lesson)
        if self.robot and self.robot != scenario.get("robot"):
            scenario = self._scenario_with_robot(scenario, self.robot)
        Simulation(scenario)  # refuse a bad lesson before anybody connects
        return scenario

    def _scenario_with_robot(self, scenario: Scenario, robot: str) -> Scenario:
        """The lesson's settings on another robot; the robot's own defaults where the
        lesson's do not fit it (initial pose and estimates)."""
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
        others = self._lessons_by_robot.get(robot) or [
            n for n, p in available_scenarios().items() if _robot_of(p) == robot]
        hint = f"; lessons for {robot}: {others}" if others else ""
        raise ConfigError("robot", f"lesson {scenario.name!r} does not run on robot {robot!r}"
                          f" ({error}){hint}")

    def _discover_lessons(self) -> None:
        from ..model.robot import available_robots

        self.robot_names = available_robots()
        names = []
        for name, path in available_scenarios().items():
            robot = _robot_of(path)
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
        scenario = self._scenario_with_robot(current.with_overrides(
            {"sim.duration": session.lesson_duration}), robot)
        session.replace_scenario(scenario)


def _preload_gui() -> None:
    """Imports and icon files a first client would otherwise wait for (trimesh takes
    seconds to import; viser reads each icon from a zip file once)."""
    import viser.extras
    from viser._icons import svg_from_icon

    for icon in (viser.Icon.PLAYER_PAUSE, viser.Icon.PLAYER_PLAY, viser.Icon.REFRESH,
                 viser.Icon.RESTORE, viser.Icon.FILE_DOWNLOAD, viser.Icon.CHART_LINE,
                 viser.Icon.DOWNLOAD, viser.Icon.UPLOAD):
        with contextlib.suppress(Exception):
            svg_from_icon(icon)
    install_warning_filter()


def install_warning_filter() -> None:
    """viser warns (once per client) when a handle of a client that has just left is
    written; for the lab that is routine (a tab closed mid-frame, or while its panel was
    being built), so exactly that warning is silenced."""
    warnings.filterwarnings("ignore", message=r"Queued a .* on a closed connection")


def _robot_of(path: Any) -> str | None:
    try:
        return str(load_scenario(path).get("robot"))
    except ConfigError:
        return None


def start_server(lesson: str = "paper-sim1", robot: str | None = None,
                 host: str = "127.0.0.1", port: int = 8080, shared: bool = False,
                 **options: Any) -> LabServer:
    """Start the lab and return at once (for tests): ``.url``, ``.port``, ``.sessions``,
    ``.session_for(client_id)``, ``.stop()``.  Options: see :class:`LabServer`."""
    return LabServer(lesson, robot, host, port, shared, **options).start()


def banner(scenario: Scenario, shared: bool, url: str, host: str, port: int,
           how: str) -> str:
    """What ``afe-lab serve`` prints: the lesson, the mode, the URL (and every network
    address, with a warning, when bound to all interfaces)."""
    mode = "shared: one simulation for every browser" if shared else \
        "one simulation per browser tab"
    lines = [
        "",
        f"  afe-lab  lesson {scenario.name!r}: {scenario.get('title') or ''} "
        f"(robot {scenario.get('robot')})",
        f"  mode     {mode}; {how}",
        f"  open     {url}",
    ]
    if host in ("0.0.0.0", "", "::"):
        for ip in _network_addresses():
            lines.append(f"           http://{ip}:{port}  (from other machines)")
        lines += [
            "",
            f"  WARNING: the lab is reachable from the network (bound to {host or '0.0.0.0'}).",
            "           Anyone who can reach this machine can open it; there is no "
            "password.",
        ]
    lines += ["  stop     Ctrl-C", ""]
    return "\n".join(lines)


def default_processes(shared: bool) -> int:
    """Lab processes for ``afe-lab serve``: two on a machine with two cores or more (one
    process cannot hold 30 students at full refresh, see :mod:`.multi`), one in
    shared mode (a single simulation)."""
    return 1 if shared else min(2, os.cpu_count() or 1)


def serve(lesson: str = "paper-sim1", robot: str | None = None, host: str = "127.0.0.1",
          port: int = 8080, shared: bool = False, open_browser: bool = False,
          processes: int | None = None) -> None:
    """``afe-lab serve``: run the lab until Ctrl-C (``processes`` labs behind one URL,
    see :mod:`.multi`; default :func:`default_processes`)."""
    n = default_processes(shared) if processes is None else int(processes)
    if n < 1:
        raise ConfigError("processes", f"must be >= 1, got {n}")
    if shared and n > 1:
        raise ConfigError("processes", "--shared runs one simulation: it needs 1 process, "
                          f"got {n}")
    lab = _start_processes(lesson, robot, host, port, n) if n > 1 else \
        start_server(lesson, robot, host, port, shared)
    try:
        if open_browser:
            webbrowser.open(lab.url)
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        pass
    finally:
        lab.stop()
        print("afe-lab: stopped", flush=True)


def _start_processes(lesson: str, robot: str | None, host: str, port: int,
                     processes: int) -> Any:
    """A started :class:`~.multi.MultiLab`, its banner printed (a Ctrl-C while it
    starts stops the processes already running)."""
    from .multi import MultiLab

    _setup_logging()
    multi = MultiLab(lesson, robot, host, port, processes).start()
    print(banner(multi.scenario, False, multi.url, host, multi.port,
                 f"{processes} lab processes (ports {', '.join(map(str, multi.ports))}), "
                 "each student sent to the least busy"), flush=True)
    return multi
