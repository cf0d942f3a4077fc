"""A classroom served by several processes: one full lab per process, one URL.

Each student's simulation, publisher share and viser messages cost Python time that
holds the process's one GIL (docs/architecture.md, "Where the lab server's time
goes"): measured here, one process with 30 students kept the simulations in real time
but refreshed the plots 14–18 times a second, while two processes with 15 students
each gave 21.8 refreshes a second and a p99 step lateness of 8 ms.

:class:`MultiLab` starts ``processes`` workers, each a complete lab
(:func:`~afe_lab.server.lab.start_server`) on a port of its own, and a small HTTP
front on the lab's port.  The front answers every request with a redirect (302) to
the worker that has the fewest students, counting the students it sent there in the
last seconds who have not connected yet, so that a class arriving at once is spread
evenly.  After the redirect the browser talks to its worker only (the page, its
assets and the websocket come from the same origin), so a reload stays with it.
Sessions are per student, so the workers share nothing; ``--shared`` (one simulation
for everyone) always runs in one process.
"""

from __future__ import annotations

import contextlib
import http.server
import multiprocessing as mp
import os
import threading
import time
from collections.abc import Callable
from typing import Any
from urllib.parse import urlsplit

from ._viser_compat import FastPaths
from .lab import lesson_scenario, start_server

#: how long a redirected student counts for its worker before it shows up there [s]
PENDING_SECONDS = 15.0


def _worker_main(conn: Any, lesson: str, robot: str | None, host: str, port: int,
                 options: dict[str, Any]) -> None:
    """A worker process: one lab, answering the front's requests until told to stop."""
    import signal

    # Ctrl-C reaches the whole process group: the front stops the workers itself
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    try:
        lab = start_server(lesson, robot, host, port, shared=False, verbose=False,
                           **options)
    except Exception as exc:  # reported to the front, which refuses to start
        conn.send(("error", repr(exc)))
        return
    conn.send(("ready", (lab.port, lab.fast_paths)))
    try:
        while True:
            try:
                request = conn.recv()
            except (EOFError, OSError):
                break  # the front is gone
            if request == "stop":
                break
            if request == "clients":
                conn.send(len(lab.sessions))
            elif isinstance(request, tuple) and request[0] == "call":
                try:
                    conn.send(("ok", request[1](lab, *request[2])))
                except Exception as exc:
                    conn.send(("error", repr(exc)))
    finally:
        lab.stop()
        with contextlib.suppress(OSError):
            conn.send("stopped")


class _Worker:
    def __init__(self, process: Any, conn: Any, port: int) -> None:
        self.process = process
        self.conn = conn
        self.port = port
        self.lock = threading.Lock()  # one request at a time on the pipe
        self.sent: list[float] = []  # monotonic times of recent redirects here

    def ask(self, request: Any, timeout: float = 30.0) -> Any:
        with self.lock:
            self.conn.send(request)
            if not self.conn.poll(timeout):
                raise TimeoutError(f"lab process on port {self.port} did not answer")
            return self.conn.recv()


