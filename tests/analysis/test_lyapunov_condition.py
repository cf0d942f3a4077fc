"""The algebra behind condition (12), checked numerically, and the gap in its proof.

1. *The proof's model* (Theorem 1's closed loop under its own assumptions: F constant,
   F̃̇ = −dF̂/dt, Ḟ = K_e ṗ_N, φ̃ = 0, Ξ̃ = 0, Ḟ_d = 0, the robot at a fixed pose): the
   time derivative of V (16) is computed from the pieces — V itself and the vector field
   of (13)–(15) with (8), (10) — by a central difference along the flow, never from the
   closed-form V̇ of the notes.  It is a quadratic form in (ė_pN, e_pN, e_FN); the bound
   of :func:`~afe_lab.analysis.condition.condition_12` must be exactly where it stops
   being negative definite: at 0.99× the bound V̇ > 0 at some state, at 1.01× it is < 0
   at every state.
2. *The gap*: along the true closed loop (the simulator), e_F = F_d − F̂ does not obey
   the proof's (14) — the wall does not appear in it at all — and dV/dt of (16) is
   positive at constructed contact states (e_p = 0, ė_pN < 0, e_F > 0, F̂ = F) for K_p
   that satisfies every form of (12), printed or re-derived.
"""

from __future__ import annotations

import numpy as np
import pytest

from afe_lab import Simulation
from afe_lab.analysis.condition import condition_12
from afe_lab.assembly import inverse_kinematics

# Simulation 1's numbers: a wall of K_e = 1500 N/m on x, position control on y.
K_E = 1500.0
XI = 1.0 / K_E
LAMBDA, K_F, GAMMA_F = 2.5, 4e-3, 5e4
POSE = np.array([0.8, 0.28])  # on the wall


def _scara_pose() -> tuple[np.ndarray, np.ndarray]:
    sim = Simulation("paper-sim1", {"sim.duration": 1e-3})
    q = inverse_kinematics(sim.true_model, POSE)
    return sim.true_model.mass_matrix(q), sim.true_model.jacobian(q)


M_POSE, J_POSE = _scara_pose()


