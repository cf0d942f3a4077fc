"""The lessons (lessons/<nn>-<name>/): format, text, runs, checks and presets.

* every lesson loads (scenario, [lesson] table, text rendered to HTML with MathML), its
  controls, plots and tasks refer to things that exist;
* every lesson runs headless to completion and passes its own checks;
* every preset task shows the outcome it promises, and every check fails in at least one
  preset — so each check is shown to detect what it claims;
* malformed lessons are refused with a ConfigError naming the file and the key;
* the bandwidth measurement and the linearised prediction (afe_lab.bandwidth) are right on
  systems with known answers and agree with the simulator;
* `afe-lab lessons --json` and `afe-lab run LESSON` work.
"""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from functools import cache
from pathlib import Path

import numpy as np
import pytest

import afe_lab
from afe_lab import cli
from afe_lab.analysis import linear, measure
from afe_lab.analysis.summary import summarize
from afe_lab.course.catalog import (
    expected_outcome,
    lesson_names,
    load_lesson,
    task_status,
)
from afe_lab.course.figures import report_figures
from afe_lab.course.markdown import _split_math, render_markdown
from afe_lab.errors import ConfigError
from afe_lab.trace import Trace

NAMES = lesson_names()
PAPER = ("paper-sim1", "paper-sim2-friction", "paper-sim3-stiff", "paper-flex-noise",
         "paper-afe-bandwidth", "paper-force-bandwidth", "paper-singular")
PRESETS = [(les, t.name) for les in NAMES for t in load_lesson(les, render=False).presets]


@cache
def lesson(name: str):
    return load_lesson(name)


@cache
def main_run(name: str):
    sim = afe_lab.Simulation(lesson(name).scenario)
    trace = sim.run()
    return sim, trace, summarize(sim, trace)


@cache
def preset_run(name: str, preset: str):
    sim = afe_lab.Simulation(lesson(name).preset_scenario(preset))
    trace = sim.run()
    return summarize(sim, trace)


def failed(summary: dict) -> set[str]:
    return {c["name"] for c in summary["checks"] if not c["passed"]}


# ------------------------------------------------------------------ listing


def test_at_least_ten_lessons_including_the_papers() -> None:
    assert len(NAMES) >= 10
    for name in PAPER:
        assert name in NAMES


# ------------------------------------------------------------------ loading


@pytest.mark.parametrize("name", NAMES)
def test_lesson_loads_with_text(name: str) -> None:
    les = lesson(name)
    assert les.summary and les.title and les.text.strip()
    assert "<h1>" in les.html or "<p>" in les.html
    # every $…$ became MathML: no placeholder and no raw LaTeX command left
    assert "MATHXPLACEHOLDER" not in les.html
    assert les.html.count("<math") == len(_split_math(les.text)[1])
    json.dumps(les.to_dict())  # the lab gets it as JSON
    for c in les.controls:
        assert c.locked or c.kind != "number" or (c.min is not None and c.max is not None)
    names = {c["name"] for c in les.checks}
    for t in les.tasks:
        assert set(t.checks) | set(t.fails) | set(t.passes) <= names


@pytest.mark.parametrize("name", NAMES)
def test_plots_name_trace_columns(name: str) -> None:
    from afe_lab.config.expressions import evaluate_expression

    _, trace, _ = main_run(name)
    data = trace.as_dict()
    for plot in lesson(name).plots:
        for col in plot.columns:
            assert evaluate_expression(col, data).shape == data["t"].shape, (plot.title, col)


# --------------------------------------------------------------------- runs


@pytest.mark.parametrize("name", NAMES)
def test_lesson_runs_and_passes_its_checks(name: str) -> None:
    _, _, summary = main_run(name)
    assert summary["status"] == "completed", summary["message"]
    assert summary["checks"], "a lesson needs machine checks"
    bad = [(c["name"], c["value"], c["limit"]) for c in summary["checks"] if not c["passed"]]
    assert not bad
    status = task_status(lesson(name), summary)
    for task, st in zip(lesson(name).tasks, status, strict=True):
        if task.kind == "check":
            assert st["met"] is True, task.title
        elif task.kind == "preset":
            assert st["met"] is None


