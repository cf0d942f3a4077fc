"""``afe-lab bench --clients N``: the lab server under N students.

The server runs exactly as ``afe-lab serve`` does (warm-up, stepping loops,
publisher, viser; in this process, or in lab processes behind a front, see below).
The students are headless websocket clients in a child
process (so that their CPU is not counted as the server's): each one connects with
viser's protocol, reports a camera (which is when viser considers it connected and
the lab builds its session), then reads everything the server sends, unpacks it
(zstd + msgpack, as the browser does) and counts the plot updates.

Measured per run: whether every simulation kept real time (simulated time advanced /
wall time ≥ 0.98, and no slip: no stepping pass found a session more than 50 ms
behind), the largest lag at the start of a stepping pass (how far a session fell
behind while it waited its turn), the p99 and max step lateness (how far behind its
schedule a session was when a step finished), plot updates per second per client,
the server's CPU
(process time / wall time, in cores, and % of the machine), and the CPU of one 1 ms step
inside the sessions' ``sim.step`` calls ("step µs": on the host of 2026-12-16 10–14 µs
with 30–60 students and 21 µs with one, against the 6.7 µs of ``afe-lab bench --only
step``, which steps in a loop of its own; on that of 2026-12-23 13–16 µs against 11.7;
in the lab a session's steps come 20 at a time, on caches everything else has used
meanwhile), and "lab in": the longest wait of a student from opening the page to the
first plot, the N students opening it 50 ms apart as a class told to do so together
(2026-12-24: 30 students in one lab process waited 21–32 s while each of them read and
rendered the lesson and the course's path; 3–5 s since both are read once).

The server is what ``afe-lab serve`` runs: with ``processes`` > 1 a
:class:`~afe_lab.server.multi.MultiLab` front and its lab processes; the students
follow the front's redirect, and each lab process measures its own sessions and CPU
(:func:`_measure_begin`, :func:`_measure_end`), merged into one row.

``heavy`` > 0 (``afe-lab bench --clients 4 --heavy 1``): that many students run the
heaviest setting the lab allows (:func:`heavy_scenario`: the PHANToM with joint
flexibility, noise and both observers at the smallest step the lab runs, at the top
speed), and the row's real-time figures are the *others'*: the CPU budget of
:mod:`.limits` must keep them in real time (``heavy_rtf``: what the heavy ones get).
"""

from __future__ import annotations

import asyncio
import multiprocessing as mp
import os
import re
import sys
import time
from typing import Any

import numpy as np


def _camera_message() -> bytes:
    import msgspec

    return msgspec.msgpack.encode({
        "type": "ViewerCameraMessage", "wxyz": [1.0, 0.0, 0.0, 0.0],
        "position": [0.9, 0.0, 3.6], "fov": 0.9, "near": 0.01, "far": 100.0,
        "image_height": 800, "image_width": 800, "look_at": [0.9, 0.0, 0.0],
        "up_direction": [0.0, 1.0, 0.0]})


def _payload(frame: bytes, zstd: Any) -> bytes:
    """The msgpack part of a viser frame (zstd-compressed after a 16-byte header)."""
    size = int.from_bytes(frame[0:8], "little")
    csize = int.from_bytes(frame[8:16], "little")
    return zstd.decompress(frame[16:16 + csize], max_output_size=size)


def _lab_websocket_url(front: str) -> str:
    """ws://host:port of the lab a MultiLab front redirects a page load to."""
    import http.client
    from urllib.parse import urlsplit

    parts = urlsplit(front)
    conn = http.client.HTTPConnection(parts.hostname, parts.port, timeout=30)
    try:
        conn.request("GET", "/")
        response = conn.getresponse()
        location = response.getheader("Location")
    finally:
        conn.close()
    if response.status != 302 or not location:
        raise RuntimeError(f"{front}: expected a redirect, got HTTP {response.status}")
    target = urlsplit(location)
    return f"ws://{target.hostname}:{target.port}"


