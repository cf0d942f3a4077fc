"""``afe-lab serve``: run the lab until Ctrl-C, as one lab process or several behind one
URL.

* :func:`serve` — the command: one :class:`~.lab.LabServer` (``--shared``, one core, or
  behind a reverse proxy), or a :class:`~.multi.MultiLab` front with ``processes`` lab
  processes;
* :func:`default_processes` — how many: three on a machine with two cores or more,
  sharing a class of :func:`default_class_size` (60);
* :func:`start_processes` — the front started, its fast paths logged, its banner printed.

The launch's keys (:class:`~.access.LabKeys`) are new at every start, or read from the
``keys`` file (created if missing) that several lab hosts share.

On an empty compile cache the simulator is compiled first, with a progress page on the
lab's port meanwhile (:mod:`.startup`); several lab processes start behind a front that
shows the same page until one is ready.
"""

from __future__ import annotations

import contextlib
import functools
import os
import shutil
import signal
import tempfile
import time
import webbrowser
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from ._viser_compat import log_fast_paths
from .access import AccessPolicy, LabKeys, lab_hosts, needs_key
from .console import banner, setup_logging
from .instructor import install_instructor_view, page_link
from .lab import LabServer, start_server
from .lessons import lesson_scenario
from .limits import FRAME_RATE_HZ, LabLimits, check_frame_rate
from .multi import MultiLab
from .startup import StartupProgress, compile_before_serving, progress_page
from .warmup import preload

#: processes of ``afe-lab serve`` on a machine with two cores or more
DEFAULT_PROCESSES = 3


def default_processes(shared: bool, public_url: str | None = None) -> int:
    """Lab processes for ``afe-lab serve``: three on a machine with two cores or more,
    one on a single core, in shared mode (a single simulation) and behind a reverse
    proxy (which routes each path to one lab process: docs/classroom.md).

    Three, not one per core: a lab process steps its sessions, draws them and runs
    viser's event loop under one GIL, and its stepping loop waits for that GIL after
    every session's compiled (GIL-free) step.  Measured on 2 cores with 60 students
    (``afe-lab bench --clients 60 --processes 3`` then ``2``, pairs, the host quiet):
    three processes of 20 had 27–362 passes more than 50 ms behind in 10 s, two of 30
    had 121–3691 (one pair the other way), for the same CPU and 21.4 plot updates a
    second each; in a slow minute of the host both fall behind.  Each process holds
    about 290 MB (docs/architecture.md, 2026-12-24)."""
    return 1 if shared or public_url or (os.cpu_count() or 1) < 2 else DEFAULT_PROCESSES


def default_class_size() -> int:
    """Students a default ``afe-lab serve`` takes on a machine with two cores or more:
    60, what two lab processes of 30 took before the third (which spreads the class
    thinner on the same two cores; it does not make room for more)."""
    return 2 * LabLimits().max_students


