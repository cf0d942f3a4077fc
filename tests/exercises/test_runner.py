"""A student's controller on the true plant (ExternalSimulation): the built-in law written
in plain numpy reproduces the compiled sampled-mode trace; what the controller may and
may not read; every way a student's code can fail stops the run with the reason."""

from __future__ import annotations

import numpy as np
import pytest

from afe_lab import Simulation
from afe_lab.exercises import Controller, ExternalSimulation, Observer, StudentCodeError
from afe_lab.exercises.law import WithheldPiece


def _compare(scenario: str, overrides: dict, cls: type | None = None,
             observer: type | None = None) -> tuple[np.ndarray, list[str], ExternalSimulation]:
    """max |student − built-in| per column over the whole run (sampled control)."""
    ref = Simulation(scenario, {**overrides, "sim.control": "sampled",
                                **({"observers.momentum.enabled": True} if observer else {})})
    ref.run()
    ext = ExternalSimulation(scenario, overrides, controller=cls, observer=observer)
    ext.run()
    assert ext.state.status == ref.state.status == "completed", ext.state.message
    assert ext.columns == ref.columns
    a, b = ref.trace.array(), ext.trace.array()
    assert a.shape == b.shape
    return np.max(np.abs(a - b), axis=0), ref.columns, ext


def test_the_law_in_numpy_reproduces_the_built_in_sampled_trace(reference_afe):
    """Simulation 1, every column, 20 s: within 1e-6 (measured: about 1e-12)."""
    diff, columns, ext = _compare("paper-sim1", {}, reference_afe)
    worst = dict(zip(columns, diff, strict=True))
    assert max(worst.values()) < 1e-6, sorted(worst.items(), key=lambda kv: -kv[1])[:3]
    assert ext.steps == 20000 and len(ext.trace) == 20001
    assert ext.scenario.get("sim.control") == "sampled"


@pytest.mark.parametrize("scenario, overrides", [
    ("paper-singular", {"sim.duration": 8.0}),                      # joint reference, J⁻¹-free
    ("paper-sim2-friction", {"sim.duration": 5.0}),                 # friction along the wall
    ("paper-flex-noise", {"sim.duration": 4.0}),                    # motor encoders, noise
])
def test_the_numpy_law_matches_on_other_scenarios(reference_afe, scenario, overrides):
    diff, columns, _ = _compare(scenario, overrides, reference_afe)
    assert diff.max() < 1e-6, columns[int(np.argmax(diff))]


def test_a_python_observer_beside_the_built_in_controller(solutions):
    """The built-in law runs unchanged (its columns bit for bit those of the built-in
    sampled run); the observer's F̂ goes into f_<a>_hat_mob and stays close to the built-in
    momentum observer's."""
    diff, columns, ext = _compare("paper-singular", {"sim.duration": 6.0,
                                                     "observers.momentum.model": "exact"},
                                  observer=solutions["momentum-observer"])
    worst = dict(zip(columns, diff, strict=True))
    assert all(v == 0.0 for c, v in worst.items() if not c.endswith("_mob")), worst
    assert worst["f_x_hat_mob"] > 0.0  # it is the student's, not the built-in's
    mob = ext.trace
    ref = Simulation(ext.scenario).run()
    away = (np.abs(mob["q_2"]) > 0.3) & (mob.t > 2.0)
    assert np.max(np.abs(mob["f_x_hat_mob"] - ref["f_x_hat_mob"])[away]) < 0.01


def test_the_printed_sign_diverges_as_the_built_in_one_does(reference_afe):
    class Printed(reference_afe):  # type: ignore[misc, valid-type]
        def _project(self, df_hat):
            return super()._project(-df_hat)

    over = {"sim.duration": 6.0}
    ext = ExternalSimulation("paper-sim1", over, controller=Printed)
    ext.run()
    ref = Simulation("paper-sim1", {**over, "sim.control": "sampled",
                                    "controller.force_update": "printed"})
    ref.run()
    assert ext.state.status == ref.state.status == "diverged"
    assert ext.state.message == ref.state.message
    assert np.array_equal(ext.trace.t, ref.trace.t)


class _Holds(Controller):
    """τ = 0 (the SCARA is horizontal: it just drifts)."""

    def step(self, t, q, qd):
        return np.zeros(self.ctx.n)


def test_live_changes_reach_the_context_in_place(reference_afe):
    ext = ExternalSimulation("paper-sim1", {"sim.duration": 2.0}, controller=reference_afe)
    ref = Simulation("paper-sim1", {"sim.duration": 2.0, "sim.control": "sampled"})
    gains = ext.context.gains
    k_f = gains.K_F
    ext.step(500)
    ref.step(500)
    assert ext.apply({"gains.K_F": 0.01}) == ref.apply({"gains.K_F": 0.01}) == "live"
    assert ext.context.gains is gains and gains.K_F is k_f and k_f[0] == 0.01
    ext.run()
    ref.run()
    assert np.max(np.abs(ext.trace.array() - ref.trace.array())) < 1e-6
    with pytest.raises(ValueError, match="read-only"):
        gains.K_F[0] = 1.0