#: msgpack of the key "data" of a GuiUpdateMessage's updates (a uPlot data update)
_DATA_KEY = b"\xa4data"
_UPDATE = b"GuiUpdateMessage"
#: a live-charts frame (:mod:`.live_charts`): ``afeLabCharts.feed("token",<charts>,``
_FEED = re.compile(rb'afeLabCharts\.feed\("[0-9a-f]+",(\d+),')


def chart_updates(inner: bytes) -> int:
    """Chart updates a page can draw from one websocket frame's msgpack: each uPlot data
    update (viser keeps the newest per chart), and the live charts once per chart
    however many feeds the frame carries (the page draws them in one go)."""
    k = inner.count(_DATA_KEY) if _UPDATE in inner else 0
    if b"afeLabCharts.feed(" in inner:
        k += max((int(m) for m in _FEED.findall(inner)), default=0)
    return k


async def student(url: str, seconds: float, out: dict[str, Any], share: bool,
                  stop: Any = None) -> None:
    """One headless client for ``seconds`` (or until ``stop.is_set()``): connects,
    reports a camera, reads and unpacks everything, counts uPlot updates per second."""
    import websockets
    import zstandard

    from ._viser_compat import websocket_subprotocol

    opened = time.monotonic()  # the student opens the page
    if url.startswith("http"):  # a MultiLab front: the redirect names the student's lab
        url = await asyncio.to_thread(_lab_websocket_url, url)
    zstd = zstandard.ZstdDecompressor()
    plot_updates = 0
    frames = 0
    nbytes = 0
    first_plot = None
    per_second: dict[int, int] = {}
    bytes_per_second: dict[int, int] = {}
    async with websockets.connect(url, subprotocols=[websocket_subprotocol()],
                                  max_size=None, compression=None) as ws:
        await ws.send(_camera_message())
        if share:
            import msgspec

            await ws.send(msgspec.msgpack.encode({"type": "ShareUrlRequest"}))
        end = time.monotonic() + seconds
        while True:
            timeout = min(end - time.monotonic(), 0.25)
            if timeout <= 0 or (stop is not None and stop.is_set()):
                break
            try:
                frame = await asyncio.wait_for(ws.recv(), timeout)
            except TimeoutError:
                continue
            except websockets.exceptions.ConnectionClosed:
                break
            frames += 1
            nbytes += len(frame)
            # cheap on purpose (the students share the machine with the server): count
            # uPlot data updates in the unpacked msgpack instead of decoding every message
            inner = _payload(frame, zstd)
            k = chart_updates(inner)
            second = int(time.monotonic())
            bytes_per_second[second] = bytes_per_second.get(second, 0) + len(frame)
            if k:
                plot_updates += k
                if first_plot is None:
                    first_plot = time.monotonic()
                per_second[second] = per_second.get(second, 0) + k
    out.update(plot_updates=plot_updates, frames=frames, bytes=nbytes,
               first_plot=first_plot or time.monotonic(),
               wait_s=None if first_plot is None else first_plot - opened,
               per_second=per_second,
               bytes_per_second=bytes_per_second)


def _students_process(url: str, n: int, seconds: float, conn: Any, stop: Any = None) -> None:
    async def main() -> list[dict[str, Any]]:
        outs: list[dict[str, Any]] = [{} for _ in range(n)]
        tasks = []
        for i in range(n):
            tasks.append(asyncio.create_task(student(url, seconds, outs[i], False, stop)))
            await asyncio.sleep(0.05)
        await asyncio.gather(*tasks, return_exceptions=True)
        return outs

    try:
        c0 = time.process_time()
        outs = asyncio.run(main())
        for o in outs:
            o["process_cpu_s"] = time.process_time() - c0
        conn.send(outs)
    except Exception as exc:
        conn.send({"error": repr(exc)})


#: ids of the sessions this process made heavy (:func:`_make_heavy`)
_HEAVY: set[int] = set()