class ProofModel:
    """(13)–(15) + (8), (10) under the proof's assumptions, at a fixed pose (M, J
    constant, C = 0 there; the skew-symmetric term vanishes anyway).

    State: e_p (2), ė_p (2), F̃ (2), e_FN (1).  ``sign`` = +1 the derived (10),
    −1 the printed one.
    """

    def __init__(self, K_p: float, K_V: float = 0.0, sign: float = 1.0) -> None:
        self.kp, self.kv, self.sign = K_p, K_V, sign
        self.M, self.J = M_POSE, J_POSE
        self.Jinv = np.linalg.inv(self.J)

    @staticmethod
    def split(x: np.ndarray) -> tuple[np.ndarray, ...]:
        return x[0:2], x[2:4], x[4:6], x[6:7]

    def sliding(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        e, ed, _, _ = self.split(x)
        s_p = LAMBDA * e + ed                 # S_p = Λ e_p + ė_p
        return s_p, self.Jinv @ s_p           # S = J⁻¹ S_p (square J, q̇_r − q̇)

    def V(self, x: np.ndarray) -> float:
        """(16) with φ̃ = 0, Ξ̃ = 0; K_eN⁻¹ = Ξ."""
        e, _, ft, ef = self.split(x)
        _, s = self.sliding(x)
        return float(0.5 * s @ self.M @ s + e @ (LAMBDA * self.kp * e)
                     + 0.5 * ft @ ft / GAMMA_F + 0.5 * XI * ef[0] ** 2)

    def f(self, x: np.ndarray) -> np.ndarray:
        """The vector field."""
        _, ed, ft, ef = self.split(x)
        s_p, s = self.sliding(x)
        # (13): M Ṡ = −K_V S + Jᵀ F̃ − Jᵀ K_p S_p
        sd = np.linalg.solve(self.M, -self.kv * s + self.J.T @ ft - self.J.T @ (self.kp * s_p))
        edd = self.J @ sd - LAMBDA * ed       # Ṡ_p = J Ṡ = Λ ė_p + ë_p
        f_hat_rate = self.sign * GAMMA_F * s_p          # (10)
        ft_rate = -f_hat_rate                 # F constant: F̃̇ = −dF̂/dt
        # (14): ė_F = −K_e ṗ_N + F̃̇_N, ṗ_N = ṗ_dN − ė_pN, ṗ_dN = K_F e_F (8), Ξ̂Ḟ_d = 0
        p_rate_n = K_F * ef[0] - ed[0]
        ef_rate = -K_E * p_rate_n + ft_rate[0]
        return np.concatenate([ed, edd, ft_rate, [ef_rate]])

    def V_dot(self, x: np.ndarray, h: float = 1e-6) -> float:
        """dV/dt along the flow: a central difference (exact for the quadratic V up to
        rounding)."""
        v = self.f(x)
        return (self.V(x + h * v) - self.V(x - h * v)) / (2 * h)


def _state(ed_n: float = 0.0, e_n: float = 0.0, e_f: float = 0.0,
           ft: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    return np.array([e_n, 0.0, ed_n, 0.0, ft[0], ft[1], e_f])


def _form(model: ProofModel) -> np.ndarray:
    """The symmetric matrix of V̇ in (ė_pN, e_pN, e_FN), recovered from V̇ alone by
    polarisation (V̇ is quadratic)."""
    units = [_state(ed_n=1.0), _state(e_n=1.0), _state(e_f=1.0)]
    q = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            q[i, j] = (model.V_dot(units[i] + units[j])
                       - model.V_dot(units[i] - units[j])) / 4.0
    return q


def _bound() -> float:
    return condition_12(K_p=1.0, Gamma_F=GAMMA_F, Lambda=LAMBDA, K_F=K_F,
                        xi_max=XI)["required"]


def test_the_force_error_cancels_with_the_derived_sign() -> None:
    """With dF̂/dt = +Γ_F S_p the estimation error F̃ drops out of V̇ (the cancellation
    of (18)); with the printed sign it stays, as 2 S_pᵀ F̃."""
    base = _state(ed_n=1e-3, e_n=2e-4, e_f=0.5)
    for kp in (150.0, 1e6):
        derived = ProofModel(kp, K_V=150.0)
        with_ft = base + _state(ft=(3.0, -2.0))
        assert derived.V_dot(with_ft) == pytest.approx(derived.V_dot(base), rel=1e-7,
                                                       abs=1e-12)
        printed = ProofModel(kp, K_V=150.0, sign=-1.0)
        s_p, _ = printed.sliding(with_ft)
        gap = printed.V_dot(with_ft) - printed.V_dot(base)
        # the leftover cross term: 2 S_pᵀF̃ (and the e_F coupling of the printed (14))
        assert abs(gap) > 0.1 * abs(2 * s_p @ np.array([3.0, -2.0]))


def test_v_dot_changes_sign_exactly_at_the_bound() -> None:
    bound = _bound()
    assert bound == pytest.approx(1.347847e5, rel=1e-6)
    below, above = ProofModel(0.99 * bound), ProofModel(1.01 * bound)
    # below the bound: a state where V̇ > 0 — the eigenvector of the largest eigenvalue
    q_below = _form(below)
    w, v = np.linalg.eigh(q_below)
    assert w[-1] > 0
    z = v[:, -1]
    x = _state(ed_n=z[0], e_n=z[1], e_f=z[2])
    assert below.V_dot(x) > 0
    # above: V̇ < 0 at that state, and the form is negative definite
    assert above.V_dot(x) < 0
    assert np.all(np.linalg.eigvalsh(_form(above)) < 0)
    # ... at random states too, with the position axis, F̃ and K_V > 0 added
    rng = np.random.default_rng(12)
    damped = ProofModel(1.01 * bound, K_V=150.0)
    for _ in range(200):
        xr = rng.standard_normal(7) * np.array([1e-3, 1e-3, 1e-2, 1e-2, 1.0, 1.0, 1.0])
        assert damped.V_dot(xr) < 0


def test_the_paper_route_and_the_printed_bound_are_only_sufficient() -> None:
    """Gains between the re-derived bound and the paper's one-α bound
    max((1 − x)², x²)/(2K_F) — and far below the printed (12) — already make V̇ < 0."""
    x = XI * GAMMA_F
    one_alpha = max((1 - x) ** 2, x ** 2) / (2 * K_F)
    bound = _bound()
    assert bound < one_alpha < 2 * bound
    between = ProofModel(0.5 * (bound + one_alpha))
    assert np.all(np.linalg.eigvalsh(_form(between)) < 0)
    printed = condition_12(K_p=1.0, Gamma_F=GAMMA_F, Lambda=LAMBDA, K_F=K_F,
                           xi_max=XI)["required_printed"]
    assert printed > 5 * bound


def test_the_form_recovered_is_the_one_the_module_docstring_states() -> None:
    kp = 2e5
    x = XI * GAMMA_F
    expected = -np.array([[kp, 0.0, -(1 - x) / 2],
                          [0.0, LAMBDA ** 2 * kp, x * LAMBDA / 2],
                          [-(1 - x) / 2, x * LAMBDA / 2, K_F]])
    np.testing.assert_allclose(_form(ProofModel(kp)), expected, rtol=1e-6, atol=1e-4)


# ---------------------------------------------------------------- the gap, measured


def _contact_simulation(K_p: float) -> Simulation:
    """Simulation 1's wall with F_d = 10 N constant, y held, nothing adapting, the model
    exact, and a 1e-7 s step (dV/dt by one step)."""
    return Simulation("paper-sim1", {
        "sim.dt": 1e-7, "sim.duration": 1e-3, "gains.K_p": K_p,
        "controller.force_estimate_sign": 0,
        "signals.force.x": {"type": "constant", "value": 10.0},
        "signals.position.y": {"type": "constant", "value": 0.28},
        "initial.phi_hat": {"m2": 0.8}, "gains.Gamma_phi": 0.0, "gains.Gamma_Xi": 0.0})


def _lyapunov_16(sim: Simulation, x: np.ndarray) -> tuple[float, dict[str, float]]:
    """V of (16) at the closed loop's state x, from the true model and the true force
    (φ̃ = 0 and Ξ̃ = 0 here: those terms are constant)."""
    lay = sim.layout
    n = lay.n
    q, qd = x[:n], x[n:2 * n]
    z = x[lay.n_plant:lay.n_plant + lay.n_ctrl]
    f_hat = z[lay.f_hat:lay.f_hat + lay.m]
    p_dn = z[lay.p_dn]
    p, J = sim.true_model.kinematics(q)
    M = sim.true_model.mass_matrix(q)
    g = sim.gains
    k_e = float(sim.scenario.get("environment.stiffness"))
    x_e = float(sim.scenario.get("environment.position"))
    F = np.array([max(k_e * (p[0] - x_e), 0.0), 0.0])
    e_f = 10.0 - f_hat[0]
    p_d = np.array([p_dn, 0.28])
    pd_dot = np.array([g["K_F"][0] * e_f, 0.0])           # (8), Ḟ_d = 0
    e_p = p_d - p
    S = np.linalg.solve(J, g["Lambda"] * e_p + pd_dot) - qd
    ft = F - f_hat
    v = (0.5 * S @ M @ S + e_p @ (g["Lambda"] * g["K_p"] * e_p)
         + 0.5 * ft @ (ft / g["Gamma_F"]) + 0.5 * e_f ** 2 / k_e)
    return float(v), {"S": S, "e_f": e_f, "s_pn": float(g["Lambda"][0] * e_p[0]
                                                         + pd_dot[0] - (J @ qd)[0])}


def _contact_state(sim: Simulation, ed_x: float, e_f: float) -> np.ndarray:
    """On the wall with F = 10 − e_F (so F̂ = F and e_F = F_d − F̂), e_p = 0 and
    ė_px = ed_x, ė_py = 0."""
    k_e = float(sim.scenario.get("environment.stiffness"))
    pen = (10.0 - e_f) / k_e
    q = inverse_kinematics(sim.true_model, np.array([0.8 + pen, 0.28]))
    p, J = sim.true_model.kinematics(q)
    kf = sim.gains["K_F"][0]
    qd = np.linalg.solve(J, np.array([kf * e_f - ed_x, 0.0]))  # ė_p = ṗ_d − J q̇
    lay = sim.layout
    x = sim.x.copy()
    x[:lay.n], x[lay.n:2 * lay.n] = q, qd
    i = lay.n_plant
    x[i + lay.f_hat:i + lay.f_hat + lay.m] = [k_e * pen, 0.0]   # F̂ = F
    x[i + lay.xi_hat] = 1.0 / k_e                                # Ξ̂ = Ξ
    x[i + lay.p_dn] = p[0]                                       # e_pN = 0
    return x


def _measured_v_dot(sim: Simulation, x: np.ndarray) -> tuple[float, dict[str, float]]:
    sim.reset()
    sim.x[:] = x
    v0, info = _lyapunov_16(sim, sim.x.copy())
    sim.step(1)
    v1, _ = _lyapunov_16(sim, sim.x.copy())
    return (v1 - v0) / sim.dt, info


@pytest.mark.parametrize("K_p", [150.0, 5e6])
def test_v_of_16_increases_along_the_true_loop_whatever_k_p(K_p: float) -> None:
    sim = _contact_simulation(K_p)
    cond = condition_12(K_p=K_p, Gamma_F=GAMMA_F, Lambda=LAMBDA, K_F=K_F, xi_max=XI)
    if K_p > 1e6:
        assert cond["satisfied"] and cond["satisfied_printed"]  # every form holds
    eps = 1e-6
    v_dot, info = _measured_v_dot(sim, _contact_state(sim, ed_x=-eps, e_f=1.0))
    # exactly: V̇ = −SᵀK_VS − K_p ė² − Λ²K_p e² − ΞΓ_F e_F S_pN at F̃ = 0 (K_F e_F² cancels)
    S = info["S"]
    exact = -(S @ (sim.gains["K_V"] * S)) - K_p * eps ** 2 - XI * GAMMA_F * 1.0 * (-eps)
    assert exact > 0
    assert v_dot > 0
    if K_p < 1e3:
        assert v_dot == pytest.approx(exact, rel=0.01)
        assert v_dot == pytest.approx(XI * GAMMA_F * eps, rel=0.01)  # +3.33e-5
    else:  # a forward step over the fast K_p mode: within 30 %
        assert v_dot == pytest.approx(exact, rel=0.3)
    # the proof's V̇ at the same state is negative, dominated by −K_F e_F²
    proof = -(S @ (sim.gains["K_V"] * S)) - K_p * eps ** 2 - K_F * 1.0 + (1 - XI * GAMMA_F) \
        * (-eps) * 1.0
    assert proof < -3e-3


def test_the_sign_of_the_rate_follows_the_exact_formula() -> None:
    sim = _contact_simulation(150.0)
    up, _ = _measured_v_dot(sim, _contact_state(sim, ed_x=+1e-6, e_f=1.0))
    assert up == pytest.approx(-XI * GAMMA_F * 1e-6, rel=0.01)  # −3.33e-5
    still, _ = _measured_v_dot(sim, _contact_state(sim, ed_x=0.0, e_f=1.0))
    assert abs(still) < 1e-9  # the proof's model says −K_F e_F² = −4e-3
