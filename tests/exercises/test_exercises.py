"""The shipped exercises: each loads (text in MathML, starter, notebook), each reference
solution passes its exercise and every held-out case, each starter runs but fails, and
answers that are wrong — or right only on the case the starter shows — fail."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from submissions import SOLUTION_FILES

from afe_lab.errors import ConfigError
from afe_lab.exercises import Controller, Observer, grade, load_class, load_exercise
from afe_lab.exercises.exercise import available_exercises, list_exercises
from afe_lab.exercises.grading import run_case
from afe_lab.exercises.lyapunov import afe_terms, describe_terms

NAMES = list(available_exercises())


def test_four_exercises_each_with_a_reference_solution():
    assert NAMES == ["afe-update", "force-loop", "adaptive-position", "momentum-observer"]
    assert set(SOLUTION_FILES) == set(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_an_exercise_loads_with_its_text_starter_and_notebook(name):
    ex = load_exercise(name)
    assert "<math" in ex.html and ex.title in ex._repr_html_()
    assert ex.notebook is not None and ex.notebook.is_file()
    cls = load_class(ex.starter)
    assert issubclass(cls, Observer if ex.kind == "observer" else Controller)
    assert "TODO" in ex.starter.read_text()
    assert len(ex.cases) >= 3  # held-out cases
    scenario = ex.scenario()
    assert scenario.get("sim.control") == "sampled"
    assert [c["name"] for c in scenario.checks] == [c["name"] for c in ex.checks]
    for case in ex.cases:  # a held-out case changes the run
        assert ex.scenario(case).data != scenario.data


def test_the_lessons_do_not_see_the_exercises():
    from afe_lab.course.catalog import lesson_names

    assert not set(lesson_names()) & set(NAMES) and "exercises" not in lesson_names()


@pytest.mark.parametrize("name", NAMES)
def test_the_reference_solution_passes_every_case(name, solutions):
    result = grade(name, solutions[name])
    assert result.status == "passed", result.table()
    assert [c.name for c in result.cases] == ["main", *[c.name for c in
                                                         load_exercise(name).cases]]


@pytest.mark.parametrize("name", NAMES)
def test_the_starter_runs_but_fails(name):
    ex = load_exercise(name, render=False)
    _, trace, case = run_case(ex, load_class(ex.starter), ex.main)
    assert case.status in ("completed", "diverged"), case.message  # it runs
    assert not case.passed
    assert len(trace) > 1000


def _variant(base: type, method: str, change) -> type:
    """A subclass whose ``method`` returns ``change(self, *its result)``."""
    inner = getattr(base, method)

    def patched(self, *args):
        return change(self, inner(self, *args))
    return type(f"Wrong{base.__name__}", (base,), {method: patched})


@pytest.mark.parametrize("name, method, change, fails_in", [
    # the printed sign of (10)
    ("afe-update", "force_estimate_rate", lambda s, r: -r, "main"),
    # Γ_F written into the code: right on the run the starter shows only
    ("afe-update", "force_estimate_rate",
     lambda s, r: r / s.ctx.gains.Gamma_F * 5e4, "fast-estimator"),
    # (8) without the feed-forward Ξ̂ Ḟ_d
    ("force-loop", "force_loop",
     lambda s, r: (*r[:4], s.ctx.gains.K_F * r[3]), "main"),
    # p̈_dN left out of q̈_r
    ("force-loop", "compliance_update", lambda s, r: (r[0], 0 * r[1]), "main"),
    # K_F written into the code
    ("force-loop", "force_loop",
     lambda s, r: (*r[:4], s.xi_hat * r[1] + 4e-3 * r[3]), "faster-loop"),
    # the sign of (9)
    ("adaptive-position", "adaptive_torque", lambda s, r: (r[0], -r[1]), "main"),
    # Γ_φ written into the code
    ("adaptive-position", "adaptive_torque",
     lambda s, r: (r[0], r[1] / s.ctx.gains.Gamma_phi * 1000.0), "other-gains"),
])
def test_a_wrong_answer_fails(name, method, change, fails_in, solutions):
    """It fails in ``fails_in``; one right only on the run the starter shows passes there."""
    ex = load_exercise(name, render=False)
    wrong = _variant(solutions[name], method, change)
    _, _, case = run_case(ex, wrong, ex.case(fails_in))
    assert not case.passed, case
    if fails_in != "main":
        _, _, main = run_case(ex, wrong, ex.main)
        assert main.passed, main


def test_a_momentum_observer_with_c_instead_of_c_transpose_fails(solutions):
    class CNotCT(solutions["momentum-observer"]):
        def step(self, t, q, qd, tau):
            model = self.ctx.model
            r = self.ctx.gains.K_O * (model.mass_matrix(q) @ qd - self.integral)
            known = tau + model.coriolis_matrix(q, qd) @ qd - model.gravity_torque(q)
            self.integral = self.integral + self.ctx.dt * (known + r)
            self.f_hat = -np.linalg.solve(model.jacobian(q).T, r)

    ex = load_exercise("momentum-observer", render=False)
    _, _, case = run_case(ex, CNotCT, ex.main)
    assert not case.passed
    assert [c["name"] for c in case.checks if not c["passed"]] == ["the momentum observer"]


def test_the_lyapunov_terms_cancel_only_with_the_derived_sign(solutions):
    ex = load_exercise("afe-update", render=False)
    short = {"sim.duration": 3.0}
    import afe_lab

    right = afe_lab.run(ex.scenario().with_overrides(short), controller=solutions["afe-update"])
    terms = afe_terms(right, right.controller.record, right.controller.ctx.gains.Gamma_F)
    contact = terms["contact"] > 0.5
    assert contact.sum() > 1000
    # zero but where the projection F̂_N ≥ 0 holds the rate (the first touch)
    cancel = np.abs(terms["sum"][contact]) < 1e-9 * np.max(np.abs(terms["plant"]))
    assert cancel.mean() > 0.99
    assert "they cancel" in describe_terms(terms)
    starter = afe_lab.run(ex.scenario().with_overrides(short), controller=load_class(ex.starter))
    terms = afe_terms(starter, starter.controller.record,
                      starter.controller.ctx.gains.Gamma_F)
    c = terms["contact"] > 0.5
    # F̂ frozen at 0: the wall pushes the tool off its reference along F (S_pᵀF̃ > 0)
    assert np.mean(terms["plant"][c]) > 0 and np.all(terms["estimator"] == 0.0)
    assert "do NOT cancel" in describe_terms(terms)


def test_a_bad_exercise_file_names_the_file_and_key(tmp_path):
    folder = tmp_path / "07-broken"
    shutil.copytree(available_exercises()["afe-update"], folder)
    toml = folder / "exercise.toml"
    text = toml.read_text()
    for bad, key in [
        (text.replace('withheld = ["afe_rate"]', 'withheld = ["afe_rates"]'), "withheld"),
        (text.replace('name = "stiff-wall"', 'name = "main"'), "cases[0].name"),
        (text.replace('"environment.stiffness" = 4000.0', '"environment.stiffnes" = 4000.0'),
         "environment.stiffnes"),
        (text + '\n[[cases]]\nname = "x"\nchecks = ["nope"]\n', "no check named 'nope'"),
        (text.replace('kind = "controller"', 'kind = "estimator"'), "exercise.kind"),
    ]:
        toml.write_text(bad)
        with pytest.raises(ConfigError, match=r"exercise\.toml") as err:
            load_exercise(folder)
        assert key in str(err.value)
    toml.write_text(text)
    assert load_exercise(folder).name == "broken"


def test_listing_every_exercise():
    assert [e.name for e in list_exercises()] == NAMES
    with pytest.raises(ConfigError, match="unknown exercise 'nope'"):
        load_exercise("nope")


def test_an_instructors_private_cases(tmp_path, solutions):
    from afe_lab.exercises.exercise import load_cases_file

    ex = load_exercise("afe-update", render=False)
    private = tmp_path / "private.toml"
    private.write_text('[[cases]]\nname = "very-stiff"\ntitle = "K_e = 8000 N/m"\n'
                       'set = { "environment.stiffness" = 8000.0, "sim.duration" = 20.0 }\n'
                       'checks = ["eq. (10)", "completes"]\n')
    more = ex.with_cases(load_cases_file(private, ex))
    assert [c.name for c in more.all_cases][-1] == "very-stiff" and len(ex.cases) == 5
    _, _, case = run_case(more, solutions["afe-update"], more.case("very-stiff"))
    assert case.passed and [c["name"] for c in case.checks] == ["eq. (10)", "completes"]
    private.write_text('[[cases]]\nname = "stiff-wall"\n')
    with pytest.raises(ConfigError, match="already a case"):
        ex.with_cases(load_cases_file(private, ex))
    private.write_text('[[cases]]\nname = "x"\nset = { "environment.stifness" = 1.0 }\n')
    with pytest.raises(ConfigError, match=r"cases\.x: .*stifness"):
        ex.with_cases(load_cases_file(private, ex))