@pytest.mark.parametrize(("name", "preset"), PRESETS, ids=[f"{a}:{b}" for a, b in PRESETS])
def test_preset_shows_its_outcome(name: str, preset: str) -> None:
    task = lesson(name).task(preset)
    summary = preset_run(name, preset)
    outcome = {c["name"]: (c["passed"], c["value"]) for c in summary["checks"]}
    assert expected_outcome(task, summary), (summary["status"], outcome)
    assert task_status(lesson(name), summary, preset=preset)[
        lesson(name).tasks.index(task)]["met"] is True


#: Lessons whose checks are shown to fail by their own test file instead of by presets.
CHECKS_TESTED_ELSEWHERE = {
    "paper-phantom": "tests/test_phantom_lesson.py (its 'x tracked' check fails there with a "
                     "slow velocity filter, which is no preset of the lesson)",
}


@pytest.mark.parametrize("name", NAMES)
def test_every_check_fails_in_some_preset(name: str) -> None:
    """Each check is shown to fail on a run that misses what it checks."""
    if name in CHECKS_TESTED_ELSEWHERE:
        pytest.skip(f"covered by {CHECKS_TESTED_ELSEWHERE[name]}")
    les = lesson(name)
    shown = set()
    for task in les.presets:
        shown |= failed(preset_run(name, task.name))
    missing = {c["name"] for c in les.checks} - shown
    assert not missing, f"no preset of {name} makes these checks fail: {sorted(missing)}"


def test_checks_fail_on_a_perturbed_trace() -> None:
    """The same checks, evaluated on the nominal trace with the estimate spoiled."""
    from afe_lab.analysis.checks import evaluate_checks
    from afe_lab.analysis.metrics import compute_metrics

    sim, trace, _ = main_run("paper-sim1")
    data = trace.as_dict()
    spoiled = Trace(trace.columns, len(trace))
    bad = data.copy()
    bad["f_x_hat"] = data["f_x_hat"] + 0.5 * np.sin(7.0 * data["t"])
    spoiled.extend(np.column_stack([bad[c] for c in trace.columns]))
    metrics = compute_metrics(spoiled, 5.0, [], sim.scenario)
    result = {c["name"]: c["passed"] for c in evaluate_checks(sim.scenario.checks, spoiled,
                                                              metrics)}
    assert result["force estimate"] is False
    assert result["force tracking"] is True  # only the estimate was spoiled


# ------------------------------------------------------------ the paper's numbers


def test_afe_bandwidth_near_the_papers_209() -> None:
    m = main_run("paper-afe-bandwidth")[2]["metrics"]
    assert abs(m["afe_bandwidth_rad_s"] - 209.0) / 209.0 < 0.05
    assert m["afe_bandwidth_prediction_error"] < 0.01
    assert abs(m["afe_dc_gain"] - 1.0) < 1e-3


def test_force_loop_bandwidths_follow_ke_kf() -> None:
    m = main_run("paper-force-bandwidth")[2]["metrics"]
    assert abs(m["force_loop_bandwidth_rad_s"] - 6.32) / 6.32 < 0.05
    m7 = preset_run("paper-force-bandwidth", "paper-7000")["metrics"]
    assert 0.85 < m7["force_loop_bandwidth_rad_s"] / 33.11 < 1.0
    assert m7["force_loop_bandwidth_prediction_error"] < 0.01