def test_the_context_has_no_true_plant():
    ext = ExternalSimulation("paper-sim1", {"sim.duration": 0.01}, controller=_Holds)
    ctx = ext.context
    for name in ("scenario", "plant", "environment", "simulation", "true_model", "force"):
        with pytest.raises(AttributeError, match="never the true parameters"):
            getattr(ctx, name)
    with pytest.raises(AttributeError, match="read-only"):
        ctx.dt = 0.1
    # the nominal model is the URDF's (m2 = 0.8 kg), not a plant with a payload
    heavy = ExternalSimulation("paper-sim1", {"sim.duration": 0.01, "plant.phi": {"m2": 3.0}},
                               controller=_Holds)
    q = np.array([0.3, -1.0])
    assert np.array_equal(heavy.context.model.mass_matrix(q), ctx.model.mass_matrix(q))
    assert not np.allclose(heavy.true_model.mass_matrix(q), ctx.model.mass_matrix(q))
    assert heavy.context.model.phi_nominal.tolist() == [0.8]
    assert ctx.initial.phi_hat.tolist() == [0.5] and ctx.initial.xi_hat.tolist() == [0.0]


def test_the_controller_gets_the_measurement_as_copies():
    seen = []

    class Mutates(_Holds):
        def step(self, t, q, qd):
            seen.append(q.copy())
            q += 100.0  # a student's in-place edit must not touch the plant or the next q
            qd[:] = np.nan
            return super().step(t, q, qd)

    ext = ExternalSimulation("paper-sim1", {"sim.duration": 0.01}, controller=Mutates)
    ext.run()
    assert ext.state.status == "completed"
    assert np.max(np.abs(seen[-1] - seen[0])) < 0.01


def _fails(cls: type, phrase: str, **kw) -> ExternalSimulation:
    ext = ExternalSimulation("paper-sim1", {"sim.duration": 0.2}, controller=cls, **kw)
    ext.run()
    assert ext.state.status == "error" and ext.finished
    assert phrase in ext.state.message, ext.state.message
    assert isinstance(ext.error, StudentCodeError)
    return ext


def test_an_exception_in_step_names_the_students_line():
    class Raises(_Holds):
        def step(self, t, q, qd):
            if t >= 0.1:
                raise KeyError("oops")
            return super().step(t, q, qd)

    ext = _fails(Raises, "KeyError: 'oops' (in Raises.step at t = 0.100 s)")
    assert ext.error.file == __file__ and ext.error.line > 0
    assert isinstance(ext.error.__cause__, KeyError)
    assert ext.trace.t[-1] == pytest.approx(0.099)  # the good rows are kept


@pytest.mark.parametrize("tau, phrase", [
    (np.array([np.inf, 0.0]), "non-finite torque"),
    (np.zeros(3), "has shape (3,), expected (2,)"),
    (0.0, "has shape (), expected (2,)"),
    ([1.0, "a"], "not a vector of numbers"),
    (None, "has shape ()"),
])
def test_a_bad_torque_stops_the_run(tau, phrase):
    class Bad(Controller):
        def step(self, t, q, qd):
            return tau

    _fails(Bad, phrase)


@pytest.mark.parametrize("attr, value, phrase", [
    ("f_hat", np.array([np.nan, 0.0]), "non-finite estimate: f_hat = [nan, 0.0]"),
    ("phi_hat", np.zeros(2), "Bad.phi_hat has shape (2,), expected (1,)"),
    ("xi_hat", 1.0, "Bad.xi_hat has shape (), expected (1,)"),
])
def test_a_bad_estimate_stops_the_run(attr, value, phrase):
    class Bad(_Holds):
        def step(self, t, q, qd):
            setattr(self, attr, value)
            return super().step(t, q, qd)

    _fails(Bad, phrase)


def test_a_failing_constructor_is_an_error_at_the_start():
    class Broken(_Holds):
        def setup(self):
            self.gain = self.ctx.gains.K_Q

    ext = ExternalSimulation("paper-sim1", {"sim.duration": 0.1}, controller=Broken)
    assert ext.state.status == "error" and "Broken(ctx)" in ext.state.message
    assert "Gains has no attribute 'K_Q'" in ext.state.message
    assert ext.step(10) == "error" and ext.steps == 0


def test_a_withheld_piece_of_the_law_says_so():
    class UsesIt(_Holds):
        def step(self, t, q, qd):
            self.ctx.law.afe_rate(np.zeros(2), self.f_hat)
            return super().step(t, q, qd)

    ext = _fails(UsesIt, "WithheldPiece: ctx.law.afe_rate is what exercise 'afe-update' "
                 "asks you to write", exercise="afe-update", withheld=("afe_rate",))
    assert isinstance(ext.error.__cause__, WithheldPiece)
    # outside an exercise the piece is there
    ExternalSimulation("paper-sim1", {"sim.duration": 0.01}, controller=UsesIt).run()


def test_not_a_controller_class_is_refused():
    with pytest.raises(StudentCodeError, match=r"subclass of afe_lab\.exercises\.Controller"):
        ExternalSimulation("paper-sim1", controller=dict)
    with pytest.raises(StudentCodeError, match=r"subclass of afe_lab\.exercises\.Observer"):
        ExternalSimulation("paper-sim1", observer=_Holds)
    assert issubclass(_Holds, Controller) and not issubclass(_Holds, Observer)


def test_reset_makes_a_new_instance_and_the_same_run(reference_afe):
    ext = ExternalSimulation("paper-sim1", {"sim.duration": 0.5}, controller=reference_afe)
    first_instance = ext.controller
    first = ext.run().array().copy()
    ext.reset()
    assert ext.controller is not first_instance and ext.t == 0.0
    assert np.array_equal(ext.run().array(), first)


def test_every_tenth_step_logged_as_the_built_in_does(reference_afe):
    diff, _, ext = _compare("paper-sim1", {"sim.duration": 2.0, "sim.log_every": 10},
                            reference_afe)
    assert diff.max() < 1e-6 and len(ext.trace) == 201
    assert ext.trace.meta["controller"].endswith("ReferenceAFE")
