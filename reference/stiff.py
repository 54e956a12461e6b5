"""Stiff reference solutions: a tight-tolerance implicit solver with the exact Jacobian.

:func:`stiff_reference` integrates a problem's explicit form with scipy's ``Radau``
(5th-order implicit Runge-Kutta, stiffly accurate) at rtol = atol = 1e-10 by default,
passing the exact CasADi Jacobian dF/dx, and stopping at every kink of the excitation
schedule so no step straddles one. The result keeps scipy's dense output, so errors
can be measured at any integrator's output times.

The certified reference (two independent solvers agreeing) builds on this.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

from mskbench.formulations.model.scenario import Scenario


@dataclass
class ReferenceSolution:
    """A reference trajectory.

    Attributes
    ----------
    problem, scenario : str
    t : ndarray, shape (n_t,)
        The solver's own output times, s.
    x : ndarray, shape (n_t, n_x)
        States at ``t``.
    method : str
    rtol, atol : float
    success : bool
    message : str
    cpu_s : float
        Process time spent solving, s.
    n_steps, n_rhs, n_jac : int
    guarded_points : int
        Output points where the explicit form's guard was active (the reference then
        solves the guarded model; 0 means it is the problem's true model).
    """

    problem: str
    scenario: str
    t: np.ndarray
    x: np.ndarray
    method: str
    rtol: float
    atol: float
    success: bool
    message: str
    cpu_s: float
    n_steps: int
    n_rhs: int
    n_jac: int
    guarded_points: int = 0
    angle_indices: tuple = ()
    _pieces: list = field(default_factory=list, repr=False)

    def angles_deg_error(self, t, x) -> np.ndarray:
        """Angle errors (deg) of states ``x`` (n_t, n_x) at times ``t``."""
        idx = list(self.angle_indices)
        return np.degrees(np.asarray(x)[:, idx] - self(t)[:, idx])

    def __call__(self, t) -> np.ndarray:
        """States at times ``t`` (s) from the dense output, shape (len(t), n_x)."""
        t = np.atleast_1d(np.asarray(t, float))
        out = np.empty((t.size, self.x.shape[1]))
        for i, ti in enumerate(t):
            for (t0, t1, sol) in self._pieces:
                if t0 - 1e-12 <= ti <= t1 + 1e-12:
                    out[i] = sol(min(max(ti, t0), t1))
                    break
            else:
                raise ValueError(f"time {ti} s is outside the reference span "
                                 f"[0, {self.t[-1]}] s")
        return out


#: When the Jacobian is passed sparse (states at least, density at most).
SPARSE_MIN_STATES, SPARSE_MAX_DENSITY = 100, 0.2


def stiff_reference(form, scenario: Scenario, *, rtol: float = 1e-10, atol: float = 1e-10,
                    method: str = "Radau") -> ReferenceSolution:
    """Integrate ``form`` (an :class:`~formulations.forms.builders.ExplicitForm`) over ``scenario``.

    Parameters
    ----------
    form : ExplicitForm
    scenario : Scenario
    rtol, atol : float
        Tolerances passed to scipy (defaults 1e-10).
    method : {'Radau', 'BDF'}
        A stiff scipy method that uses the Jacobian.
    """
    if getattr(form, "kind", None) != "explicit":
        raise ValueError("stiff_reference needs the explicit form (xdot = F(x, u)); build it with "
                         "formulations.build_form(problem, 'explicit').")
    if method not in ("Radau", "BDF"):
        raise ValueError(f"method must be 'Radau' or 'BDF' (stiff, Jacobian-using), got {method!r}")
    for name, tol in (("rtol", rtol), ("atol", atol)):
        if not (np.isfinite(tol) and tol > 0):
            raise ValueError(f"{name} must be a finite number > 0, got {tol!r}")
    schedule = scenario.excitation
    x0 = np.asarray(scenario.initial_state, float)
    edges = [0.0, *schedule.breakpoints(scenario.duration), scenario.duration]

    def f(t, x):
        return form.state_derivative(x, schedule(t))

    # A large, sparse Jacobian goes to the solver sparse (scipy then factorises it with
    # SuperLU): on das3 (298 states, 6 % nonzero) the dense LUs were 45 % of Radau's time.
    sparse = form.n_states >= SPARSE_MIN_STATES and getattr(form, "jacobian_density", 1.0) <= SPARSE_MAX_DENSITY

    def J(t, x):
        if sparse:
            return form.state_jacobian_csc(x, schedule(t))
        return form.state_jacobian(x, schedule(t))[1]

    ts, xs, pieces = [np.array([0.0])], [x0[None, :]], []
    n_steps = n_rhs = n_jac = 0
    success, message = True, "ok"
    start = time.process_time()
    x = x0
    for t0, t1 in zip(edges[:-1], edges[1:]):
        sol = solve_ivp(f, (t0, t1), x, method=method, jac=J, rtol=rtol, atol=atol,
                        dense_output=True)
        n_rhs += sol.nfev
        n_jac += sol.njev
        n_steps += max(sol.t.size - 1, 0)
        if not sol.success:
            success, message = False, f"{method} failed on [{t0}, {t1}] s: {sol.message}"
            break
        ts.append(sol.t[1:])
        xs.append(sol.y.T[1:])
        pieces.append((t0, t1, sol.sol))
        x = sol.y[:, -1]
    cpu = time.process_time() - start
    t_all, x_all = np.concatenate(ts), np.concatenate(xs)
    guarded = int(sum(float(form.guard(xi)) > 0 for xi in x_all))
    return ReferenceSolution(problem=form.name, scenario=scenario.name, t=t_all, x=x_all,
                             method=method, rtol=rtol, atol=atol, success=success,
                             message=message, cpu_s=cpu, n_steps=n_steps, n_rhs=n_rhs,
                             n_jac=n_jac, guarded_points=guarded,
                             angle_indices=tuple(form.angle_indices), _pieces=pieces)
