"""Fixed-step integrators: one registry, one step contract, one driver.

The step contract every :class:`FixedStepIntegrator` follows:

1. The integrator is constructed with the form it needs (``form_kind`` is
   ``"explicit"`` or ``"implicit"``); handing it another form raises
   :class:`FormMismatchError` at once, naming the forms that would work.
2. ``step(t, x, h, excitation)`` advances the state from t to t + h (s) with a fixed
   step h and returns ``(x_next, info)``; ``excitation`` is a callable t -> u.
   ``info`` holds counters (e.g. ``newton_iterations``).
3. A step never raises on numerical failure: a Newton iteration that does not converge
   sets ``info["converged"] = False``; a diverging solution shows as non-finite or huge
   states. :func:`simulate` turns both into a result status.
4. ``order`` is the declared order of accuracy (class data).

:func:`simulate` drives an integrator over a scenario and returns a
:class:`SimulationResult` whose ``status`` is one of ``ok``, ``unstable``,
``not_converged``, ``timeout``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse.linalg as spla
from scipy import sparse

#: States beyond this magnitude count as diverged (no state of these problems comes close).
DIVERGENCE_LIMIT = 1e6


#: Below this size a dense LU (LAPACK) beats scipy's sparse LU on these problems:
#: measured for kick_compliant (14 states), 6 us dense vs 28 us sparse per solve.
DENSE_SOLVE_MAX = 60


def solve_linear(J: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve J dx = b: dense LU for small systems, sparse LU above ``DENSE_SOLVE_MAX``."""
    if J.shape[0] <= DENSE_SOLVE_MAX:
        return np.linalg.solve(J, b)
    return spla.splu(sparse.csc_matrix(J)).solve(b)


class FormMismatchError(ValueError):
    """An integrator was handed a form it cannot integrate."""


class FixedStepIntegrator:
    """Base class; see the module docstring for the step contract."""

    name: str = ""
    order: int = 0
    form_kind: str = ""
    description: str = ""

    def __init__(self, form):
        kind = getattr(form, "kind", None)
        if kind != self.form_kind:
            fitting = sorted(n for n, c in INTEGRATORS.items() if c.form_kind == kind)
            raise FormMismatchError(
                f"integrator {self.name!r} needs the {self.form_kind} form, got the {kind} form. "
                f"Build the {self.form_kind} form, or use an integrator for the {kind} form: "
                f"{', '.join(fitting) or 'none'}.")
        self.form = form

    def step(self, t: float, x: np.ndarray, h: float, excitation) -> tuple[np.ndarray, dict]:
        raise NotImplementedError


class ExplicitEuler(FixedStepIntegrator):
    name, order, form_kind = "explicit_euler", 1, "explicit"
    description = "x+ = x + h F(x, u(t))"

    def step(self, t, x, h, excitation):
        return x + h * self.form.state_derivative(x, excitation(t)), {}


class RK4(FixedStepIntegrator):
    name, order, form_kind = "rk4", 4, "explicit"
    description = "classical 4-stage Runge-Kutta"

    def step(self, t, x, h, excitation):
        F = self.form.state_derivative
        u_mid = excitation(t + 0.5 * h)
        k1 = F(x, excitation(t))
        k2 = F(x + 0.5 * h * k1, u_mid)
        k3 = F(x + 0.5 * h * k2, u_mid)
        k4 = F(x + h * k3, excitation(t + h))
        return x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4), {}


class NewtonImplicitIntegrator(FixedStepIntegrator):
    """Shared Newton iteration on f(x, xdot, u) = 0 with exact sparse Jacobians.

    Subclasses define where the residual is evaluated: ``_stage(x0, x1, h)`` returns
    (x_eval, xdot_eval, d x_eval / d x1, d xdot_eval / d x1) for the unknown x1.
    """

    form_kind = "implicit"
    newton_tol = 1e-10       # on the scaled step: max |dx| / (1 + |x|)
    max_newton_iterations = 20

    def _stage(self, x0, x1, h):
        raise NotImplementedError

    def _u(self, t, h, excitation):
        raise NotImplementedError

    def step(self, t, x, h, excitation):
        u = self._u(t, h, excitation)
        x1 = x.copy()
        system = self.form.newton_system
        for it in range(1, self.max_newton_iterations + 1):
            xe, xde, cx, cxd = self._stage(x, x1, h)
            f, J = system(xe, xde, u, cx, cxd)
            try:
                dx = solve_linear(J, -f)
            except (np.linalg.LinAlgError, RuntimeError):  # singular iteration matrix
                return x1, {"newton_iterations": it, "converged": False}
            x1 = x1 + dx
            if not np.all(np.isfinite(x1)):
                return x1, {"newton_iterations": it, "converged": False}
            if np.max(np.abs(dx) / (1.0 + np.abs(x1))) < self.newton_tol:
                return x1, {"newton_iterations": it, "converged": True}
        return x1, {"newton_iterations": self.max_newton_iterations, "converged": False}


