"""The time-optimal kick of paper 002 (Stelzer & von Stryk) as an optimal control problem.

On the ``kick`` problem (9 states: hip and knee angles, their velocities, five calcium
levels; 5 controls: muscle excitations):

- objective J = t_f (free final time);
- eq. 18: q1(t0) = 0.1, q2(t0) = 0.15, qd1(t0) = qd2(t0) = 0, gamma_i(t0) = 0;
- eq. 19: q1(tf) = 0.8, q2(tf) = -0.05, qd2(tf) = 0;
- eq. 20: 0 <= q1 <= 1.5, -0.05 <= q2 <= 1.5, 0 <= u_i, gamma_i <= 1.

The dynamics are the kick problem's explicit or implicit form (one source of truth);
the transcription is any collocation scheme. Paper 002's "grid points" are mesh points,
so ``grid_points`` G means G - 1 intervals.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..catalog import cached_form, get_problem
from ..collocation import InitialGuess, OptimalControlProblem
from ..problems.kick import FINAL_COORDINATES, INITIAL_COORDINATES

INITIAL = (*INITIAL_COORDINATES, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # eq. 18
FINAL = {0: FINAL_COORDINATES[0], 1: FINAL_COORDINATES[1], 3: 0.0}  # eq. 19: q1, q2, qd2
FINAL_TIME_BOUNDS = (0.01, 2.0)  # s, wide: the optimum is about 0.2 s
TF_GUESS = 0.3  # s
#: IPOPT's gradient-based NLP scaling off. On the implicit form it rescales the residual
#: rows of trapezoidal and Hermite-Simpson (gradients over 100) and slows them; measured
#: here from the linear guess (iterations, scaling on -> off): 60 grid points trapezoidal
#: 126 -> 114, Hermite-Simpson 180 -> 137, LGR3 155 -> 143, backward Euler 119 -> 122,
#: midpoint 93 -> 93; 100 points trapezoidal 215 -> 150 and Hermite-Simpson from the
#: 3000-iteration cap to 360. The explicit form is not rescaled (the same iterates).
IPOPT_OPTIONS = {"nlp_scaling_method": "none"}


def build(form: str = "explicit") -> OptimalControlProblem:
    """The time-optimal kick in ``form`` ("explicit" or "implicit")."""
    if form not in ("explicit", "implicit"):
        raise ValueError(f"form must be 'explicit' or 'implicit', got {form!r}")
    problem = get_problem("kick")
    f = cached_form("kick", form)
    nx, nu = problem.n_states, problem.n_muscles
    x, u, p, xd = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("p", 0), ca.SX.sym("xd", nx)
    if form == "explicit":
        dyn = ca.Function("kick_rhs", [x, u, p], [f.rhs(x, u)])
    else:
        dyn = ca.Function("kick_residual", [x, xd, u, p], [f.residual(x, xd, u)])
    lower = np.full(nx, -np.inf)
    upper = np.full(nx, np.inf)
    lower[0], upper[0] = 0.0, 1.5
    lower[1], upper[1] = -0.05, 1.5
    lower[4:], upper[4:] = 0.0, 1.0
    final_lo, final_hi = lower.copy(), upper.copy()
    for i, v in FINAL.items():
        final_lo[i] = final_hi[i] = v
    xf, tf = ca.SX.sym("xf", nx), ca.SX.sym("tf")
    return OptimalControlProblem(
        name=f"kick_time_optimal/{form}", form=form, state_names=problem.state_names,
        control_names=problem.control_names, dynamics=dyn,
        integrand=ca.Function("zero", [x, u, p], [ca.SX(0)]), t0=0.0, tf=TF_GUESS,
        state_lower=lower, state_upper=upper, control_lower=np.zeros(nu), control_upper=np.ones(nu),
        initial_lower=INITIAL, initial_upper=INITIAL, final_lower=final_lo, final_upper=final_hi,
        free_final_time=FINAL_TIME_BOUNDS, terminal_cost=ca.Function("tf", [xf, tf], [tf]),
        metadata={"paper": "002", "form": form}, ipopt_options=dict(IPOPT_OPTIONS))


def linear_guess(ocp: OptimalControlProblem) -> InitialGuess:
    """A plain linear-interpolation start: states from eq. 18 to eq. 19 (unconstrained
    final components kept at their initial value), velocities from the mean slope,
    excitations 0.5, t_f = 0.3 s."""
    x0 = np.array(INITIAL)
    x1 = x0.copy()
    for i, v in FINAL.items():
        x1[i] = v
    x1[2] = (x1[0] - x0[0]) / TF_GUESS * 0.0  # hip velocity: free at the end; start flat
    t = np.array([0.0, TF_GUESS])
    x = np.column_stack([x0, x1])
    x[2, :] = (x1[0] - x0[0]) / TF_GUESS
    x[3, :] = (x1[1] - x0[1]) / TF_GUESS
    x[2, 0] = x[3, 0] = 0.0
    x[3, 1] = 0.0
    u = np.full((ocp.n_controls, 2), 0.5)
    return InitialGuess(t, x, u, tf=TF_GUESS)