def test_singular_trajectory_dob_against_afe() -> None:
    _, trace, _ = main_run("paper-singular")
    d = trace.as_dict()
    t = d["t"]
    afe = np.maximum(abs(d["f_x_hat"] - d["f_x"]), abs(d["f_y_hat"] - d["f_y"]))
    dob = np.maximum(abs(d["f_x_hat_dob"] - d["f_x"]), abs(d["f_y_hat_dob"] - d["f_y"]))
    for crossing in (math.pi, 3 * math.pi, 5 * math.pi):
        near = abs(t - crossing) < 0.5
        assert dob[near].max() > 20 * afe[near].max()


# ------------------------------------------------------------------- bandwidth


def _second_order_trace(wn: float, zeta: float, dt: float = 1e-3, t0: float = 0.2,
                        duration: float = 3.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.arange(0.0, duration + dt / 2, dt)
    u = (t >= t0).astype(float)
    y = measure.second_order_step(t - t0, np.array([wn]), np.array([zeta]))[0]
    return t, u, y


@pytest.mark.parametrize(("wn", "zeta"), [(20.0, 0.3), (50.0, 0.707), (10.0, 2.0)])
def test_bandwidth_of_a_known_second_order_system(wn: float, zeta: float) -> None:
    t, u, y = _second_order_trace(wn, zeta)
    k = t >= 0.199
    bw, dc = measure.measured_bandwidth(t[k], u[k], y[k], 0.199)
    exact = measure.second_order_bandwidth(wn, zeta)
    assert abs(bw - exact) / exact < 0.01
    assert abs(dc - 1.0) < 1e-3
    fit = measure.fit_second_order(t, u, y + 0.01 * np.random.default_rng(0).standard_normal(
        t.size))
    assert abs(fit["wn"] - wn) / wn < 0.03 and abs(fit["zeta"] - zeta) / zeta < 0.05


def test_bandwidth_of_a_first_order_system() -> None:
    t = np.arange(0.0, 5.0, 1e-3)
    u = (t >= 1.0).astype(float)
    y = np.where(t >= 1.0, 1.0 - np.exp(-6.0 * (t - 1.0)), 0.0)
    bw, _ = measure.measured_bandwidth(t[t >= 0.999], u[t >= 0.999], y[t >= 0.999], 0.999)
    assert abs(bw - 6.0) / 6.0 < 0.01


def test_linear_model_reduces_to_the_corrected_32_33() -> None:
    sim, _, _ = main_run("paper-afe-bandwidth")
    model = linear.linear_model(sim.scenario, sim.q0, kind="afe")
    true = afe_lab.RobotModel(sim.definition, phi={"m2": 0.8})
    M, J = true.mass_matrix(sim.q0), true.jacobian(sim.q0)
    alpha, beta = linear.afe_alpha_beta(M, J, np.full(2, 150.0), np.full(2, 150.0),
                                           np.full(2, 5e4))
    w = np.logspace(0, 3.5, 40)
    reduced = np.array([np.linalg.solve(-x * x * np.eye(2) + 1j * x * beta + alpha, alpha)[0, 0]
                        for x in w])
    assert np.allclose(model.frequency_response(w, "f_x", "f_x_hat"), reduced, atol=1e-9)
    # the printed α (without Γ_F) would be three orders of magnitude slower
    assert np.sqrt(np.linalg.eigvals(alpha / 5e4)).real.max() < 2.0


def test_linear_model_step_matches_the_simulation() -> None:
    sim, trace, _ = main_run("paper-afe-bandwidth")
    d = trace.as_dict()
    k = d["t"] >= 0.5
    model = linear.linear_model(sim.scenario, sim.q0, kind="afe")
    predicted = model.step_response(d["t"][k] - 0.5, "f_x", "f_x_hat")
    assert np.max(np.abs(predicted - d["f_x_hat"][k])) < 0.03  # a 1 N step, logged at 1 kHz


def test_flexible_joint_signs() -> None:
    m = np.array([[2.8, 0.26], [0.26, 0.8]])
    k, b = np.full(2, 1e4), np.full(2, 10.0)
    assert linear.flexible_joint_eigenvalues(m, k, b, np.ones(2), printed=True).real.max() > 50
    assert linear.flexible_joint_eigenvalues(m, k, b, np.ones(2), printed=False).real.max() < 0
    # one joint, link inertia 1, motor inertia 1: physical mode √(K(1/M + 1/I_m)) = √(2K)
    ev = linear.flexible_joint_eigenvalues(np.eye(1), np.array([100.0]), np.zeros(1),
                                              np.ones(1), printed=False)
    assert np.allclose(np.sort(ev.imag), [-math.sqrt(200.0), math.sqrt(200.0)])


# --------------------------------------------------------------------- markdown


def test_markdown_with_math() -> None:
    html = render_markdown("# T\n\nInline $\\dot{\\hat F} = \\Gamma_F S_p$ and\n\n"
                           "$$\\alpha = \\Gamma_F J M^{-1} J^\\top$$\n\n"
                           "costs $5 and $6, `$x$` stays, \\$ too.\n\n| a | $b_1$ |\n|---|---|\n"
                           "| 1 | 2 |\n")
    assert html.count("<math") == 3 and 'display="block"' in html
    assert "<table>" in html and "<code>$x$</code>" in html and "costs $5 and $6" in html
    with pytest.raises(ValueError, match=r"\\foo"):
        render_markdown("bad $\\foo x$")
    with pytest.raises(ValueError, match="not closed"):
        render_markdown("$$ a + b")


# ------------------------------------------------------------------- malformed

GOOD_TOML = """
title = "t"
[sim]
duration = 0.1
[lesson]
summary = "s"
[[lesson.controls]]
key = "gains.K_F"
min = 1e-4
max = 1e-2
[[lesson.tasks]]
title = "run"
checks = ["completes"]
[[lesson.tasks]]
title = "printed"
set = { "controller.force_update" = "printed" }
expect = "fail"
[[checks]]
name = "completes"
expr = "t"
reduce = "final"
min = 0.0999
"""


def _write(folder: Path, toml: str, md: str | None = "# text\n\n$x$\n") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "lesson.toml").write_text(toml, encoding="utf-8")
    if md is not None:
        (folder / "lesson.md").write_text(md, encoding="utf-8")
    return folder / "lesson.toml"


