"""The lesson's checks of the students' runs for the instructor's page, evaluated away
from the lab's hot paths.

A lesson's checks can cost seconds of CPU (``virtual-spring``'s force-loop bandwidth
fits a second-order step response: 2–8 s measured here), and a push sends the whole class
to the end of the same run at once.  So:

* one checker thread per lab process, at the lowest CPU priority (Linux: ``nice`` 19 for
  that thread alone), evaluates one run at a time; the board shows "checking" meanwhile;
* a result is keyed by what it depends on — a hash of the trace from t = 0 to the
  lesson's end time and of the scenario — and kept in memory and in the launch's board
  folder, so that the students whose runs were identical (a pushed lesson nobody
  touched: the simulation is deterministic) cost one evaluation for the whole class.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import threading
from pathlib import Path
from typing import Any

log = logging.getLogger("afe_lab.server")

Checks = list[tuple[str, bool]]


def run_trace(session: Any) -> tuple[Any, Any]:
    """The session's run from t = 0 to the lesson's end time (the lab runs on past it),
    or to where it diverged, as a Trace, and its scenario."""
    from ..trace import Trace

    kept = session.trace_copy()
    scenario = session.sim.scenario
    data = kept.array()
    if len(data):
        data = data[data[:, kept.index["t"]] <= session.lesson_duration + 1e-9]
    trace = Trace(list(kept.columns), max(len(data), 1))
    trace.extend(data)
    trace.meta.update(kept.meta)
    return trace, scenario


def evaluate(trace: Any, scenario: Any) -> Checks:
    """The scenario's checks on ``trace``: ``[(name, passed)]``."""
    from ..analysis.checks import evaluate_checks
    from ..analysis.metrics import compute_metrics

    metrics = compute_metrics(trace, float(scenario.get("metrics.window")),
                              list(scenario.get("metrics.extra")), scenario)
    return [(c["name"], bool(c["passed"])) for c in evaluate_checks(scenario.checks, trace,
                                                                     metrics)]


def run_key(trace: Any, scenario: Any) -> str:
    """What a run's checks depend on: its trace and its scenario."""
    digest = hashlib.blake2b(digest_size=16)
    digest.update(trace.array().tobytes())
    digest.update(scenario.to_toml().encode())
    return digest.hexdigest()


class RunChecker:
    """The checker thread of one lab process (see the module docstring).

    ``result(session, key)`` is the checks of the session's run ``key`` (any value that
    changes with the run: a reset, another scenario), or None while they are evaluated.
    """

    def __init__(self, folder: Path | None) -> None:
        self.folder = folder
        self.evaluated = 0  # runs evaluated here (not found in a cache)
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._jobs: dict[int, tuple[Any, Any]] = {}  # session id -> (run key, session)
        self._results: dict[int, tuple[Any, Checks]] = {}
        self._cache: dict[str, Checks] = {}
        self._thread = threading.Thread(target=self._run, name="afe-lab-class-checks",
                                        daemon=True)
        self._thread.start()

    def result(self, session: Any, key: Any) -> Checks | None:
        with self._lock:
            done = self._results.get(session.id)
            if done is not None and done[0] == key:
                return done[1]
            if self._jobs.get(session.id, (None,))[0] != key:
                self._jobs[session.id] = (key, session)
                self._wake.set()
        return None

    def forget(self, session_id: int) -> None:
        with self._lock:
            self._jobs.pop(session_id, None)
            self._results.pop(session_id, None)

    def stop(self) -> None:
        self._stop.set()
        self._wake.set()

    def _cached(self, digest: str) -> Checks | None:
        if digest in self._cache:
            return self._cache[digest]
        if self.folder is None:
            return None
        with contextlib.suppress(OSError, ValueError, TypeError):
            data = json.loads((self.folder / f"checks-{digest}.json").read_text())
            return [(str(n), bool(p)) for n, p in data]
        return None

    def _store(self, digest: str, checks: Checks) -> None:
        self._cache[digest] = checks
        if self.folder is not None and self.folder.is_dir():
            path = self.folder / f"checks-{digest}.json"
            tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
            with contextlib.suppress(OSError):
                tmp.write_text(json.dumps(checks))
                os.replace(tmp, path)

    def _run(self) -> None:
        with contextlib.suppress(AttributeError, OSError):  # Linux: this thread only
            os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), 19)
        while not self._stop.is_set():
            self._wake.wait(1.0)
            with self._lock:
                if not self._jobs:
                    self._wake.clear()
                    continue
                sid = next(iter(self._jobs))
                key, session = self._jobs.pop(sid)
            try:
                trace, scenario = run_trace(session)
                digest = run_key(trace, scenario)
                checks = self._cached(digest)
                if checks is None:
                    checks = evaluate(trace, scenario)
                    self.evaluated += 1
                    self._store(digest, checks)
            except Exception as exc:  # a check that cannot be evaluated: none shown
                log.warning("class board: checks of session %s failed: %r", sid, exc)
                checks = []
            with self._lock:
                if sid not in self._jobs:  # not restarted meanwhile
                    self._results[sid] = (key, checks)
