"""The session of ``afe-lab serve --controller`` headless (no viser, no browser): the
student's class and the built-in AFE in lockstep on the same settings, the same slider
change applied to both, the file followed as it is saved (a version that does not load
or that raises in a step: its file and line, the last good version running; the
reference solution: reloaded, its F̂ on the AFE's), and the charts and the "your
controller" block the view draws from it."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from afe_lab.server.pair_session import PairFrame, PairSession, StudentSource, yours
from afe_lab.server.pair_view import pair_plot_specs, student_html
from student_files import SOLUTION, STARTER, save


def advance(session: PairSession, seconds: float, clock: list[float]) -> None:
    for _ in range(int(round(seconds / 0.02))):
        clock[0] += 0.02
        session.advance()


def make_session(path: Path, clock: list[float]) -> PairSession:
    source = StudentSource(path, period=0.25, clock=lambda: clock[0])
    return PairSession("paper-sim1", source, clock=lambda: clock[0], points=400)


def test_the_pair_session_runs_both_on_the_same_settings_and_follows_the_file(tmp_path):
    mine = tmp_path / "mine.py"
    save(mine, STARTER.read_text())
    clock = [0.0]
    s = make_session(mine, clock)
    advance(s, 1.0, clock)
    pair = s.pair
    assert pair.reference.steps == pair.student.steps > 0
    # a slider change reaches both runs
    s.request({"gains.K_F": 8e-3})
    advance(s, 0.2, clock)
    assert pair.reference.scenario.get("gains.K_F") == pytest.approx(8e-3)
    assert pair.student.scenario.get("gains.K_F") == pytest.approx(8e-3)
    advance(s, 14.0, clock)  # into contact: the starter's F̂ never moves, the AFE's does
    f = s.frame()
    assert isinstance(f, PairFrame) and f.student_version == 1 and f.error == ""
    i_ref, i_mine = f.columns["f_x_hat"], f.columns[yours("f_x_hat")]
    assert np.isfinite(f.rows[:, i_mine]).all()
    assert np.max(np.abs(f.rows[:, i_mine])) == 0.0 < np.max(np.abs(f.rows[:, i_ref]))
    assert f.student_us > 0 and f.reference_us > 0
    specs = {p.key: p for p in pair_plot_specs(s.sim, {c for c in f.columns if "@" in c})}
    labels = [x.label for x in specs["force_x"].series]
    assert {"F̂_x (AFE)", "F̂_x (yours)", "F_x real", "F_x real (yours)"} <= set(labels)
    s.take_events()

    # a broken save: the error names the file and line, version 1 keeps running
    broken = STARTER.read_text().replace("return np.zeros(self.ctx.m)  # TODO: F̂ never moves",
                                         "return np.zeros(self.ctx.m) +")
    line = broken.splitlines().index("        return np.zeros(self.ctx.m) +") + 1
    save(mine, broken)
    t_before = s.sim.t
    advance(s, 0.5, clock)
    f = s.frame()
    assert f"{mine}:{line}: SyntaxError" in f.error and f.error_is_load
    assert f.student_version == 1 and s.sim.t > t_before  # not restarted
    assert pair.student.state.status == "running"
    html_text = student_html(f, mine)
    assert f"mine.py:{line}: SyntaxError" in html_text and "version 1 keeps running" in html_text
    events = s.take_events()
    assert any(e.kind == "error" and "did not load" in e.title for e in events), events

    # the reference solution: reloaded, both restart, its F̂ follows the AFE's
    save(mine, SOLUTION.read_text())
    advance(s, 0.5, clock)
    f = s.frame()
    assert f.error == "" and f.student_version == 2 and f.latest_version == 2
    assert any("Reloaded mine.py" in e.title for e in s.take_events())
    assert s.sim.t < 0.6 and s.pair.student.steps == s.pair.reference.steps
    advance(s, 14.0, clock)
    f = s.frame()
    a, b = f.rows[:, f.columns["f_x_hat"]], f.rows[:, f.columns[yours("f_x_hat")]]
    assert np.max(np.abs(a)) > 1.0 and np.max(np.abs(a - b)) < 1e-6 * np.max(np.abs(a))


STEP = "        ctx, law = self.ctx, self.ctx.law\n"
LATE = STEP + "        if t > 0.2:\n"


@pytest.mark.parametrize(("kind", "edit", "words"), [
    ("an exception", LATE + "            gains = {}['Gamma_F']\n", "KeyError: 'Gamma_F'"),
    ("NaN", LATE + "            self.f_hat = self.f_hat * float('nan')\n", "non-finite"),
    ("the wrong shape", LATE + "            return self.f_hat[:1]\n", "shape"),
    ("an import", "import no_such_module_here\n", "ModuleNotFoundError"),
])
def test_a_broken_save_shows_its_file_and_line_and_the_last_good_one_runs(
        tmp_path, kind, edit, words):
    mine = tmp_path / "mine.py"
    save(mine, SOLUTION.read_text())
    clock = [0.0]
    s = make_session(mine, clock)
    advance(s, 0.5, clock)
    good = s.pair.cls
    text = SOLUTION.read_text()
    bad = text.replace(STEP, edit, 1) if edit.startswith(STEP) else edit + text
    assert bad != text
    save(mine, bad)
    advance(s, 1.0, clock)
    f = s.frame()
    found = re.search(rf"{re.escape(str(mine))}:(\d+): .*{re.escape(words)}", f.error)
    assert found and int(found.group(1)) > 0, (kind, f.error)
    assert s.pair.cls is good and f.student_version == 1 and f.student_status == "running"
    assert s.pair.student.steps == s.pair.reference.steps > 0  # together, on version 1
    assert f.error_is_load == (kind == "an import")
    then = "version 1 keeps running" if kind == "an import" else \
        "the last good one, runs meanwhile"
    assert then in student_html(f, mine)
    t = s.sim.t
    advance(s, 0.5, clock)
    assert s.sim.t > t and np.isfinite(s.frame().rows).any()


def test_a_controller_that_diverges_stops_both_and_a_save_starts_them_again(tmp_path):
    mine = tmp_path / "mine.py"
    text = SOLUTION.read_text()
    wrong = text.replace("rate = ctx.gains.Gamma_F * S_p", "rate = -ctx.gains.Gamma_F * S_p")
    assert wrong != text
    save(mine, wrong)  # the sign of (10) flipped: V̇ gains +S_pᵀF̃, the plant diverges
    clock = [0.0]
    s = make_session(mine, clock)
    advance(s, 1.5, clock)
    f = s.frame()
    assert f.status == "diverged" and not s.playing
    assert f.message.startswith("your controller (mine.py: MyAFE): "), f.message
    assert s.pair.reference.state.status == "running"  # stopped beside it, not diverged
    t_stop = s.sim.t
    advance(s, 0.5, clock)
    assert s.sim.t == t_stop
    assert any(e.kind == "diverged" for e in s.take_events())
    save(mine, text)
    advance(s, 1.0, clock)
    assert s.playing and s.frame().status == "running" and 0 < s.sim.t <= 1.0
