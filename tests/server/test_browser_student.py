"""``afe-lab serve --controller mine.py`` in a real headless Chromium: the student's file
runs beside the built-in AFE, both estimates on the same charts; a save that does not
load, and one that raises in a step, show the file and line in the lab while the last
good version keeps running; saving the reference solution reloads it, and its F̂ lies on
the built-in AFE's.  Launch flags and waits as in test_browser.py.

``AFE_LAB_SCREENSHOT=1`` also refreshes ``assets/lab-exercise-screenshot.png`` (the
README's "write your own AFE": a student's AFE update with a hundredth of the gain beside
the built-in AFE).
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from urllib.parse import urlparse

import numpy as np
import pytest

from lab_tab import LabTab, wait_until
from student_files import ROOT, SOLUTION, STARTER, save

pytestmark = [
    pytest.mark.browser,
    pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection"),
]


@pytest.fixture(scope="module")
def mine(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("student") / "mine.py"
    save(path, STARTER.read_text())
    return path


@pytest.fixture(scope="module")
def lab(mine):
    from afe_lab.server.student_lab import start_student_lab

    server = start_student_lab(mine, port=0, verbose=False)
    yield server
    server.stop()


class Tab(LabTab):
    """A tab of the student's lab; the notifications stay (the tests read them)."""

    def __init__(self, browser, lab) -> None:
        super().__init__(browser, lab, dismiss=False)


def plotted(tab, label: str) -> np.ndarray:
    """The values of the series ``label`` the page draws now (a gap: NaN)."""
    return np.array([np.nan if v is None else v for v in tab.series(label)], dtype=float)


def line_of(text: str, needle: str) -> int:
    return next(i for i, ln in enumerate(text.splitlines(), 1) if needle in ln)


def test_edit_save_reload_in_the_browser(browser, lab, mine) -> None:
    tab = Tab(browser, lab)
    s = tab.session
    try:
        # the starter runs beside the built-in AFE: both estimates on the force chart
        assert wait_until(lambda: "mine.py: MyAFE" in tab.text() and "version 1"
                          in tab.text(), 30.0)
        for label in ("F̂_x (AFE)", "F̂_x (yours)", "F_x real", "F_x real (yours)"):
            assert wait_until(lambda label=label: label in tab.text(), 20.0), label
        assert wait_until(lambda: s.sim.t > 1.0, 30.0)
        assert wait_until(lambda: len(plotted(tab, "F̂_x (yours)")) > 20, 20.0)
        for label in ("F̂_x (AFE)", "F̂_x (yours)", "x tool (yours)"):
            assert np.isfinite(plotted(tab, label)).all(), label
        hosts = {urlparse(u).hostname for u in tab.requests if u.startswith("http")}
        assert hosts <= {"127.0.0.1", "localhost"}, f"the page fetched from {hosts}"
        tab.shot("student-01-starter")

        # a save that does not load: file and line shown, version 1 keeps running
        tab.dismiss_notifications()
        broken = STARTER.read_text().replace(
            "return np.zeros(self.ctx.m)  # TODO: F̂ never moves", "return np.zeros(self.ctx.m) +")
        line = line_of(broken, "return np.zeros(self.ctx.m) +")
        save(mine, broken)
        assert wait_until(lambda: "Your file mine.py did not load" in tab.text(), 20.0)
        # the block above the charts (the notification may come a frame before it)
        assert wait_until(lambda: f"✖ mine.py:{line}: SyntaxError" in tab.text() and
                          "version 1 keeps running" in tab.text(), 20.0), tab.text()[-2000:]
        t0, steps0 = s.sim.t, s.pair.student.steps
        assert wait_until(lambda: s.sim.t > t0 + 1.0 and s.pair.student.steps > steps0, 20.0)
        assert s.pair.student.state.status == "running" and s.sim.state.status == "running"
        tab.shot("student-02-syntax-error")

        # a save that loads but raises in a step: its line, and version 1 takes over
        old = "        ctx, law = self.ctx, self.ctx.law\n"
        raising = STARTER.read_text().replace(
            old, old + "        if t > 0.3:\n            gains = {}['Gamma_F']\n", 1)
        line = line_of(raising, "gains = {}['Gamma_F']")
        save(mine, raising)
        assert wait_until(lambda: f"✖ mine.py:{line}: KeyError" in tab.text() and
                          "the last good one, runs meanwhile" in tab.text(), 30.0), \
            tab.text()[-2000:]
        assert lab.source.version_of(s.pair.cls) == 1
        t0 = s.sim.t
        assert wait_until(lambda: s.sim.t > t0 + 1.0, 20.0)
        assert s.pair.student.state.status == "running"
        tab.shot("student-03-step-error")

        # the reference solution: reloaded (version 3), its F̂ on the AFE's in contact
        tab.dismiss_notifications()
        save(mine, SOLUTION.read_text())
        assert wait_until(lambda: "version 3" in tab.text() and "✖" not in tab.text(),
                          20.0), tab.text()[-2000:]
        assert s.pair.error is None
        s.set_speed(4.0)  # into contact sooner (both runs share the CPU budget)
        assert wait_until(lambda: s.sim.t > 14.0 and s.frame().contact, 90.0)
        ref, yours = plotted(tab, "F̂_x (AFE)"), plotted(tab, "F̂_x (yours)")
        assert np.max(np.abs(ref)) > 1.0
        assert np.max(np.abs(ref - yours)) < 1e-6 * np.max(np.abs(ref))
        tab.shot("student-04-solution")
    finally:
        tab.page.close()


@pytest.mark.skipif(not os.environ.get("AFE_LAB_SCREENSHOT"),
                    reason="set AFE_LAB_SCREENSHOT=1 to refresh "
                           "assets/lab-exercise-screenshot.png")
def test_readme_screenshot(browser, lab, mine) -> None:
    """A student's AFE update with a hundredth of the gain (0.01 Γ_F): its F̂ (orange) lags
    the built-in AFE's (red), its force (purple) the built-in run's (blue)."""
    text = SOLUTION.read_text()
    slow = text.replace("rate = ctx.gains.Gamma_F * S_p", "rate = 0.01 * ctx.gains.Gamma_F * S_p")
    assert slow != text
    save(mine, slow)
    assert wait_until(lambda: (lab.source.poll(), lab.source.error is None
                               and "0.01 * ctx.gains" in mine.read_text())[1], 10.0)
    tab = Tab(browser, lab)
    s = tab.session
    try:
        assert wait_until(lambda: s.sim.t > 9.0 and s.frame().contact, 90.0)
        for _ in range(3):
            tab.dismiss_notifications()
            time.sleep(0.7)
        assert wait_until(lambda: s.frame().contact, 10.0, 0.01)
        ref, yours = plotted(tab, "F̂_x (AFE)"), plotted(tab, "F̂_x (yours)")
        assert np.max(np.abs(ref - yours)) > 2.0  # two estimates to see
        tab.page.screenshot(path=str(ROOT / "assets" / "lab-exercise-screenshot.png"))
        tab.shot("student-05-readme")
    finally:
        tab.page.close()