def heavy_scenario(dt: float) -> Any:
    """The heaviest setting a student can have the lab run: the PHANToM (5 joints), joint
    flexibility, velocity noise, the momentum and the disturbance observers, at step
    ``dt`` (the lab's floor)."""
    from ..config.scenario import load_scenario

    return load_scenario("paper-phantom", {
        "sim.dt": dt, "disturbances.flexibility.enabled": True,
        "disturbances.noise.enabled": True, "observers.momentum.enabled": True,
        "observers.disturbance.enabled": True})


def _make_heavy(lab: Any, count: int) -> list[int]:
    """Give ``count`` of the lab's sessions the heaviest setting at the top speed."""
    from .controls import SPEED_MAX

    chosen = list(lab.sessions.values())[:count]
    for s in chosen:
        s.replace_scenario(heavy_scenario(lab.dt_floor))
        s.set_speed(SPEED_MAX)
        _HEAVY.add(s.id)
    return [s.id for s in chosen]


def _worker_heavy(lab: Any, count: int) -> list[int]:
    return _make_heavy(lab, count)


def _thread_cpu() -> dict[str, float]:
    """CPU seconds per thread of this process, by thread name (Linux /proc)."""
    import threading

    tick = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
    out: dict[str, float] = {}
    for t in threading.enumerate():
        try:
            with open(f"/proc/self/task/{t.native_id}/stat") as fh:
                fields = fh.read().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        name = t.name
        if name.startswith("ThreadPoolExecutor"):
            name = "viser callback pool"
        elif "afe-lab" not in name and t is not threading.main_thread():
            name = "viser event loop and other threads"
        cpu = (int(fields[11]) + int(fields[12])) / tick
        out[name] = out.get(name, 0.0) + cpu
    return out


def _cpu_stat() -> list[int]:
    """The machine's CPU time counters (user nice system idle iowait irq softirq steal)."""
    try:
        with open("/proc/stat") as fh:
            return [int(v) for v in fh.readline().split()[1:9]]
    except (OSError, ValueError):
        return [0] * 8


def _measure_begin(lab: Any) -> dict[str, Any]:
    """Counters of one lab at the start of the measured window (the lateness and slips
    of its sessions are cleared)."""
    sessions = list(lab.sessions.values())
    for s in sessions:
        s.lateness.clear()
        s.slips = 0
        s.max_lag = 0.0
    return {
        "sessions": sessions, "t_sim": [s.sim.t for s in sessions],
        "steps": [s.steps_done for s in sessions], "step_cpu": [s.step_cpu_s for s in sessions],
        "views": list(lab.views), "plots": [v.plot_updates for v in lab.views],
        "publisher": lab.publisher.busy, "steppers": list(lab.stepper.stats()["busy"]),
        "threads": _thread_cpu(), "cpu": time.process_time(), "wall": time.perf_counter(),
        "n_plots": len(lab.views[0].plots.specs) if lab.views and lab.views[0].plots else 1,
    }


def _measure_end(lab: Any, begin: dict[str, Any]) -> dict[str, Any]:
    """What one lab did since :func:`_measure_begin` (picklable: it crosses processes)."""
    cpu1, wall1 = time.process_time(), time.perf_counter()
    wall = wall1 - begin["wall"]
    sessions = begin["sessions"]
    timing = {k: 0.0 for k in ("frame", "scene", "plots", "panel")}
    for v in lab.views:
        for k in timing:
            timing[k] += v.timing[k]
    threads1 = _thread_cpu()
    return {
        "wall": wall, "cpu_s": cpu1 - begin["cpu"],
        "rtf": [(s.sim.t - t0) / wall for s, t0 in zip(sessions, begin["t_sim"], strict=True)],
        "heavy": [s.id in _HEAVY for s in sessions],
        "steps": sum(s.steps_done - a for s, a in zip(sessions, begin["steps"], strict=True)),
        "step_cpu_s": sum(s.step_cpu_s - a for s, a in zip(sessions, begin["step_cpu"],
                                                            strict=True)),
        "session_slips": [s.slips for s in sessions],
        "plot_heavy": [v.session is not None and v.session.id in _HEAVY
                       for v in begin["views"]],
        "lateness": np.concatenate([np.array(s.lateness) for s in sessions
                                    if s.id not in _HEAVY] or [np.zeros(1)]),
        "slips": sum(s.slips for s in sessions),
        "max_lag": max((s.max_lag for s in sessions if s.id not in _HEAVY), default=0.0),
        "plot_updates": [(b - a) / wall for a, b in zip(
            begin["plots"], [v.plot_updates for v in begin["views"]], strict=True)],
        "publisher_busy": (lab.publisher.busy - begin["publisher"]) / wall,
        "stepper_busy": [(b - a) / wall for a, b in zip(begin["steppers"],
                                                         lab.stepper.stats()["busy"],
                                                         strict=True)],
        "timing": timing, "frames": sum(v.frames for v in lab.views) or 1,
        "workers": lab.stepper.workers,
        "threads": {k: (v - begin["threads"].get(k, 0.0)) / wall for k, v in threads1.items()},
        "n_plots": begin["n_plots"],
    }


