"""Rosenbrock methods on the implicit form, embedded as an index-1 DAE.

The implicit form f(x, xdot, u(t)) = 0 is written as M Y' = F(t, Y) with Y = (x, z),
z = xdot, M = diag(I, 0), F = (z, f(x, z, u(t))), and a Rosenbrock method is applied in
the transformed form of Hairer & Wanner (IV.7, VI.4):

    (M / (h gamma) - J) U_i = F(t + alpha_i h, Y + sum_j a_ij U_j)
                              + M sum_j (c_ij / h) U_j + gamma_i h F_t,
    Y+ = Y + sum_i m_i U_i,

with J = dF/dY = [[0, I], [df/dx, df/dxdot]] at the step's start. Eliminating the
x-rows leaves one linear system per stage with the matrix h gamma df/dx + df/dxdot
(factored once per step): the same solvability condition as backward Euler and the
midpoint rule (paper 000 section 3.1). ``h F_t`` uses the excitation's increment over
the step, df/du (u(t + h) - u(t)), as paper 000 eq. 16. That tangent extrapolates
df/du at the step's start over the whole step: across a switch where df/du jumps
(MuJoCo's muscles switch their activation time constant where u = act, tausmooth = 0),
a step that starts at u = act and switches the excitation off deactivates the muscle
with the activation time constant, tau_deact' / tau_act' = 4 / (0.5 + 1.5 act)^2 times
too fast (12 at act = 0.05). ``rosenbrock1_exact_u`` (``linearize_at = 1``) takes f and
its Jacobians at (x, z, u(t + h)) instead, with no F_t term: the same cost, on the
switch's side the step goes to. (Measured on MuJoCo's arm of ``tests/test_mujoco_muscle``,
RMS error at 1 / 10 ms: eq. 16 0.42 / 2.5 deg, linearised at the end 0.043 / 0.70,
backward Euler 0.040 / 0.50; the residual's secant f(x, z, u(t + h)) - f(x, z, u(t))
for the tangent, one more residual per step, 0.042 / 1.4: its Jacobian keeps the start's
side.)

Solver state: z = xdot, carried from step to step; :meth:`RosenbrockDAE.init` makes it
consistent (f(x0, z0, u0) = 0, :func:`formulations.forms.consistent.consistent_state_derivative`).
A method is its coefficients (``gamma``, ``a``, ``c``, ``m``, ``alpha``, ``gamma_t``).
"""

from __future__ import annotations

import math

import numpy as np

from .base import FixedStepMethod, consistent_start
from .lu import SingularMatrix, lu_solve
from .newton import factorize


class RosenbrockDAE(FixedStepMethod):
    """Rosenbrock methods on the DAE embedding (see module docstring)."""

    form_kind = "implicit"
    family = "rosenbrock"
    gamma: float = 1.0
    a: tuple = ((),)     # a[i][j], j < i
    c: tuple = ((),)     # c[i][j], j < i
    m: tuple = (1.0,)
    alpha: tuple = (0.0,)
    gamma_t: tuple = (1.0,)
    #: one stage linearised at (x, z, u(t + c h)), c this fraction of the step: f and its
    #: Jacobians there, no F_t term (None: at u(t), with the F_t term)
    linearize_at: float | None = None

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if cls.linearize_at is not None and len(cls.m) != 1:  # later stages' F_t terms assume u(t)
            raise TypeError(f"{cls.__name__}: linearize_at is for one-stage methods, not {len(cls.m)} stages")

    @property
    def n_stages(self) -> int:
        return len(self.m)

    def init(self, t0, x0, excitation):
        return consistent_start(self.form, x0, excitation(t0))

    def _step_impl(self, t, x, h, excitation, z, counters):
        at = self.linearize_at
        u0 = excitation(t if at is None else t + at * h)  # where f and its Jacobians are taken
        f0, A, B, Fu = self.form.residual_jacobians(x, z, u0)
        counters.jacobians += 1
        hg = h * self.gamma
        G = hg * A + B
        counters.factorizations += 1
        try:
            factors = factorize(G, self.linear_solver, self.form)
        except (SingularMatrix, ValueError):
            return x, z, "singular"
        # h * F_t (z-rows only); none when linearised at a later excitation
        ht = Fu @ (excitation(t + h) - u0) if at is None else np.zeros_like(f0)
        Ux, Uz = [], []
        for i in range(self.n_stages):
            if i == 0:
                Rx, Rz = z.copy(), f0.copy()
            else:
                xi = x + sum(self.a[i][j] * Ux[j] for j in range(i))
                zi = z + sum(self.a[i][j] * Uz[j] for j in range(i))
                ui = excitation(t + self.alpha[i] * h)
                Rx = zi + sum(self.c[i][j] / h * Ux[j] for j in range(i))
                Rz = self.form.residual_value(xi, zi, ui)
                counters.residual += 1
            Rz = Rz + self.gamma_t[i] * ht
            uz = lu_solve(factors, -(Rz + hg * (A @ Rx)))
            counters.linear_solves += 1
            Ux.append(hg * (Rx + uz))
            Uz.append(uz)
        x_new = x + sum(mi * ux for mi, ux in zip(self.m, Ux))
        z_new = z + sum(mi * uz for mi, uz in zip(self.m, Uz))
        return x_new, z_new, "ok"