def test_a_good_lesson_file_loads(tmp_path: Path) -> None:
    les = load_lesson(_write(tmp_path / "99-good", GOOD_TOML))
    assert les.name == "good" and les.presets[0].expect == "fail"
    assert les.controls[0].value == 4e-3


@pytest.mark.parametrize(("edit", "key"), [
    (lambda s: s.replace('summary = "s"', 'sumary = "s"'), "lesson.sumary"),
    (lambda s: s.replace('summary = "s"', 'summary = 3'), "lesson.summary"),
    (lambda s: s.replace('summary = "s"', 'summary = "s"\nsettings = "some"'),
     "lesson.settings"),
    (lambda s: s.replace('summary = "s"', 'summary = "s"\nfigures = ["nope"]'),
     "lesson.figures"),
    (lambda s: s.replace('key = "gains.K_F"', 'key = "gains.K_X"'), "lesson.controls[0].key"),
    (lambda s: s.replace("min = 1e-4\nmax = 1e-2\n", ""), "lesson.controls[0]"),
    (lambda s: s.replace("max = 1e-2", "max = 1e-3"), "lesson.controls[0]"),
    (lambda s: s.replace('checks = ["completes"]', 'checks = ["complete"]'),
     "lesson.tasks[0].checks"),
    (lambda s: s.replace('"controller.force_update" = "printed"',
                         '"controller.force_update" = "backwards"'),
     "lesson.tasks[1].set.controller.force_update"),
    (lambda s: s.replace('expect = "fail"', 'expect = "maybe"'), "lesson.tasks[1].expect"),
    (lambda s: s.replace('title = "run"', 'title = "run"\nstatus = "diverged"'),
     "lesson.tasks[0].status"),
    (lambda s: s + '[[lesson.plots]]\ntitle = "p"\ncolumns = ["f_x +"]\n',
     "lesson.plots[0].columns"),
    (lambda s: s.replace("[lesson]", "[metrics]\nextra = [\"nope\"]\n[lesson]"),
     "metrics.extra"),
    (lambda s: s.replace("[lesson]", "[gains]\nK_X = 1.0\n[lesson]"), "gains.K_X"),
    (lambda s: s.replace('reduce = "final"', 'reduce = "median"'), "checks[0].reduce"),
    (lambda s: s.replace('min = 0.0999', ''), "checks[0]"),
    (lambda s: s.replace('expr = "t"', 'expr = "import(t)"'), "checks[0].expr"),
    (lambda s: s.replace("[sim]", "[sim\n"), "toml"),
])
def test_malformed_lesson_is_refused(tmp_path: Path, edit, key: str) -> None:
    path = _write(tmp_path / "99-bad", edit(GOOD_TOML))
    with pytest.raises(ConfigError) as err:
        load_lesson(path)
    assert err.value.key == key, str(err.value)
    assert err.value.file and Path(err.value.file).resolve() == path.resolve()


