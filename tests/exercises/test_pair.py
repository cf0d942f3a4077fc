"""The lab's side-by-side run (LockstepPair): the student's class and the built-in law on
the same settings, stepped together, changed together; the student's file reloaded when
it is saved, and a broken version shown with its file and line while the last good one
keeps running."""

from __future__ import annotations

import os
import textwrap

import numpy as np
from submissions import SOLUTIONS

from afe_lab.exercises.pair import LockstepPair

REFERENCE = (SOLUTIONS / "reference_afe.py").read_text()


def _save(path, text: str) -> None:
    path.write_text(text)
    stamp = path.stat().st_mtime + 1.0  # a new version, whatever the clock's resolution
    os.utime(path, (stamp, stamp))


def test_lockstep_with_the_built_in_law(tmp_path):
    pair = LockstepPair("paper-sim1", SOLUTIONS / "reference_afe.py",
                        {"sim.duration": 30.0}, ring_capacity=2000)
    for _ in range(10):
        assert pair.step(33) == ("running", "running")
    assert pair.reference.steps == pair.student.steps == 330
    assert pair.apply({"gains.K_F": 0.008}) == "live"
    pair.step(200)
    a, b = pair.reference.trace.array(), pair.student.trace.array()
    assert a.shape == b.shape and np.max(np.abs(a - b)) < 1e-6
    assert pair.reference.scenario.get("sim.control") == "sampled"
    assert pair.error is None and pair.good is pair.cls


def test_reload_on_save_and_keep_the_last_good_version(tmp_path):
    path = tmp_path / "mine.py"
    _save(path, REFERENCE)
    pair = LockstepPair("paper-sim1", path, {"sim.duration": 30.0}, ring_capacity=2000)
    first = pair.cls
    pair.step(100)
    assert pair.poll().changed is False
    # a syntax error: shown with its line, the running version stays
    _save(path, REFERENCE.replace("def step(self, t, q, qd):", "def step(self, t, q, qd)"))
    result = pair.poll()
    assert result.changed and not result.loaded
    assert pair.error.file == str(path) and pair.error.line > 0
    assert "SyntaxError" in str(pair.error)
    assert pair.cls is first and pair.step(10) == ("running", "running")
    assert pair.student.steps == 110
    # a version that loads but raises at t = 0.05 s: both restart with it, it fails,
    # the error names its line, and the last good version takes over from t = 0
    broken = REFERENCE.replace("        ctx = self.ctx\n        g = ctx.gains\n",
                               "        ctx = self.ctx\n        g = ctx.gains\n"
                               "        if t > 0.05:\n            raise ValueError('late')\n", 1)
    assert broken != REFERENCE
    _save(path, broken)
    assert pair.poll().loaded and pair.student.steps == 0 and pair.cls is not first
    pair.step(100)
    assert "ValueError: late" in str(pair.error) and pair.error.line > 0
    assert pair.cls is first and pair.student.steps == 0 and pair.reference.steps == 0
    assert pair.step(50) == ("running", "running")
    # fixed again: loads, restarts, runs; the error is gone
    _save(path, REFERENCE + "\n# fixed\n")
    assert pair.poll().loaded and pair.error is None
    pair.step(100)
    assert pair.good is pair.cls and pair.student.steps == pair.reference.steps == 100


def test_a_pair_with_an_observer(tmp_path):
    path = tmp_path / "obs.py"
    _save(path, textwrap.dedent((SOLUTIONS / "momentum_observer.py").read_text()))
    pair = LockstepPair("paper-singular", path, {"sim.duration": 2.0})
    assert pair.role == "observer"
    while pair.student.state.status != "completed":
        pair.step(250)
    ref, mine = pair.reference.trace, pair.student.trace
    assert np.array_equal(ref["f_x_hat"], mine["f_x_hat"])  # the same built-in AFE
    assert not np.array_equal(ref["f_x_hat_mob"], mine["f_x_hat_mob"])  # and your observer
