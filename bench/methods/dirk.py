"""Diagonally implicit Runge-Kutta methods on the implicit form f(x, xdot, u) = 0.

A method is its Butcher tableau (``A`` lower triangular, ``B``, ``C``; diffrax's
``kvaerno3.py`` shows a tableau as data). Stage i's derivative K_i solves

    f(X_i, K_i, u_i) = 0,   X_i = x + h sum_{j<=i} a_ij K_j,

by Newton's method (:func:`~bench.methods.newton.newton_stage`, iteration matrix
h a_ii df/dx + df/dxdot: paper 000's solvability condition), and x+ = x + h sum_i b_i K_i.
The stage controls are u_i = (1 - c_i) u(t) + c_i u(t + h) (``interpolate_controls``, as
paper 000 eq. 14 averages u_n and u_n+1) or u(t + c_i h).

Solver state: the last stage derivative, the Newton predictor of the next step's first
stage (zero before the first step). Stage i > 1 starts from K_{i-1}.
"""

from __future__ import annotations

import math

import numpy as np

from .base import FixedStepMethod, StepResult, consistent_start
from .newton import NewtonSettings, newton_stage


class DIRK(FixedStepMethod):
    """Tableau-driven DIRK with a full Newton iteration per stage (see module docstring)."""

    form_kind = "implicit"
    family = "dirk"
    A: tuple = ((1.0,),)
    B: tuple = (1.0,)
    C: tuple = (1.0,)
    interpolate_controls: bool = True
    newton_settings = NewtonSettings()

    @property
    def n_stages(self) -> int:
        return len(self.B)

    def init(self, t0, x0, excitation):
        return np.zeros(len(x0)), StepResult()

    def _stage_control(self, excitation, t, h, u0, u1, c):
        if self.interpolate_controls:
            return (1.0 - c) * u0 + c * u1
        return excitation(t + c * h)

    def _step_impl(self, t, x, h, excitation, state, counters):
        s = self.n_stages
        u0, u1 = excitation(t), excitation(t + h)
        K = []
        for i in range(s):
            acc = np.zeros_like(x)
            for j in range(i):
                if self.A[i][j] != 0.0:
                    acc = acc + self.A[i][j] * K[j]
            base = x + h * acc
            aii = self.A[i][i]
            ui = self._stage_control(excitation, t, h, u0, u1, self.C[i])
            guess = state if i == 0 else K[i - 1]
            Ki, status = newton_stage(self.form, base, guess, ui, h * aii,
                                      h * aii if aii != 0.0 else h, self.newton_settings, counters,
                                      self.linear_solver)
            if status == "unstable":
                return np.full_like(x, np.nan), state, status
            if status != "ok":
                return x, state, status
            K.append(Ki)
        acc = np.zeros_like(x)
        for i in range(s):
            if self.B[i] != 0.0:
                acc = acc + self.B[i] * K[i]
        return x + h * acc, K[-1], "ok"


class BackwardEuler(DIRK):
    """Backward Euler: f(x+, (x+ - x)/h, u(t + h)) = 0 (tableau a = b = c = 1)."""

    name, order = "backward_euler", 1
    description = "f(x+, (x+ - x)/h, u(t+h)) = 0 by Newton; L-stable"
    l_stable = a_stable = True


class ImplicitMidpoint(DIRK):
    """Implicit midpoint rule, paper 000 eqs. 14-15: f((x+ + x)/2, (x+ - x)/h, (u + u+)/2) = 0
    (the 1-stage Gauss method, a = c = 1/2, b = 1, with interpolated controls)."""

    name, order = "implicit_midpoint", 2
    description = ("f((x+ + x)/2, (x+ - x)/h, (u + u+)/2) = 0 by Newton (paper 000 eqs. 14-15); "
                   "A- but not L-stable")
    A = ((0.5,),)
    B = (1.0,)
    C = (0.5,)
    a_stable = True


class LinearizedMidpoint(ImplicitMidpoint):
    """The implicit midpoint rule with one Newton iteration per step, accepted: a linearly
    implicit method of order 2 (the Newton iterate's error is the square of the predictor's,
    O(h^2), so the local error stays O(h^3)) at the cost of a Rosenbrock-1 step (one
    Jacobian evaluation, one factorisation, one solve). The predictor is the previous
    step's stage derivative, and at the start a consistent xdot (f(x0, xdot0, u0) = 0, as
    the Rosenbrock methods start). On a linear problem the one iteration is exact, so it
    is as stable as the implicit midpoint rule; the stage derivative is solved from f, not
    carried as the Rosenbrock methods carry z, so stiff components are not left ringing
    by a propagated xdot (the one-stage Rosenbrock method with gamma = 1/2, the same step
    in the DAE embedding, stopped on a singular iteration matrix on kick_compliant at
    every step from 0.5 to 2 ms)."""

    name = "linearized_midpoint"
    description = ("implicit midpoint rule (paper 000 eqs. 14-15) with one Newton iteration per step "
                   "from the previous stage derivative: a Rosenbrock-1 step's cost, order 2; A- not L-stable")
    newton_settings = NewtonSettings(tol=math.inf, max_iterations=1)
    interpolate_controls = False

    def init(self, t0, x0, excitation):
        return consistent_start(self.form, x0, excitation(t0))


def _alexander_gamma() -> float:
    """The root in (1/6, 1/2) of 6 g^3 - 18 g^2 + 9 g - 1 = 0 (0.4358665215...): the
    diagonal that makes Alexander's 3-stage SDIRK 3rd-order and L-stable."""
    roots = np.roots([6.0, -18.0, 9.0, -1.0])
    return float(next(r.real for r in roots if abs(r.imag) < 1e-12 and 1 / 6 < r.real < 0.5))


_GA = _alexander_gamma()


class SDIRK3(DIRK):
    """Alexander's 3-stage SDIRK, R. Alexander (1977), "Diagonally implicit Runge-Kutta
    methods for stiff ODEs", SIAM J. Numer. Anal. 14, 1006-1021 (Table 6.5's method in
    Hairer & Wanner II, section IV.6): order 3, L-stable, stiffly accurate (b = the last
    row of A), each stage a Newton solve on f(X_i, K_i, u_i) = 0:

        c = (g, (1 + g)/2, 1),  A = [[g], [(1 - g)/2, g], [b1, b2, g]],
        b1 = (-6 g^2 + 16 g - 1)/4,  b2 = (6 g^2 - 20 g + 5)/4,  g = 0.43586652...

    The stage controls are u(t + c_i h) (``interpolate_controls`` off)."""

    name, order = "sdirk3", 3
    description = "Alexander's 3-stage 3rd-order L-stable stiffly accurate SDIRK, Newton per stage"
    l_stable = a_stable = True
    A = ((_GA,),
         ((1.0 - _GA) / 2.0, _GA),
         ((-6.0 * _GA ** 2 + 16.0 * _GA - 1.0) / 4.0, (6.0 * _GA ** 2 - 20.0 * _GA + 5.0) / 4.0, _GA))
    B = A[2]
    C = (_GA, (1.0 + _GA) / 2.0, 1.0)
    interpolate_controls = False