_BEGUN: dict[str, Any] = {}  # a worker process's begin counters, between the two calls


def _worker_begin(lab: Any) -> bool:
    _BEGUN["state"] = _measure_begin(lab)
    return True


def _worker_end(lab: Any) -> dict[str, Any]:
    return _measure_end(lab, _BEGUN.pop("state"))


def _worker_drawn(lab: Any) -> int:
    """Sessions of a worker's lab that have a drawn view."""
    drawn = {id(v.session) for v in lab.views if v.frames > 0}
    return sum(1 for s in lab.sessions.values() if id(s) in drawn)


def bench_one(n: int, seconds: float = 10.0, settle: float = 3.0,
              lab_options: dict[str, Any] | None = None, processes: int = 1,
              heavy: int = 0) -> dict[str, Any]:
    """Run the server with ``n`` clients for ``seconds`` (after ``settle``); one row.

    ``processes`` > 1 serves them as ``afe-lab serve`` does on a multi-core machine: a
    :class:`~afe_lab.server.multi.MultiLab` front that spreads the students over that
    many lab processes; the row adds up the processes' CPU and merges their sessions.
    ``heavy``: students given the heaviest setting (in the first process), whose figures
    are reported apart (``heavy_rtf``).
    """
    from .lab import start_server
    from .multi import MultiLab

    options = dict(lab_options or {})
    if processes > 1:
        lab: Any = MultiLab(port=0, processes=processes, **options).start()
        url = lab.url
    else:
        lab = start_server(port=0, verbose=False, **options)
        url = f"ws://127.0.0.1:{lab.port}"
    try:
        ctx = mp.get_context("spawn")
        parent, child = ctx.Pipe()
        stop = ctx.Event()
        proc = ctx.Process(target=_students_process,
                           args=(url, n, 600.0, child, stop), daemon=True)
        proc.start()
        if processes > 1:
            end = time.monotonic() + 60.0 + 0.5 * n
            while sum(lab.call(_worker_drawn)) != n:
                if time.monotonic() > end:
                    raise TimeoutError(f"{sum(lab.call(_worker_drawn))} sessions live, "
                                       f"expected {n}")
                time.sleep(0.1)
        else:
            lab.wait_for_sessions(n, timeout=60.0 + 0.5 * n)
        if heavy:
            if processes > 1:
                lab.workers[0].ask("call", (_worker_heavy, (heavy,)), timeout=120.0)
            else:
                _make_heavy(lab, heavy)
            settle += 2.0  # the heavy views rebuild for the PHANToM
        time.sleep(settle)
        stat0 = _cpu_stat()
        mono0 = time.monotonic()
        if processes > 1:
            lab.call(_worker_begin)
            time.sleep(seconds)
            parts = lab.call(_worker_end)
        else:
            begin = _measure_begin(lab)
            time.sleep(seconds)
            parts = [_measure_end(lab, begin)]
        stat1 = _cpu_stat()
        delta = [b - a for a, b in zip(stat0, stat1, strict=True)]
        total_ticks = sum(delta) or 1
        stop.set()
        students = parent.recv() if parent.poll(30.0) else {"error": "timeout"}
        proc.join(10.0)
        row = _row(n, parts, delta, total_ticks, processes)
        wall = max(p["wall"] for p in parts)
        n_plots = max(p["n_plots"] for p in parts)
        if isinstance(students, list) and students:
            # whole seconds inside the measured window, as the students saw them
            secs = range(int(mono0) + 1, int(mono0 + wall))
            n_plots = max(1, n_plots)
            got = [np.mean([st.get("per_second", {}).get(k, 0) for k in secs]) / n_plots
                   for st in students] if len(secs) else [0.0]
            row["client_plot_refresh_hz"] = float(np.mean(got))
            row["client_plot_refresh_hz_min"] = float(np.min(got))
            row["students_process_cpu_s"] = students[0].get("process_cpu_s")
            # from opening the page to the first plot, as each student saw it (they
            # open it 50 ms apart, as a class does when told "open the lab now")
            waits = [st.get("wait_s") for st in students]
            row["first_plot_s_max"] = (float(max(waits)) if all(w is not None for w in waits)
                                       else float("nan"))
            row["client_kB_per_s"] = float(np.mean([
                np.mean([st.get("bytes_per_second", {}).get(k, 0) for k in secs])
                for st in students])) / 1e3 if len(secs) else 0.0
        elif isinstance(students, dict):
            row["client_error"] = students.get("error")
        return row
    finally:
        lab.stop()