def serve(lesson: str = "paper-sim1", robot: str | None = None, host: str = "127.0.0.1",
          port: int = 8080, shared: bool = False, open_browser: bool = False,
          processes: int | None = None, allow_origins: Iterable[str] = (),
          public_url: str | None = None, keys_file: str | None = None,
          require_key: bool | None = None, max_students: int | None = None,
          controller: str | None = None, frame_rate: float | None = None) -> None:
    """``afe-lab serve``: run the lab until Ctrl-C (``processes`` labs behind one URL,
    see :mod:`.multi`; default :func:`default_processes`).  ``controller``
    (``FILE.py[:Class]``): a private lab with the student's class beside the built-in
    AFE (:mod:`.student_lab`; refused with any option that serves a class).
    ``frame_rate``: frames a second to every page [Hz] (None: the lab's 22; see
    :func:`~.limits.check_frame_rate`)."""
    rate = check_frame_rate(frame_rate)
    rates = {"publish_hz": rate}  # the plots at every frame
    if controller is not None:
        from .student_lab import refuse_student_code, start_student_lab

        refuse_student_code(host, shared, processes, max_students, keys_file, require_key,
                            public_url, allow_origins)
        _run_until_interrupted(start_student_lab(controller, lesson, robot, host, port,
                                                 **rates), open_browser)
        return
    n = default_processes(shared, public_url) if processes is None else int(processes)
    if processes is None and max_students is None and n > 1:
        max_students = default_class_size()
    if n < 1:
        raise ConfigError("processes", f"must be >= 1, got {n}")
    if shared and n > 1:
        raise ConfigError("processes", "--shared runs one simulation: it needs 1 process, "
                          f"got {n}")
    if public_url and n > 1:
        raise ConfigError("processes", "behind a reverse proxy (--public-url) each lab "
                          "process is one path of the proxy: start one afe-lab serve "
                          f"--processes 1 per path (docs/classroom.md), got {n}")
    if max_students is not None and max_students < 1:
        raise ConfigError("max-students", f"must be >= 1, got {max_students}")
    keys = LabKeys.from_file(Path(keys_file)) if keys_file else LabKeys.generate()
    # the class board of the instructor's page: a private folder of this launch
    board = tempfile.mkdtemp(prefix="afe-lab-class-")
    options: dict[str, Any] = {"keys": keys, "allow_origins": tuple(allow_origins),
                               "public_url": public_url, "require_key": require_key,
                               "on_start": functools.partial(install_instructor_view,
                                                             board), **rates}
    needed = needs_key(host, public_url) if require_key is None else bool(require_key)
    policy = AccessPolicy(keys, needed, lab_hosts(host), public_url=public_url,
                          allowed_origins=frozenset(allow_origins))

    def link(bound: int) -> str:
        shown = "localhost" if host in ("0.0.0.0", "", "::") else host
        return policy.link(public_url or f"http://{shown}:{bound}")

    scenario = lesson_scenario(lesson, robot)  # a bad lesson refused before any compile
    port, progress = compile_before_serving(host, port, link)
    lab: LabServer | MultiLab
    if n > 1:
        shown = progress or StartupProgress()
        shown.set_stage(f"starting {n} lab processes")
        if progress is not None:
            progress.release()  # the processes' front takes the port at once
        lab = start_processes(lesson, robot, host, port, n, max_students=max_students,
                              starting_page=lambda path: progress_page(shown, path),
                              **options)
    else:
        limits = LabLimits() if max_students is None else LabLimits(max_students=max_students)
        if progress is not None:
            preload(scenario)  # what start_server would otherwise wait for
            progress.release()
        lab = start_server(lesson, robot, host, port, shared, limits=limits, **options)
    _run_until_interrupted(lab, open_browser, board)


def _run_until_interrupted(lab: Any, open_browser: bool, board: str | None = None) -> None:
    """Serve until Ctrl-C or a plain kill (SIGTERM), then stop the lab (its processes)
    and remove the class board's folder."""
    with contextlib.suppress(ValueError):  # not the main thread (a test)
        signal.signal(signal.SIGTERM, _interrupt)
    try:
        if open_browser:
            webbrowser.open(lab.url)
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        pass
    finally:
        lab.stop()
        if board is not None:
            shutil.rmtree(board, ignore_errors=True)
        print("afe-lab: stopped", flush=True)


def _interrupt(*_args: Any) -> None:
    raise KeyboardInterrupt


def start_processes(lesson: str, robot: str | None, host: str, port: int,
                    processes: int, **options: Any) -> MultiLab:
    """A started :class:`~.multi.MultiLab`, its fast paths logged and its banner printed
    (a Ctrl-C while it starts stops the processes already running)."""
    setup_logging()
    multi = MultiLab(lesson, robot, host, port, processes, **options).start()
    if multi.fast_paths is not None:
        log_fast_paths(multi.fast_paths)
    print(banner(multi.scenario, False, multi.url, host, multi.port,
                 f"{processes} lab processes (ports {', '.join(map(str, multi.ports))}), "
                 "each student sent to the least busy, "
                 f"{multi.capacity} students at most, "
                 f"{options.get('publish_hz', FRAME_RATE_HZ):g} frames a second",
                 instructor=multi.instructor_url,
                 key_required=multi.policy.require_key,
                 class_view=page_link(multi.instructor_url)
                 if options.get("on_start") is not None else None), flush=True)
    return multi
