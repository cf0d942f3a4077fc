"""End to end in a real headless Chromium (Debian's ``chromium``, driven by playwright):
the page loads offline, shows the 3D canvas and the controls, a gain typed into its
number box reaches the student's session and the plots, a second tab is independent,
and a diverging run says so.  Screenshots go to ``test-artifacts/`` (git-ignored).

``AFE_LAB_SCREENSHOT=1`` also refreshes ``assets/lab-screenshot.png`` (the README's).
"""

from __future__ import annotations

import itertools
import math
import os
import re
import time
from pathlib import Path
from urllib.parse import urlparse

import numpy as np
import pytest

from lab_tab import LabTab, wait_until
from lesson_files import all_lesson

pytestmark = [
    pytest.mark.browser,
    # a tab closed mid-frame: viser warns once per departed client; the server silences
    # exactly this warning (afe_lab.server.console.install_warning_filter), pytest resets it
    pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection"),
]


ROOT = Path(__file__).resolve().parents[2]  # the repository
SYMBOLS = ("Λ", "K_V", "K_p", "Γ_φ", "Γ_F", "Γ_Ξ", "K_F", "K_e")


@pytest.fixture(scope="module")
def lab():
    from afe_lab.server.lab import start_server

    server = start_server(port=0, verbose=False)
    yield server
    server.stop()


@pytest.fixture(scope="module")
def open_lab(tmp_path_factory):
    """A lab on a lesson with ``settings = "all"``: every generic control is editable
    (Simulation 1 locks K_p and K_V, which the tests below drive)."""
    from afe_lab.server.lab import start_server

    path = all_lesson(tmp_path_factory.mktemp("lessons") / "all-sim1")
    server = start_server(str(path), port=0, verbose=False)
    yield server
    server.stop()


class Tab(LabTab):
    """One browser tab on the lab (:class:`lab_tab.LabTab`) and its controls."""

    def number_box(self, label: str):
        """The number box of the control whose label reads exactly ``label``."""
        lab_el = self.page.locator("label").filter(
            has_text=re.compile(rf"^\s*{re.escape(label)}\s*$")).first
        row = lab_el.locator("xpath=ancestor::div[contains(@class,'mantine-Flex-root')][1]")
        return row.locator("input.mantine-NumberInput-input").first

    def slider(self, label: str):
        """The slider (its thumb) of the control whose label reads exactly ``label``."""
        lab_el = self.page.locator("label").filter(
            has_text=re.compile(rf"^\s*{re.escape(label)}\s*$")).first
        row = lab_el.locator("xpath=ancestor::div[contains(@class,'mantine-Flex-root')][1]")
        return row.locator("[role=slider]").first

    def set_number(self, label: str, value: float) -> None:
        box = self.number_box(label)
        box.fill(f"{value:g}")  # fill focuses it (a click can wait long on a busy page)
        box.press("Enter")

    def close(self) -> None:
        self.page.close()


@pytest.fixture
def tab(browser, lab):
    t = Tab(browser, lab)
    yield t
    t.close()


@pytest.fixture
def open_tab(browser, open_lab):
    t = Tab(browser, open_lab)
    yield t
    t.close()


def test_the_page_loads_offline_with_the_arm_and_the_controls(tab) -> None:
    assert tab.page.locator("canvas").first.is_visible()
    text = tab.text()
    for symbol in SYMBOLS:
        assert symbol in text, f"no control labelled {symbol!r}"
    for needle in ("Pause", "Reset", "Speed", "Condition (12)", "t =", "Live plots"):
        assert needle in text
    assert wait_until(lambda: tab.session.sim.t > 1.0)
    hosts = {urlparse(u).hostname for u in tab.requests if u.startswith("http")}
    assert hosts <= {"127.0.0.1", "localhost"}, f"the page fetched from {hosts}"
    assert not [u for u in tab.requests if u.startswith("ws") and "127.0.0.1" not in u]
    tab.shot("01-loaded")