def _row(n: int, parts: list[dict[str, Any]], delta: list[int], total_ticks: int,
         processes: int) -> dict[str, Any]:
    """One bench row from the measurements of every lab process."""
    wall = max(p["wall"] for p in parts)
    rtf = [r for p in parts for r, h in zip(p["rtf"], p["heavy"], strict=True) if not h]
    heavy_rtf = [r for p in parts for r, h in zip(p["rtf"], p["heavy"], strict=True) if h]
    late = np.concatenate([p["lateness"] for p in parts])
    slips = sum(k for p in parts for k, h in zip(p["session_slips"], p["heavy"], strict=True)
                if not h)
    plots = [u for p in parts for u, h in zip(p["plot_updates"], p["plot_heavy"],
                                               strict=True) if not h]
    cpu = sum(p["cpu_s"] for p in parts)
    frames = sum(p["frames"] for p in parts)
    timing = {k: sum(p["timing"][k] for p in parts) for k in parts[0]["timing"]}
    threads: dict[str, float] = {}
    for p in parts:
        for k, v in p["threads"].items():
            threads[k] = round(threads.get(k, 0.0) + v, 3)
    cores = os.cpu_count() or 1
    return {
        "clients": n,
        "processes": processes,
        "heavy": len(heavy_rtf),
        "heavy_rtf": [float(r) for r in heavy_rtf],
        "others_plot_hz_min": float(min(plots)) if plots else 0.0,
        "real_time": bool(min(rtf, default=0.0) >= 0.98 and slips == 0),
        "rtf_min": float(min(rtf, default=0.0)),
        "slips": int(slips),
        "p99_lateness_ms": float(np.percentile(late, 99) * 1e3) if late.size else 0.0,
        "max_lateness_ms": float(late.max() * 1e3) if late.size else 0.0,
        # the largest lag at the start of a pass (between its steps a session waits)
        "max_lag_ms": 1e3 * max(p["max_lag"] for p in parts),
        "plot_updates_per_s": float(np.mean(plots)) if plots else 0.0,
        "server_cpu_cores": cpu / wall,
        "server_cpu_pct": 100.0 * cpu / wall / cores,
        "stepper_busy": [b for p in parts for b in p["stepper_busy"]],
        # CPU per 1 ms step inside the sessions' sim.step calls (the compiled loop and
        # its call), against `afe-lab bench --only step` alone: what sharing costs
        "lab_step_us": 1e6 * sum(p["step_cpu_s"] for p in parts) / max(
            1, sum(p["steps"] for p in parts)),
        "publisher_busy": [p["publisher_busy"] for p in parts],
        "publish_ms_per_view_frame": {k: 1e3 * v / frames for k, v in timing.items()},
        "workers": [p["workers"] for p in parts],
        "thread_cpu_cores": threads,
        # the machine during the run: hypervisor steal and idle, % of all CPUs
        "machine_steal_pct": 100.0 * delta[7] / total_ticks,
        "machine_idle_pct": 100.0 * (delta[3] + delta[4]) / total_ticks,
    }


