"""The shipped lessons (lessons/<nn>-<name>/): text, runs, checks and presets.

* every lesson loads (scenario, [lesson] table, text rendered to HTML with MathML), its
  controls, plots and tasks refer to things that exist;
* every lesson runs headless to completion and passes its own checks;
* every preset task shows the outcome it promises, and every check fails in at least one
  preset — so each check is shown to detect what it claims;
* loading a lesson does not depend on what was imported before (the registries are
  explicit tables).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from afe_lab.course.catalog import expected_outcome, task_status
from afe_lab.course.markdown import split_math
from lesson_runs import NAMES, PAPER, PRESETS, failed, lesson, main_run, preset_run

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
    assert les.html.count("<math") == len(split_math(les.text)[1])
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


def test_catalog_needs_no_prior_import() -> None:
    """A fresh interpreter that imports only the catalog loads a lesson naming extra
    metrics and a report figure (nothing is registered as a side effect of an import)."""
    code = ("from afe_lab.course.catalog import load_lesson; "
            "les = load_lesson('paper-afe-bandwidth', render=False); "
            "print(les.figures, les.scenario.get('metrics.extra')); "
            "import afe_lab; print(afe_lab.__file__)")
    app = Path(__file__).resolve().parents[2] / "app"  # this checkout's package
    env = {**os.environ, "PYTHONPATH": str(app)}
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300, check=False, env=env)
    assert proc.returncode == 0, proc.stderr
    assert str(app) in proc.stdout
    assert "afe_bode" in proc.stdout and "afe_bandwidth" in proc.stdout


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


@pytest.mark.parametrize("name", NAMES)
def test_every_check_fails_in_some_preset(name: str) -> None:
    """Each check is shown to fail on a run that misses what it checks."""
    les = lesson(name)
    shown = set()
    for task in les.presets:
        shown |= failed(preset_run(name, task.name))
    missing = {c["name"] for c in les.checks} - shown
    assert not missing, f"no preset of {name} makes these checks fail: {sorted(missing)}"


# ------------------------------------------------------------ the paper's numbers


def test_singular_trajectory_dob_against_afe() -> None:
    _, trace, _ = main_run("paper-singular")
    d = trace.as_dict()
    t = d["t"]
    afe = np.maximum(abs(d["f_x_hat"] - d["f_x"]), abs(d["f_y_hat"] - d["f_y"]))
    dob = np.maximum(abs(d["f_x_hat_dob"] - d["f_x"]), abs(d["f_y_hat_dob"] - d["f_y"]))
    for crossing in (math.pi, 3 * math.pi, 5 * math.pi):
        near = abs(t - crossing) < 0.5
        assert dob[near].max() > 20 * afe[near].max()