class BackwardEuler(NewtonImplicitIntegrator):
    name, order = "backward_euler", 1
    description = "f(x+, (x+ - x)/h, u(t+h)) = 0 by Newton (paper 000 eq. 14 family)"

    def _u(self, t, h, excitation):
        return excitation(t + h)

    def _stage(self, x0, x1, h):
        return x1, (x1 - x0) / h, 1.0, 1.0 / h


#: Integrators by name.
INTEGRATORS: dict[str, type[FixedStepIntegrator]] = {
    cls.name: cls for cls in (ExplicitEuler, RK4, BackwardEuler)
}


def get_integrator(name: str, form) -> FixedStepIntegrator:
    """An integrator by name, bound to ``form``."""
    if name not in INTEGRATORS:
        raise ValueError(f"unknown method {name!r}; valid methods: {', '.join(INTEGRATORS)}")
    return INTEGRATORS[name](form)


@dataclass
class SimulationResult:
    """A fixed-step simulation.

    Attributes
    ----------
    t : ndarray (n_t,), s
    x : ndarray (n_t, n_x); rows after a failure are absent
    status : str
        ``ok``, ``unstable``, ``not_converged`` or ``timeout``.
    message : str
    cpu_s : float
        Process time of the stepping loop, s.
    n_steps : int
        Steps taken.
    newton_iterations : int
        Total Newton iterations (implicit methods).
    """

    method: str
    step: float
    t: np.ndarray
    x: np.ndarray
    status: str
    message: str
    cpu_s: float
    n_steps: int
    newton_iterations: int = 0
    extra: dict = field(default_factory=dict)


def check_step(step) -> float:
    if isinstance(step, bool) or not isinstance(step, (int, float)) or not math.isfinite(step) or step <= 0:
        raise ValueError(f"step must be a finite number of seconds > 0, got {step!r}")
    return float(step)


def simulate(form, method: str, scenario, step: float, *, time_limit: float | None = None
             ) -> SimulationResult:
    """Integrate ``scenario`` with ``method`` at a fixed ``step`` (s).

    The output grid is t_k = k h for k = 0 .. floor(duration / h). ``time_limit`` (s of
    process time) stops the run with status ``timeout``.
    """
    h = check_step(step)
    if h > scenario.duration:
        raise ValueError(f"step {h} s is longer than the scenario ({scenario.duration} s)")
    integrator = get_integrator(method, form)
    n = int(math.floor(scenario.duration / h + 1e-9))
    x = np.asarray(scenario.initial_state, float)
    xs = np.empty((n + 1, x.size))
    xs[0] = x
    status, message, newton = "ok", "ok", 0
    start = time.process_time()
    k = 0
    for k in range(1, n + 1):
        x, info = integrator.step((k - 1) * h, x, h, scenario.excitation)
        newton += info.get("newton_iterations", 0)
        if not np.all(np.isfinite(x)) or np.max(np.abs(x)) > DIVERGENCE_LIMIT:
            status, message = "unstable", f"diverged at t = {k * h:.6g} s (step {k})"
            k -= 1
            break
        if info.get("converged") is False:
            status = "not_converged"
            message = f"Newton did not converge at t = {k * h:.6g} s (step {k})"
            k -= 1
            break
        xs[k] = x
        if time_limit is not None and time.process_time() - start > time_limit:
            status, message = "timeout", f"stopped after {time_limit} s at t = {k * h:.6g} s"
            break
    cpu = time.process_time() - start
    return SimulationResult(method=method, step=h, t=np.arange(k + 1) * h, x=xs[:k + 1],
                            status=status, message=message, cpu_s=cpu, n_steps=k,
                            newton_iterations=newton)