def run_bench(clients: list[int], seconds: float = 10.0,
              processes: int | None = None, heavy: int = 0,
              frame_rate: float | None = None) -> list[dict[str, Any]]:
    """One row per client count; prints a table and returns the rows.  ``processes``:
    lab processes, by default as many as ``afe-lab serve`` starts; ``heavy``: students
    (of each count) with the heaviest setting, the others' figures in the table;
    ``frame_rate``: the lab's frames a second, as ``afe-lab serve --frame-rate``."""
    from ..errors import ConfigError
    from .launch import default_processes
    from .limits import LabLimits, check_frame_rate

    rate = check_frame_rate(frame_rate)

    procs = default_processes(False) if processes is None else int(processes)
    room = procs * LabLimits().max_students
    too_many = [n for n in clients if int(n) > room]
    if too_many:  # the lab would show them "the lab is full"; say so before starting
        raise ConfigError("--clients", f"{max(too_many)} students do not fit {procs} lab "
                          f"process{'es' if procs > 1 else ''} of "
                          f"{LabLimits().max_students} each (at most {room}; more with "
                          "--processes)")
    rows = []
    for n in clients:
        print(f"afe-lab bench: {n} client{'s' if n != 1 else ''} for {seconds:g} s, "
              f"{procs} lab process{'es' if procs > 1 else ''}, {rate:g} frames a second …",
              file=sys.stderr, flush=True)
        rows.append(bench_one(int(n), float(seconds), processes=procs, heavy=heavy,
                              lab_options={"publish_hz": rate}))
    print(format_table(rows))
    if heavy:
        for r in rows:
            print(f"{r['clients']} clients, {r['heavy']} heavy: the others ran at >= "
                  f"{r['rtf_min']:.3f}× real time with >= {r['others_plot_hz_min']:.1f} plot "
                  f"updates/s (server side) and {r.get('client_plot_refresh_hz_min', 0.0):.1f}"
                  f" (slowest client); the heavy ones at "
                  f"{', '.join(f'{x:.2f}×' for x in r['heavy_rtf'])} real time")
    return rows


def format_table(rows: list[dict[str, Any]]) -> str:
    head = (f"{'clients':>7}  {'procs':>5}  {'real time':>9}  {'min RTF':>7}  {'slips':>5}  "
            f"{'max lag':>8}  {'p99 late':>9}  "
            f"{'max late':>9}  {'plots/s/client':>14}  {'server CPU':>14}  {'step µs':>7}  "
            f"{'kB/s/client':>11}  {'steal':>5}  {'lab in [s]':>10}")
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(
            f"{r['clients']:>7}  {r.get('processes', 1):>5}  "
            f"{'yes' if r['real_time'] else 'NO':>9}  {r['rtf_min']:>7.3f}  "
            f"{r.get('slips', 0):>5}  {r.get('max_lag_ms', 0.0):>6.1f}ms  "
            f"{r['p99_lateness_ms']:>7.1f}ms  {r['max_lateness_ms']:>7.1f}ms  "
            f"{r.get('client_plot_refresh_hz', r['plot_updates_per_s']):>14.1f}  "
            f"{r['server_cpu_cores']:>5.2f} cores {r['server_cpu_pct']:>3.0f}%  "
            f"{r.get('lab_step_us', 0.0):>7.1f}  "
            f"{r.get('client_kB_per_s', 0.0):>11.0f}  {r.get('machine_steal_pct', 0.0):>4.0f}%"
            f"  {r.get('first_plot_s_max', float('nan')):>10.1f}")
    return "\n".join(lines)