class Rosenbrock1(RosenbrockDAE):
    """Paper 000 eq. 16 / Appendix A: one linear solve per step with exact Jacobians."""

    name, order = "rosenbrock1", 1
    description = ("first-order Rosenbrock of paper 000 eq. 16 / Appendix A: one linear solve "
                   "per step, exact Jacobians; L-stable")
    l_stable = a_stable = True


class Rosenbrock1ExactU(Rosenbrock1):
    """Rosenbrock-1 exact in the excitation: paper 000's appendix A with (A2) expanded to
    first order about (x, xdot, u + du) instead of (x, xdot, u), so f and its Jacobians
    are taken at the step's end excitation and there is no df/du du term. First order,
    L-stable, the same one Jacobian evaluation and one solve per step as eq. 16; across
    a switch in df/du it linearises on the side the step goes to (module docstring)."""

    name = "rosenbrock1_exact_u"
    description = ("rosenbrock1 linearised at (x_n, xdot_n, u_n+1): exact in the excitation, "
                   "first order in x and xdot; one Jacobian evaluation and one solve per step; L-stable")
    linearize_at = 1.0


_G2 = 1.0 + 1.0 / math.sqrt(2.0)


class ROS2(RosenbrockDAE):
    """ROS2 of Verwer, Spee, Blom & Hundsdorfer (1999), gamma = 1 + 1/sqrt(2), L-stable:
    (I - gamma h J) k1 = F(t, y) + gamma h F_t,
    (I - gamma h J) k2 = F(t + h, y + h k1) - 2 k1 - gamma h F_t,  y+ = y + h (3 k1 + k2) / 2,
    here in transformed form (U_i = gamma h k_i)."""

    name, order = "ros2", 2
    description = "2-stage 2nd-order L-stable Rosenbrock (Verwer et al. 1999) on the DAE embedding"
    l_stable = a_stable = True
    gamma = _G2
    a = ((), (1.0 / _G2,))
    c = ((), (-2.0 / _G2,))
    m = (1.5 / _G2, 0.5 / _G2)
    alpha = (0.0, 1.0)
    gamma_t = (_G2, -_G2)


class RODAS3(RosenbrockDAE):
    """RODAS3 of Sandu, Verwer, Blom, Spee, Carmichael & Potra (1997), "Benchmarking stiff
    ODE solvers for atmospheric chemistry problems II: Rosenbrock solvers", Atmos. Environ.
    31, 3459-3472: 4 stages, order 3, stiffly accurate (the last stage is the solution),
    L-stable, gamma = 1/2. Coefficients in the transformed form (a_ij, c_ij, m_i, alpha_i,
    gamma_i = sum_j gamma_ij) as published there (and in KPP's Rosenbrock integrator).
    Stage 2 repeats stage 1's point (a_21 = 0, alpha_2 = 0)."""

    name, order = "rodas3", 3
    description = ("4-stage 3rd-order stiffly accurate L-stable Rosenbrock (RODAS3, Sandu et al. "
                   "1997) on the DAE embedding")
    l_stable = a_stable = True
    gamma = 0.5
    a = ((), (0.0,), (2.0, 0.0), (2.0, 0.0, 1.0))
    c = ((), (4.0,), (1.0, -1.0), (1.0, -1.0, -8.0 / 3.0))
    m = (2.0, 0.0, 1.0, 1.0)
    alpha = (0.0, 0.0, 1.0, 1.0)
    gamma_t = (0.5, 1.5, 0.0, 0.0)


_RODAS4_A5 = (1.221224509226641, 6.019134481288629, 12.53708332932087, -0.6878860361058950)


class RODAS4(RosenbrockDAE):
    """RODAS4 of Hairer & Wanner, Solving ODEs II (2nd ed. 1996), section VI.4 and their
    code rodas.f (coefficient set 1): 6 stages, order 4 (embedded 3), stiffly accurate
    (stages 5 and 6 evaluate at the solution: m = the 6th row of a, plus the last stage),
    L-stable, gamma = 1/4, built for index-1 DAEs. Coefficients in the transformed form
    as published (16 digits)."""

    name, order = "rodas4", 4
    description = ("6-stage 4th-order stiffly accurate L-stable Rosenbrock (RODAS4, Hairer & Wanner "
                   "1996) on the DAE embedding")
    l_stable = a_stable = True
    gamma = 0.25
    a = ((),
         (1.544,),
         (0.9466785280815826, 0.2557011698983284),
         (3.314825187068521, 2.896124015972201, 0.9986419139977817),
         _RODAS4_A5,
         _RODAS4_A5 + (1.0,))
    c = ((),
         (-5.6688,),
         (-2.430093356833875, -0.2063599157091915),
         (-0.1073529058151375, -9.594562251023355, -20.47028614809616),
         (7.496443313967647, -10.24680431464352, -33.99990352819905, 11.70890893206160),
         (8.083246795921522, -7.981132988064893, -31.52159432874371, 16.31930543123136, -6.058818238834054))
    m = _RODAS4_A5 + (1.0, 1.0)
    alpha = (0.0, 0.386, 0.21, 0.63, 1.0, 1.0)
    gamma_t = (0.25, -0.1043, 0.1035, -0.0362, 0.0, 0.0)
