"""The compiled kernel made ready before a first run, on both cores when the cache is
empty.

numba compiles one function at a time in a process, and the first run after an install
(or after any change to a kernel module, :data:`~afe_lab.model.jit.KERNEL_MODULES`)
compiles the whole step.  Its call tree has two independent halves below the closed
loop's right-hand side: the controller (:func:`~afe_lab.loop.controller.control_law_into`
with the Slotine–Li torques, J̇ and J†) and the true world
(:func:`~afe_lab.loop.plant.plant_rhs_into` with M, C q̇ + g and the contact, and
:func:`~afe_lab.loop.observers.observers_rhs_into`).  :func:`ensure_compiled` compiles
one half in this process while a helper process compiles the other; both land in
numba's cache (keyed by the source hash as always), and the step itself then compiles
on top of them, loading both halves from the cache, while the helper compiles the CSV
writer of long tables (:func:`compile_writer`).

Several processes starting at once (the lab's processes, a sweep's parent) coordinate
through file locks in the cache folder: each takes a half nobody holds, waits for the
other, and the first to take the last lock compiles the step while the others wait and
then load it.  With a warm cache none of this runs: :func:`kernel_cached` is a file test.

The halves are compiled by calling them from Python on a scenario's arrays: their
specialisation does not depend on the scenario (the arrays' types are the same for
every robot and lesson), so it is the one the step uses.
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

#: The halves, and the order a process tries them in (the helper starts at the other end).
PARTS = ("control", "plant")
_SCENARIO = "paper-sim1"


def kernel_cached() -> bool:
    """Whether numba's cache holds the compiled step for this source version."""
    from .model.jit import JIT_ENABLED, cache_dir

    if not JIT_ENABLED:
        return True
    folder = cache_dir()
    return folder.is_dir() and any(folder.rglob("closed_loop.advance-*.nbi"))


@contextlib.contextmanager
def _locked(name: str, wait: bool = True) -> Iterator[bool]:
    """An exclusive lock on ``<cache>/<name>.lock`` (blocking, or try once); yields
    whether it is held.  Without fcntl (not Unix) every lock is granted at once."""
    from .model.jit import cache_dir

    try:
        import fcntl
    except ImportError:  # pragma: no cover - not Unix
        yield True
        return
    folder = cache_dir()
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / f"{name}.lock", "a") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
        except BlockingIOError:
            yield False
            return
        try:
            yield True
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def _arrays() -> Any:
    """A Simulation of :data:`_SCENARIO` (building it compiles nothing of the step)."""
    from .simulation import Simulation

    return Simulation(_SCENARIO, {"sim.duration": 0.01})


def compile_part(part: str) -> None:
    """Compile (or load from the cache) one half of the step: ``"control"`` or
    ``"plant"`` (with the observers)."""
    import numpy as np

    from .model.kinematics import ToolFrames

    sim = _arrays()
    n, m, nj, lay = sim.n, sim.m, sim.rb.n_joints, sim.layout
    x = sim.x.copy()
    frames = ToolFrames(np.zeros(m), np.zeros((m, n)), np.zeros((nj, 3, 3)),
                        np.zeros((nj, 3)), np.zeros((nj, 3)), np.zeros((3, nj)), np.zeros(3),
                        np.zeros((nj, 3, 3)))
    frames.rotations[:] = np.eye(3)
    frames.orientations[:] = np.eye(3)
    scratch = np.zeros(sim._scratch.shape[0])
    z = x[lay.n_plant : lay.n_plant + lay.n_ctrl].copy()
    if part == "control":
        from .loop.controller import control_law_into

        control_law_into(0.0, x[:n].copy(), x[n : 2 * n].copy(), z, sim.rb, lay, sim.ct,
                         frames, scratch, np.zeros(n), np.zeros(lay.n_ctrl), np.zeros(m),
                         np.zeros(lay.n_force))
    elif part == "plant":
        from .loop.observers import observers_rhs_into
        from .loop.plant import plant_rhs_into

        plant_rhs_into(0.0, x[: lay.n_plant].copy(), np.zeros(n), sim.rb, sim.pl, sim.env,
                       frames, True, scratch, np.zeros(lay.n_plant), np.zeros(m))
        observers_rhs_into(x[:n].copy(), x[n : 2 * n].copy(), np.zeros(n),
                           x[lay.n_plant + lay.n_ctrl :].copy(), sim.rb, sim.ob, scratch,
                           np.zeros(lay.n_obs), np.zeros(m), np.zeros(m))
    else:
        raise ValueError(f"unknown part {part!r}; parts: {PARTS}")


def compile_writer() -> None:
    """Compile (or load) the CSV writer of long tables (:mod:`afe_lab.float_text_compiled`,
    about 3 s): the helper process does it once its half is done, while the step
    compiles in the other (on one core, the one process after the step), so that a
    first long run or the lab's first download of a long trace does not wait for it."""
    import numpy as np

    from .float_text import format_rows

    format_rows(np.zeros((1, 1)), compiled=True)


def _compile_writer_unless_held() -> None:
    """:func:`compile_writer`, unless another process holds its lock (and compiles it)."""
    with _locked("writer", wait=False) as mine:
        if mine:
            compile_writer()


def _compile_step() -> None:
    """The step itself (loading both halves from the cache)."""
    sim = _arrays()
    sim.step(1)


def build(first: str = PARTS[0], step: bool = True) -> None:
    """This process's share: the halves nobody else holds (starting with ``first``);
    with ``step``, once both are done, the step (the first process to get there
    compiles it, the others then load it)."""
    order = [first] + [p for p in PARTS if p != first]
    for part in order:
        with _locked(f"part-{part}", wait=False) as mine:
            if mine:
                compile_part(part)
    if not step:  # a helper: the CSV writer too, beside the step
        _compile_writer_unless_held()
        return
    for part in order:  # wait for the halves another process holds
        with _locked(f"part-{part}"):
            pass
    with _locked("step"):
        _compile_step()


def ensure_compiled(parallel: bool = True) -> str:
    """Make the compiled step ready: ``"cached"`` (nothing to do), or ``"compiled"``
    (on an empty cache: half of it by a helper process when ``parallel`` and there is
    a second core).  Any failure of the helper only costs time: this process compiles
    what is missing."""
    if kernel_cached():
        return "cached"
    helper = None
    if parallel and (os.cpu_count() or 1) > 1:
        helper = subprocess.Popen([sys.executable, "-m", "afe_lab.warmup", PARTS[-1]],
                                  stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL, cwd=Path.cwd())
    try:
        build(PARTS[0])
        if helper is None:  # one core: the CSV writer here too (a helper would have)
            _compile_writer_unless_held()
    finally:
        if helper is not None:
            helper.wait()
    return "compiled"


def main(argv: list[str] | None = None) -> int:
    """``python -m afe_lab.warmup [PART]``: the helper process of :func:`ensure_compiled`."""
    args = sys.argv[1:] if argv is None else argv
    build(args[0] if args else PARTS[-1], step=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
