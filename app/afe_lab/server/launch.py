"""``afe-lab serve``: run the lab until Ctrl-C, as one lab process or several behind one
URL.

* :func:`serve` — the command: one :class:`~.lab.LabServer` (``--shared``, or one
  core), or a :class:`~.multi.MultiLab` front with ``processes`` lab processes;
* :func:`default_processes` — how many: two on a machine with two cores or more;
* :func:`start_processes` — the front started, its fast paths logged, its banner printed.
"""

from __future__ import annotations

import os
import time
import webbrowser

from ..errors import ConfigError
from ._viser_compat import log_fast_paths
from .console import banner, setup_logging
from .lab import LabServer, start_server
from .multi import MultiLab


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
    lab: LabServer | MultiLab = start_processes(lesson, robot, host, port, n) if n > 1 \
        else start_server(lesson, robot, host, port, shared)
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


def start_processes(lesson: str, robot: str | None, host: str, port: int,
                    processes: int) -> MultiLab:
    """A started :class:`~.multi.MultiLab`, its fast paths logged and its banner printed
    (a Ctrl-C while it starts stops the processes already running)."""
    setup_logging()
    multi = MultiLab(lesson, robot, host, port, processes).start()
    if multi.fast_paths is not None:
        log_fast_paths(multi.fast_paths)
    print(banner(multi.scenario, False, multi.url, host, multi.port,
                 f"{processes} lab processes (ports {', '.join(map(str, multi.ports))}), "
                 "each student sent to the least busy"), flush=True)
    return multi