class MultiLab:
    """``processes`` labs behind one URL (see the module docstring).

    Args:
        lesson, robot, host, port: as for ``afe-lab serve``; ``port`` is the front's
            (the next free one if taken), the workers take the next free ports after it.
        processes: Number of lab processes (>= 1).
        options: Passed to every worker's :class:`~afe_lab.server.lab.LabServer`.
    """

    def __init__(self, lesson: str = "paper-sim1", robot: str | None = None,
                 host: str = "127.0.0.1", port: int = 8080, processes: int = 2,
                 **options: Any) -> None:
        if int(processes) < 1:
            raise ValueError(f"processes: must be >= 1, got {processes}")
        self.lesson = lesson
        self.robot = robot
        self.host = host
        self.requested_port = int(port)
        self.processes = int(processes)
        # the machine's cores are shared out between the processes: with two processes
        # on two cores, one stepping loop each (measured with 30 students: p99 lateness
        # 6 ms and 0–15 slips, against 10 ms and 7–58 with two loops each)
        options.setdefault("workers", max(1, (os.cpu_count() or 1) // self.processes))
        self.options = options
        self.workers: list[_Worker] = []
        self._http: http.server.ThreadingHTTPServer | None = None
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()
        self.port = -1
        self.scenario: Any = None
        #: the fast paths of the first lab process (every process runs the same viser)
        self.fast_paths: FastPaths | None = None

    # ------------------------------------------------------------- life cycle
    def start(self) -> MultiLab:
        # refuse a bad lesson (and compile the simulator once) before any worker starts
        self.scenario = lesson_scenario(self.lesson, self.robot)
        self._http = self._bind_front()
        self.port = int(self._http.server_address[1])
        ctx = mp.get_context("spawn")
        started = []
        try:
            for i in range(self.processes):  # all at once: each takes a few seconds
                parent, child = ctx.Pipe()
                # the worker's lab takes the first free port from this one on
                proc = ctx.Process(target=_worker_main, name=f"afe-lab-worker-{i}",
                                   daemon=True, args=(child, self.lesson, self.robot,
                                                      self.host, self.port + 1 + i,
                                                      self.options))
                proc.start()
                started.append((proc, parent))
            for proc, parent in started:
                if not parent.poll(600.0):
                    raise RuntimeError("a lab process did not start within 10 minutes")
                status, value = parent.recv()
                if status != "ready":
                    raise RuntimeError(f"a lab process failed to start: {value}")
                worker_port, fast_paths = value
                self.workers.append(_Worker(proc, parent, int(worker_port)))
                if self.fast_paths is None:
                    self.fast_paths = fast_paths
        except BaseException:
            for proc, _ in started:
                if proc.is_alive() and all(w.process is not proc for w in self.workers):
                    proc.terminate()
            self.stop()
            raise
        self._thread = threading.Thread(target=self._http.serve_forever, name="afe-lab-front",
                                        daemon=True)
        self._thread.start()
        return self

    def _bind_front(self) -> http.server.ThreadingHTTPServer:
        """The front on the requested port, or the next free one (0: any)."""
        handler = self._handler_class()
        first = self.requested_port
        candidates = [0] if first == 0 else list(range(first, first + 100))
        for port in candidates:
            try:
                server = http.server.ThreadingHTTPServer((self.host, port), handler)
            except OSError:
                continue
            server.daemon_threads = True
            return server
        raise OSError(f"port: no free port from {first} to {first + 99} on {self.host}")

    def stop(self, timeout: float = 10.0) -> None:
        if self._http is not None:
            if self._thread is not None:
                self._http.shutdown()
            self._http.server_close()
            self._http = None
        for w in self.workers:
            with contextlib.suppress(Exception):
                w.ask("stop", timeout)
        for w in self.workers:
            w.process.join(timeout)
            if w.process.is_alive():  # pragma: no cover - a hung worker
                w.process.terminate()
                w.process.join(timeout)
        self.workers = []

    @property
    def url(self) -> str:
        host = "localhost" if self.host in ("0.0.0.0", "", "::") else self.host
        if ":" in host:
            host = f"[{host}]"
        return f"http://{host}:{self.port}"

    @property
    def ports(self) -> list[int]:
        return [w.port for w in self.workers]

    # ------------------------------------------------------------- balancing
    def client_counts(self) -> list[int]:
        """Students connected to each worker now."""
        return [int(w.ask("clients")) for w in self.workers]

    def pick(self) -> _Worker:
        """The worker for the next student: fewest connected + recently sent there.  A
        worker that does not answer (it died) gets no students; with none left this
        raises RuntimeError."""
        with self._lock:
            now = time.monotonic()
            best, best_load = None, None
            for w in self.workers:
                try:
                    n = int(w.ask("clients", timeout=5.0))
                except Exception:
                    continue
                w.sent = [t for t in w.sent if now - t < PENDING_SECONDS]
                # redirected students who have not connected yet still count
                load = max(n, len(w.sent))
                if best_load is None or load < best_load:
                    best, best_load = w, load
            if best is None:
                raise RuntimeError("no lab process is answering")
            best.sent.append(now)
            return best

    def call(self, func: Callable[..., Any], *args: Any) -> list[Any]:
        """``func(lab, *args)`` in every worker (a module-level function: it is pickled);
        the results in worker order."""
        out = []
        for w in self.workers:
            status, value = w.ask(("call", func, args))
            if status != "ok":
                raise RuntimeError(f"lab process on port {w.port}: {value}")
            out.append(value)
        return out

    def _handler_class(self) -> type[http.server.BaseHTTPRequestHandler]:
        multi = self

        class Redirect(http.server.BaseHTTPRequestHandler):
            def do_GET(self) -> None:
                try:
                    worker = multi.pick()
                except Exception:
                    self.send_error(503, "the lab is starting or stopping")
                    return
                host = self.headers.get("Host") or multi.host
                name = urlsplit(f"//{host}").hostname or multi.host
                if ":" in name:  # an IPv6 literal
                    name = f"[{name}]"
                self.send_response(302)
                self.send_header("Location", f"http://{name}:{worker.port}{self.path}")
                self.send_header("Cache-Control", "no-store")
                self.send_header("Content-Length", "0")
                self.end_headers()

            do_HEAD = do_GET

            def log_message(self, format: str, *args: Any) -> None:
                pass  # one line per page load would flood a classroom's terminal

        return Redirect
