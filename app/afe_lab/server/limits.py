"""What one student may cost the lab, and the reason each limit gives.  Pure (no viser).

A classroom shares one laptop: about 30 students on two cores (docs/classroom.md).  The
limits keep any one student's settings from taking the others below real time, and each
one says why when it applies:

* **step**: a lab session runs ``sim.dt`` ≥ :attr:`LabLimits.dt_floor` (1e-4 s, or the
  smallest step of the lab's own lessons if one is smaller); a smaller step is for
  ``afe-lab run``;
* **steps per second**: speed × (1 / sim.dt) ≤ :attr:`LabLimits.steps_per_second`: the
  speed slider stops at 2× for a step of 1e-4 s;
* **CPU**: the stepping of one session may use :attr:`LabLimits.cpu_budget` of a core
  (:class:`CpuBudget`); a heavier setting runs slower than real time, and says so;
* **trace**: the live trace logs at most one row per :attr:`LabLimits.log_interval` and
  holds at most :attr:`LabLimits.trace_bytes` (:func:`ring_rows`);
* **uploads**: at most :attr:`LabLimits.upload_bytes`, refused on the size the browser
  declares before any byte is buffered, one at a time; a websocket message at most
  :attr:`LabLimits.message_bytes`;
* **students**: at most :attr:`LabLimits.max_students` sessions in one lab process.

And the lab's one rate: :data:`FRAME_RATE_HZ` frames a second to every page (the arm and
the charts), which ``afe-lab serve --frame-rate`` sets within :data:`FRAME_RATE_RANGE_HZ`
(:func:`check_frame_rate`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

from ..errors import ConfigError

#: Frames a second each student's page gets: the arm's pose and a new piece of every
#: chart [Hz].  60 students at this rate fill two cores; at half of it a quarter of the
#: machine stays idle (docs/architecture.md, "what the slips of 60 students come from").
FRAME_RATE_HZ = 22.0
#: The frame rates ``afe-lab serve --frame-rate`` takes [Hz]: below 5 the arm jumps, above
#: 30 the rows of a 1 ms log are no longer new at every frame.
FRAME_RATE_RANGE_HZ = (5.0, 30.0)


def check_frame_rate(value: object) -> float:
    """``value`` as a frame rate [Hz] (None: :data:`FRAME_RATE_HZ`), or a one-line
    :class:`ConfigError` naming the option, the value and the range."""
    if value is None:
        return FRAME_RATE_HZ
    lo, hi = FRAME_RATE_RANGE_HZ
    try:
        rate = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        rate = math.nan
    if not (math.isfinite(rate) and lo <= rate <= hi):
        raise ConfigError("frame-rate", f"must be a number of frames a second within "
                          f"{lo:g}–{hi:g}, got {value!r}")
    return rate


@dataclass(frozen=True)
class LabLimits:
    """The lab's limits (defaults measured on the 2-core machine, docs/classroom.md).

    Attributes:
        dt_floor: Smallest ``sim.dt`` of a lab session [s] (the lab lowers it to its
            lessons' smallest step).
        steps_per_second: Steps a session may take per wall-clock second.
        cpu_budget: CPU one session's stepping may use [cores].
        log_interval: A live trace logs one row per this much simulated time at most [s].
        trace_bytes: The live trace's buffer per session [bytes].
        upload_bytes: Largest upload [bytes] (a downloaded setup is about 10 kB).
        message_bytes: Largest websocket message a client may send [bytes] (an upload
            part is 512 KiB).
        max_students: Student sessions per lab process.
    """

    dt_floor: float = 1e-4
    steps_per_second: float = 20_000.0
    cpu_budget: float = 0.10
    log_interval: float = 1e-3
    trace_bytes: int = 16 * 2**20
    upload_bytes: int = 512 * 1024
    message_bytes: int = 2**20
    max_students: int = 30

    def check_dt(self, dt: float, floor: float | None = None,
                 file: str | None = None) -> None:
        """ConfigError when ``dt`` is below the floor (``floor`` or :attr:`dt_floor`)."""
        low = self.dt_floor if floor is None else floor
        if dt < low * (1 - 1e-9):
            raise ConfigError("sim.dt", f"the lab steps at most this finely: sim.dt >= "
                              f"{low:g} s, got {dt:g} (a finer step needs more than a "
                              "student's share of the server; run it with afe-lab run)",
                              file)

    def max_speed(self, dt: float, ceiling: float) -> float:
        """The fastest speed [× real time] within :attr:`steps_per_second` at step ``dt``."""
        return min(ceiling, self.steps_per_second * dt)

    def live_log_every(self, dt: float, log_every: int) -> int:
        """``sim.log_every`` of a live run: the scenario's, or more so that a row covers at
        least :attr:`log_interval`."""
        return max(int(log_every), int(math.ceil(self.log_interval / dt - 1e-9)))

    def ring_rows(self, ring_seconds: float, row_interval: float, n_columns: int) -> int:
        """Rows of a live trace: ``ring_seconds`` of rows ``row_interval`` apart, within
        :attr:`trace_bytes` (8 bytes a value)."""
        wanted = int(ring_seconds / row_interval) + 1
        fits = self.trace_bytes // (8 * max(n_columns, 1))
        return max(min(wanted, fits), 16)

    def upload_refusal(self, size: int, parts: int, in_flight: int) -> str | None:
        """Why an upload of ``size`` bytes in ``parts`` parts is refused at its start (None:
        accepted); ``in_flight``: this client's uploads not finished yet."""
        if in_flight:
            return "one upload at a time: wait for the one in progress"
        if size > self.upload_bytes:
            return (f"the file is too large ({size:,} bytes; a setup is at most "
                    f"{self.upload_bytes:,} bytes)")
        if size < 0 or parts < 0 or parts > size // 1024 + 2:
            return "the browser announced an impossible transfer"
        return None


class CpuBudget:
    """A token bucket of CPU time for one session's stepping.

    The bucket fills at ``cores`` CPU-seconds per wall-clock second, up to ``burst``
    seconds' worth; each stepping pass spends what it measured (the stepping thread's CPU
    time), and takes no more steps than the bucket pays for at the session's measured cost
    per step.  ``limited`` says whether the last pass was cut short by the budget.  The
    small burst (50 ms: 5 ms of CPU at 0.1 core) bounds one pass, so that the sessions
    that share the heavy one's stepping loop wait at most that long for it.
    """

    def __init__(self, cores: float, burst: float = 0.05,
                 clock: Callable[[], float] = time.monotonic,
                 cpu_clock: Callable[[], float] = time.thread_time) -> None:
        self.cores = float(cores)
        self.capacity = self.cores * float(burst)
        self.credit = self.capacity
        self.clock = clock
        self.cpu_clock = cpu_clock
        self.cost = 0.0  # CPU seconds per step (running average)
        self.limited = False
        self._filled_at = clock()

    def allowed(self, steps: int) -> int:
        """Of ``steps`` owed, how many the budget pays for now (at least 1 when there is
        any credit, so that the cost is measured)."""
        now = self.clock()
        self.credit = min(self.capacity, self.credit + (now - self._filled_at) * self.cores)
        self._filled_at = now
        if self.cores <= 0 or steps <= 0:
            self.limited = False
            return steps
        if self.credit <= 0:
            self.limited = True
            return 0
        if self.cost <= 0:
            self.limited = False
            return min(steps, 100)  # the first pass measures the cost
        affordable = int(self.credit / self.cost)
        self.limited = affordable < steps
        return max(1, min(steps, affordable))

    def spend(self, cpu_seconds: float, steps: int) -> None:
        """Charge a pass that took ``steps`` steps and ``cpu_seconds`` of CPU.  The debt
        is at most one burst, and a pass far dearer than the running cost (the first
        step of a new structure loads its compiled code) moves the cost a little only:
        an outlier must not freeze the session while it is repaid."""
        self.credit = max(self.credit - cpu_seconds, -self.capacity)
        if steps > 0:
            per_step = cpu_seconds / steps
            if self.cost <= 0:
                self.cost = per_step
            elif per_step < self.cost:  # quick to learn that it is cheaper
                self.cost = 0.5 * self.cost + 0.5 * per_step
            else:
                self.cost = 0.8 * self.cost + 0.2 * min(per_step, 4.0 * self.cost)

    def reset_cost(self) -> None:
        """Forget the measured cost (the simulation was rebuilt)."""
        self.cost = 0.0
        self.limited = False