def test_a_gain_typed_in_its_number_box_reaches_the_session_and_the_plots(tab) -> None:
    s = tab.session
    assert wait_until(lambda: s.sim.t > 0.5)
    assert s.sim.scenario.get("gains.K_F") == 4e-3
    tab.set_number("K_F (force loop gain) [m/(N·s)]", 0.008)  # the lesson's control
    assert wait_until(lambda: s.sim.scenario.get("gains.K_F") == pytest.approx(8e-3)), \
        f"K_F is {s.sim.scenario.get('gains.K_F')}"
    assert float(s.sim.gains["K_F"][0]) == pytest.approx(8e-3)
    assert s.sim.state.status == "running" and s.resets == 0  # live, no reset

    # K_e (exact box): the session sees it, and the 1/K_e line the page draws moves to it
    def one_over_k_e() -> float | None:  # the newest value the page shows, in mm/N
        shown = tab.series("1/K_e")
        return shown[-1] if shown else None

    assert wait_until(lambda: one_over_k_e() == pytest.approx(1e3 / 1500, rel=1e-6))
    panel = tab.page.locator(".uplot").first  # the force plot: it moves all the time
    before = panel.screenshot()
    tab.set_number("K_e (wall stiffness) [N/m]", 3000)
    assert wait_until(lambda: s.sim.scenario.get("environment.stiffness") == 3000.0)
    assert wait_until(lambda: one_over_k_e() == pytest.approx(1e3 / 3000, rel=1e-6))
    # the log slider's box follows: log10(3000) = 3.48
    log_box = tab.number_box("K_e (wall stiffness) [N/m] (log scale)")
    assert wait_until(lambda: log_box.input_value() == "3.48"), log_box.input_value()
    time.sleep(0.5)
    assert panel.screenshot() != before, "the plots did not change on screen"
    # the force chart the page keeps: time runs forward over at most the window
    force = next(p.key for p in tab.view.plots.specs if p.key.startswith("force_"))
    t = tab.chart(force)[0]
    assert all(b > a for a, b in itertools.pairwise(t)), "the chart's time runs back"
    assert t[-1] - t[0] <= s.window + 1e-3 and abs(t[-1] - s.sim.t) < 2.0
    assert "Condition (12)" in tab.text()
    tab.shot("02-gain-changed")


def test_the_charts_on_the_page_are_the_session_s_plot_window(tab) -> None:
    """Paused, every chart the page draws holds exactly the session's plot window (the
    decimated rows of the last 10 s, float32 as on the wire; Ξ̂ scaled in the page, the
    wall's position as sent)."""
    from afe_lab.server.plots import WIRE_DTYPE, plot_arrays

    s = tab.session
    assert wait_until(lambda: s.sim.t > 11.0, 60.0)  # the window full and sliding
    s.set_playing(False)

    def page_matches() -> bool:
        frame = s.latest_frame()
        for spec in tab.view.plots.specs:
            shown = tab.chart(spec.key)
            want = plot_arrays(spec, frame, frame.wall)
            if shown is None or len(shown) != len(want) or len(shown[0]) != len(want[0]):
                return False
            for k, (got, exp) in enumerate(zip(shown, want, strict=True)):
                got = np.array([np.nan if v is None else v for v in got], dtype=float)
                series = spec.series[k - 1] if k > 0 else None
                # the wall's position goes as a number (uPlot's data had it in float32)
                wire = float if series is not None and series.column == "@wall" else WIRE_DTYPE
                exp = np.asarray(exp, dtype=wire).astype(float)
                scaled = series is not None and series.scale != 1.0
                if not np.allclose(got, exp, rtol=2.5e-7 if scaled else 0.0, atol=0.0,
                                   equal_nan=True):
                    return False
        return True

    try:
        assert wait_until(page_matches, 20.0), "the page's charts are not the session's window"
        t = tab.chart(tab.view.plots.specs[0].key)[0]
        assert 240 <= len(t) <= 260 and t[-1] - t[0] == pytest.approx(s.window, abs=0.05)
    finally:
        s.set_playing(True)


def test_a_second_tab_is_independent(browser, open_lab, open_tab) -> None:
    lab, tab = open_lab, open_tab
    other = Tab(browser, lab)
    try:
        assert other.session is not tab.session
        assert len(lab.sessions) == 2
        other.set_number("K_p [N·s/m]", 300)
        assert wait_until(lambda: other.session.sim.scenario.get("gains.K_p") == 300.0)
        time.sleep(0.3)
        assert tab.session.sim.scenario.get("gains.K_p") == 150.0
        assert tab.number_box("K_p [N·s/m]").input_value() == "150"
        other.shot("03-second-tab")
    finally:
        other.close()
    assert wait_until(lambda: len(lab.sessions) == 1, 10.0), "the closed tab's session lives on"
    assert tab.session in lab.sessions.values()


