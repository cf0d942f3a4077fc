"""The two classes a student subclasses: :class:`Controller` (in place of the built-in
AFE controller) and :class:`Observer` (a force observer beside it).

A controller is a discrete-time law called at the control rate 1/dt (1 kHz in the
paper's scenarios) with the time and the *measured* joint angles and velocities; the
torque it returns is held over the next dt (zero-order hold).  Between two calls it
keeps its own state.  Four attributes are its *reported estimates*, read by the runner
just before each call — so they are the state the call starts from, the one τ is
computed with — and logged in the trace exactly where the built-in controller's go:

=========== ============ ==================================== =================
attribute   shape        what                                 trace columns
=========== ============ ==================================== =================
``f_hat``   (m,)         F̂ per task axis [N] (0 where not      ``f_<a>_hat``
                         estimated)
``xi_hat``  (n_force,)   Ξ̂_N per force axis [m/N]              ``xi_<a>_hat``
``phi_hat`` (n_phi,)     φ̂ per adapted parameter               ``phi_<k>_hat``
``p_dN``    (n_force,)   p_d on the force axes [m] (the state  ``<a>_des``
                         of the force loop (8))
=========== ============ ==================================== =================

``Controller.__init__`` sets them to the scenario's initial estimates (``ctx.initial``)
and then calls :meth:`Controller.setup`, where a subclass makes its own state.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .context import Context

#: The reported estimates of a controller: attribute → the context's size of it.
CONTROLLER_REPORTS = (("f_hat", "m"), ("xi_hat", "n_force"), ("phi_hat", "n_phi"),
                      ("p_dN", "n_force"))


class Controller:
    """A controller in place of the built-in AFE law (subclass it; write :meth:`step`).

    ``self.ctx`` is the :class:`~afe_lab.exercises.context.Context`; ``self.f_hat``,
    ``self.xi_hat``, ``self.phi_hat``, ``self.p_dN`` are the reported estimates (see the
    module docstring), initially ``ctx.initial``'s.
    """

    def __init__(self, ctx: Context) -> None:
        self.ctx = ctx
        self.f_hat: Any = ctx.initial.f_hat.copy()
        self.xi_hat: Any = ctx.initial.xi_hat.copy()
        self.phi_hat: Any = ctx.initial.phi_hat.copy()
        self.p_dN: Any = ctx.initial.p_dN.copy()
        self.setup()

    def setup(self) -> None:
        """Make your own state here (filters, records); called once, at the end of
        ``__init__``.  The default does nothing."""

    def step(self, t: float, q: np.ndarray, qd: np.ndarray) -> Any:
        """The sample at t [s]: from the measured q [rad] and q̇ [rad/s] (n,) and the
        current estimates, return τ [N·m] (n,), held over [t, t + dt); then advance your
        state (the estimates) to t + dt.  Runs once per dt."""
        raise NotImplementedError(f"{type(self).__name__} must define step(self, t, q, qd)")


class Observer:
    """A force observer beside the built-in controller (subclass it; write :meth:`step`).

    It sees what the built-in observers see: the measured q, q̇ and the torque τ the
    controller applies; it reports ``self.f_hat`` (m,) [N], its estimate of the contact
    force F of eq. (1), M q̈ + C q̇ + g + Jᵀ F = τ (the trace's ``f_<a>``), logged in the
    momentum observer's columns ``f_<a>_hat_mob``.
    """

    def __init__(self, ctx: Context) -> None:
        self.ctx = ctx
        self.f_hat: Any = np.zeros(ctx.m)
        self.setup()

    def setup(self) -> None:
        """Make your own state here; called once, at the end of ``__init__``."""

    def step(self, t: float, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> None:
        """The sample at t [s]: the measured q, q̇ and the torque τ [N·m] applied over
        [t, t + dt); advance your state (and ``f_hat``) to t + dt."""
        raise NotImplementedError(f"{type(self).__name__} must define "
                                  "step(self, t, q, qd, tau)")