def test_lesson_without_its_text_or_with_bad_latex(tmp_path: Path) -> None:
    path = _write(tmp_path / "99-a", GOOD_TOML, md=None)
    with pytest.raises(ConfigError, match=r"lesson\.text"):
        load_lesson(path)
    path = _write(tmp_path / "99-b", GOOD_TOML, md="An $\\undefinedcommand$.")
    with pytest.raises(ConfigError) as err:
        load_lesson(path)
    assert err.value.key == "text" and err.value.file.endswith("lesson.md")
    assert "undefinedcommand" in err.value.problem


def test_afe_lab_lessons_names_the_bad_file(tmp_path: Path, monkeypatch,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    import afe_lab.course.catalog as lessons_module

    path = _write(tmp_path / "99-bad", GOOD_TOML.replace('summary = "s"', 'sumary = "s"'))
    monkeypatch.setattr(lessons_module, "available_scenarios", lambda: {"bad": path})
    assert cli.main(["lessons"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and str(path) in err and "lesson.sumary" in err
    assert "\n" not in err


# ----------------------------------------------------------------- outputs


def test_report_figures_and_run_command(tmp_path: Path) -> None:
    from afe_lab.report.run_report import write_report

    sim, trace, summary = main_run("paper-afe-bandwidth")
    figs = report_figures(sim.scenario, trace)
    assert len(figs) == 2  # the lesson's plots, the Bode plot
    out = tmp_path / "report.html"
    write_report(out, trace, summary, title="t", figures=figs)
    assert "Bode plot" in out.read_text(encoding="utf-8")
    rc = cli.main(["run", "paper-afe-bandwidth", "--out", str(tmp_path / "run"), "--quiet",
                   "--no-report"])
    data = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert rc == 0 and data["metrics"]["afe_bandwidth_rad_s"] > 100
    assert all(c["passed"] for c in data["checks"])


def test_run_lesson_with_extra_metrics_from_the_shell(tmp_path: Path) -> None:
    """`afe-lab run` in a fresh process knows the lesson metrics (the registry is explicit:
    nothing depends on which module happened to be imported)."""
    exe = shutil.which("afe-lab")
    cmd = [exe] if exe else [sys.executable, "-m", "afe_lab.cli"]
    proc = subprocess.run([*cmd, "run", "paper-force-bandwidth", "--out", str(tmp_path),
                           "--quiet", "--no-report"], capture_output=True, text=True,
                          timeout=600, check=False)
    assert proc.returncode == 0, proc.stderr
    data = json.loads((tmp_path / "summary.json").read_text())
    assert data["metrics"]["force_loop_bandwidth_rad_s"] > 5