def test_a_diverging_run_stops_and_says_so(open_tab) -> None:
    tab = open_tab
    s = tab.session
    assert wait_until(lambda: s.sim.t > 0.5)
    tab.set_number("K_V [N·m·s/rad]", 2000)
    assert wait_until(lambda: s.sim.state.status == "diverged", 30.0)
    assert wait_until(lambda: "diverged at t =" in tab.text(), 10.0)
    text = tab.text()
    assert s.sim.state.cause in text
    assert "Reset" in text
    frame = s.frame()
    assert np.isfinite(frame.q).all() and np.isfinite(frame.rows).all()
    tab.shot("04-diverged")
    # offer Reset: back to a running simulation (after bringing K_V back)
    tab.set_number("K_V [N·m·s/rad]", 150)
    tab.page.get_by_role("button", name="Reset").first.click()
    assert wait_until(lambda: s.sim.state.status == "running" and s.sim.t > 0.2, 20.0)
    assert wait_until(lambda: "running" in tab.text())


def test_moving_a_lesson_slider_changes_the_simulation(tab) -> None:
    """Simulation 1's own K_F slider (log scale, [1e-3, 2e-2]): the keyboard moves its
    thumb (as a student's arrow keys do), the session's K_F follows live, the exact box
    beside it shows the value, and a locked gain is shown disabled with its value."""
    s = tab.session
    assert wait_until(lambda: s.sim.t > 0.5)
    assert s.sim.scenario.get("gains.K_F") == 4e-3
    thumb = tab.slider("K_F (force loop gain) [m/(N·s)] (log scale)")
    thumb.focus()
    thumb.press("End")  # the slider's top: log10(0.02)
    assert wait_until(lambda: s.sim.scenario.get("gains.K_F") == pytest.approx(0.02)), \
        f"K_F is {s.sim.scenario.get('gains.K_F')}"
    assert float(s.sim.gains["K_F"][0]) == pytest.approx(0.02)
    assert s.resets == 0 and s.sim.state.status == "running"  # live: the run goes on
    box = tab.number_box("K_F (force loop gain) [m/(N·s)]")
    assert wait_until(lambda: box.input_value() == "0.02"), box.input_value()
    for _ in range(10):
        thumb.press("ArrowLeft")  # ten steps of 0.01 in log10 K_F
    assert wait_until(lambda: s.sim.scenario.get("gains.K_F") == pytest.approx(
        10 ** (math.log10(0.02) - 0.1), rel=0.03)), s.sim.scenario.get("gains.K_F")
    k_p = tab.page.locator("label").filter(has_text=re.compile(r"^\s*K_p \[N·s/m\]\s*$"))
    field = k_p.first.locator("xpath=ancestor::div[contains(@class,'mantine-Flex-root')][1]")
    locked = field.locator("input").first
    assert locked.is_disabled() and locked.input_value() == "150 N·s/m"
    assert "This lesson" in tab.text() and "Controller gains" not in tab.text()
    tab.shot("06-lesson-slider")


@pytest.mark.skipif(not os.environ.get("AFE_LAB_SCREENSHOT"),
                    reason="set AFE_LAB_SCREENSHOT=1 to refresh assets/lab-screenshot.png")
def test_readme_screenshot(tab) -> None:
    s = tab.session
    assert wait_until(lambda: s.sim.t > 14.0 and s.frame().contact, 90.0)
    for _ in range(3):
        tab.dismiss_notifications()
        time.sleep(0.7)
    assert wait_until(lambda: s.frame().contact, 10.0, 0.01)
    tab.page.screenshot(path=str(ROOT / "assets" / "lab-screenshot.png"))
    tab.shot("05-readme")


def test_the_lab_through_its_front_with_two_processes(browser) -> None:
    """What afe-lab serve runs on a multi-core machine: the browser opens the one URL,
    is redirected to a lab process, and gets the arm, the controls and live plots from
    it, fetching nothing from outside."""
    from afe_lab.server.multi import MultiLab

    multi = MultiLab(port=0, processes=2).start()
    try:
        page = browser.new_page(viewport={"width": 1600, "height": 1000})
        page.set_default_timeout(90_000)
        requests: list[str] = []
        page.on("request", lambda r: requests.append(r.url))
        page.goto(multi.url)
        page.locator("canvas").first.wait_for(timeout=60_000)
        page.get_by_text("K_p [", exact=False).first.wait_for(timeout=60_000)
        assert urlparse(page.url).port in multi.ports
        assert wait_until(lambda: sum(multi.client_counts()) == 1, 30.0)
        hosts = {urlparse(u).hostname for u in requests if u.startswith(("http", "ws"))}
        assert hosts <= {"127.0.0.1", "localhost"}, f"the page fetched from {hosts}"
        page.close()
        assert wait_until(lambda: sum(multi.client_counts()) == 0, 30.0)
    finally:
        multi.stop()
