"""Explicit Runge-Kutta methods on the explicit form xdot = F(x, u): a method is a tableau.

    X_i = x + h sum_{j<i} a_ij k_j,   k_i = F(X_i, u(t + c_i h)),   x+ = x + h sum_i b_i k_i.

Zero coefficients are skipped (in C too), so both backends do the same operations. An
explicit form whose F contains an inner solve (fiber damping) reports whether it
converged; a step with an unconverged stage is ``inner_not_converged``.
"""

from __future__ import annotations

import numpy as np

from .base import FixedStepMethod


class ExplicitRungeKutta(FixedStepMethod):
    """Tableau-driven explicit Runge-Kutta (``A`` strictly lower triangular)."""

    form_kind = "explicit"
    family = "erk"
    A: tuple = ((0.0,),)
    B: tuple = (1.0,)
    C: tuple = (0.0,)

    @property
    def n_stages(self) -> int:
        return len(self.B)

    def __init__(self, form):
        super().__init__(form)
        # F with its inner-solve flag (a form that only has state_derivative: flag 0).
        checked = getattr(form, "state_derivative_checked", None)
        self._rhs = checked if checked is not None else (lambda x, u: (form.state_derivative(x, u), 0))

    def _step_impl(self, t, x, h, excitation, state, counters):
        F = self._rhs
        k, inner_failed = [], False
        for i in range(self.n_stages):
            acc = np.zeros_like(x)
            for j in range(i):
                if self.A[i][j] != 0.0:
                    acc = acc + self.A[i][j] * k[j]
            ki, bad = F(x + h * acc, excitation(t + self.C[i] * h))
            counters.rhs += 1
            inner_failed |= bad != 0
            k.append(ki)
        acc = np.zeros_like(x)
        for i in range(self.n_stages):
            if self.B[i] != 0.0:
                acc = acc + self.B[i] * k[i]
        return x + h * acc, state, "inner_not_converged" if inner_failed else "ok"


class ExplicitEuler(ExplicitRungeKutta):
    name, order = "explicit_euler", 1
    description = "x+ = x + h F(x, u(t))"


class RK4(ExplicitRungeKutta):
    """The classical 4-stage Runge-Kutta method (Hairer, Norsett & Wanner, I, Table 1.2)."""

    name, order = "rk4", 4
    description = "classical 4-stage Runge-Kutta"
    A = ((0.0, 0.0, 0.0, 0.0), (0.5, 0.0, 0.0, 0.0), (0.0, 0.5, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0))
    B = (1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0)
    C = (0.0, 0.5, 0.5, 1.0)
