"""Where the points run: a local process pool (forkserver) or a Dask cluster, and each
worker's start-up (the compiled kernel loaded once).  Both executors yield
``(index, row)`` as points finish and stop cleanly on Ctrl-C or SIGTERM."""

from __future__ import annotations

import contextlib
import os
import time
import uuid
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

from ..config.scenario import Scenario
from ..errors import ConfigError
from .point import error_row, run_point, run_points, warm

#: Modules the forkserver imports once (numpy, pinocchio, numba and what a point runs),
#: the last of them loading the compiled kernel (:mod:`.preload`); every pool worker
#: forks from it with all of it in memory.  A name that does not import is skipped
#: silently by multiprocessing, so the tests import each one.
FORKSERVER_PRELOAD = ("afe_lab.simulation", "afe_lab.analysis.summary",
                      "afe_lab.analysis.condition", "afe_lab.sweep.executors",
                      "afe_lab.sweep.point", "afe_lab.sweep.preload")


def default_workers() -> int:
    """Worker processes by default: every core this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def init_worker(scenario: Scenario, point: Mapping[str, Any] | None, parent: int) -> None:
    """Process-pool worker start-up: Ctrl-C is the parent's business; the worker ends
    if the parent is killed outright; load the kernel."""
    import signal
    import threading

    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def watch() -> None:
        while True:
            time.sleep(1.0)
            try:
                os.kill(parent, 0)
            except ProcessLookupError:
                os._exit(1)
            except OSError:  # pragma: no cover - not ours to signal: still there
                pass

    threading.Thread(target=watch, name="afe-lab-parent-watch", daemon=True).start()
    warm(scenario, point)


def warm_quiet(scenario: Scenario, point: Mapping[str, Any] | None) -> bool:
    """Dask worker start-up: load the kernel; whether the warm-up run ran."""
    return warm(scenario, point) is not None


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """SIGTERM (``kill``, a batch system) stops a sweep like Ctrl-C: rows kept."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread() or \
            signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL:
        yield
        return

    def handler(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


def mp_context() -> Any:
    """The multiprocessing context of a pool: forkserver (preloaded with
    :data:`FORKSERVER_PRELOAD`) where there is one, spawn elsewhere."""
    import multiprocessing as mp

    if "forkserver" in mp.get_all_start_methods():
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload(list(FORKSERVER_PRELOAD))
        return ctx
    return mp.get_context("spawn")


def batches(todo: Sequence[tuple[int, dict[str, Any]]], size: int
            ) -> list[list[tuple[int, dict[str, Any]]]]:
    """``todo`` cut into consecutive tasks of ``size`` points (the last one shorter)."""
    size = max(1, int(size))
    return [list(todo[k : k + size]) for k in range(0, len(todo), size)]


def run_local(scenario: Scenario, todo: Sequence[tuple[int, dict[str, Any]]], workers: int,
              warm_point: Mapping[str, Any] | None,
              batch: int = 1) -> Iterator[tuple[int, dict[str, Any]]]:
    """The points ``todo`` (index, point) on a local pool of ``workers`` processes, each
    warmed with ``warm_point``, ``batch`` points per task; yields (index, row) as they
    finish.  A worker that dies gives error rows; closing the iterator early ends the
    workers at once."""
    from concurrent.futures import ProcessPoolExecutor, as_completed

    pool = ProcessPoolExecutor(max_workers=max(1, min(workers, len(todo))),
                               mp_context=mp_context(), initializer=init_worker,
                               initargs=(scenario, dict(warm_point or {}), os.getpid()))
    clean = False
    try:
        futures = {pool.submit(run_points, scenario, [p for _, p in task]): task
                   for task in batches(todo, batch)}
        for fut in as_completed(futures):
            task = futures[fut]
            try:
                rows = fut.result()
            except Exception as exc:  # a worker died (BrokenProcessPool) or similar
                rows = [error_row(point, exc) for _, point in task]
                if type(exc).__name__ == "BrokenProcessPool":
                    for row in rows:
                        row["message"] = (
                            "BrokenProcessPool: a worker process died (out of memory, a "
                            "crash, or a script that calls sweep() without `if __name__ == "
                            "\"__main__\":`); --resume runs this point again")
            for (i, _), row in zip(task, rows, strict=True):
                yield i, row
        clean = True
    finally:
        if clean:
            pool.shutdown(wait=True)
        else:
            _abort_pool(pool)


def _abort_pool(pool: Any) -> None:
    """Stop at once: cancel what has not started, end the worker processes we started."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in processes:
        if proc.is_alive():
            proc.terminate()
    for proc in processes:
        proc.join(timeout=10)


def run_dask(scenario: Scenario, todo: Sequence[tuple[int, dict[str, Any]]], workers: int,
             scheduler: str | None,
             warm_point: Mapping[str, Any] | None) -> Iterator[tuple[int, dict[str, Any]]]:
    """The points ``todo`` on the Dask scheduler at ``scheduler`` (every worker needs
    afe-lab installed) or, without one, on a local cluster of ``workers`` single-threaded
    processes; yields (index, row) as they finish."""
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise ConfigError("--executor", "dask needs the dask extra: "
                          "pip install 'afe-lab[dask]'") from None
    import logging

    cluster = None
    if scheduler:
        try:
            client = Client(scheduler, timeout="30s")
        except (OSError, TimeoutError) as exc:
            raise ConfigError("--scheduler", f"cannot reach the Dask scheduler "
                              f"{scheduler!r}: {exc}") from None
    else:
        cluster = LocalCluster(n_workers=max(1, workers), threads_per_worker=1,
                               processes=True, dashboard_address=None,
                               silence_logs=logging.ERROR)
        client = Client(cluster)
    futures: list[Any] = []
    clean = False
    try:
        client.run(warm_quiet, scenario, dict(warm_point or {}))  # every worker loads the kernel
        [shared] = client.scatter([scenario], broadcast=True)
        token = uuid.uuid4().hex[:12]
        index = {}
        for i, point in todo:
            fut = client.submit(run_point, shared, point, key=f"afe-lab-point-{token}-{i}",
                                pure=False)
            futures.append(fut)
            index[fut.key] = (i, point)
        for fut in as_completed(futures):
            i, point = index[fut.key]
            try:
                row = fut.result()
            except Exception as exc:  # a lost worker, a cancelled task
                row = error_row(point, exc)
            fut.release()
            yield i, row
        clean = True
    finally:
        if not clean:  # Ctrl-C also reaches local workers: their farewells are noise
            for name in ("distributed", "tornado", "asyncio"):
                logging.getLogger(name).setLevel(logging.CRITICAL)
        with contextlib.suppress(Exception):
            if futures:
                client.cancel(futures)
        with contextlib.suppress(Exception):
            client.close()
        if cluster is not None:
            with contextlib.suppress(Exception):
                cluster.close()

