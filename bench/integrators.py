"""Fixed-step integrators: one registry, one step contract, one driver.

The step contract every :class:`FixedStepIntegrator` follows:

1. The integrator is constructed with the form it needs (``form_kind`` is
   ``"explicit"`` or ``"implicit"``); handing it another form raises
   :class:`FormMismatchError` at once, naming the integrators that would work.
2. ``start(t0, x0, excitation)`` is called once before the first step and returns an
   ``info`` dict. Methods that carry more than x (the Rosenbrock methods carry xdot) do
   their consistent initialisation here.
3. ``step(t, x, h, excitation)`` advances the state from t to t + h (s) with a fixed
   step h and returns ``(x_next, info)``; ``excitation`` is a callable t -> u.
   ``info`` holds counters (``newton_iterations``, ``linear_solves``).
4. Neither raises on numerical failure: a Newton iteration that does not converge sets
   ``info["converged"] = False``; a diverging solution shows as non-finite or huge
   states. :func:`simulate` turns both into a result status.
5. ``order`` is the declared order of accuracy (class data); the tests measure it.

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


#: Below this size a dense LU (LAPACK) beats scipy's sparse LU (SuperLU) on these problems:
#: bench/micro.py measured one solve with the iteration matrix at 5.5-6.6 us dense vs
#: 22-44 us sparse (medians; 9 to 18 states, the sparse factorisation's set-up dominates).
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

    def start(self, t0: float, x0: np.ndarray, excitation) -> dict:
        return {}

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
    description = "f(x+, (x+ - x)/h, u(t+h)) = 0 by Newton; L-stable"

    def _u(self, t, h, excitation):
        return excitation(t + h)

    def _stage(self, x0, x1, h):
        return x1, (x1 - x0) / h, 1.0, 1.0 / h


class ImplicitMidpoint(NewtonImplicitIntegrator):
    name, order = "implicit_midpoint", 2
    description = ("f((x+ + x)/2, (x+ - x)/h, (u + u+)/2) = 0 by Newton (paper 000 eqs. 14-15); "
                   "A- but not L-stable")

    def _u(self, t, h, excitation):
        return 0.5 * (excitation(t) + excitation(t + h))

    def _stage(self, x0, x1, h):
        return 0.5 * (x0 + x1), (x1 - x0) / h, 0.5, 1.0 / h


def consistent_state_derivative(form, x, u, xdot_guess=None, *, tol: float = 1e-12,
                                max_iterations: int = 50) -> tuple[np.ndarray, dict]:
    """Solve f(x, xdot, u) = 0 for xdot: the consistent initialisation of paper 000.

    Newton on xdot with the exact df/dxdot, with step halving on the residual norm; if
    that fails (df/dxdot singular or no descent), Levenberg-Marquardt (scipy ``root``,
    method 'lm') from the same guess. Converged means max |f| <= tol (1 + max |f(x, 0, u)|),
    a tolerance relative to the residual's own scale. Returns (xdot, info) with
    ``converged``, ``iterations``, ``residual`` (max |f|) and ``method``.
    """
    xdot = np.zeros(form.n_states) if xdot_guess is None else np.array(xdot_guess, float)

    def res(v):
        return form.newton_system(x, v, u, 0.0, 1.0)

    scale = 1.0 + float(np.max(np.abs(res(np.zeros(form.n_states))[0])))
    tol = tol * scale
    f, B = res(xdot)
    norm = np.max(np.abs(f))
    for it in range(1, max_iterations + 1):
        if norm < tol:
            return xdot, {"converged": True, "iterations": it - 1, "residual": norm,
                          "method": "newton"}
        try:
            d = solve_linear(B, -f)
        except np.linalg.LinAlgError:
            break
        lam = 1.0
        while lam > 1e-6:
            trial = xdot + lam * d
            ft, Bt = res(trial)
            nt = np.max(np.abs(ft))
            if np.isfinite(nt) and nt < norm:
                xdot, f, B, norm = trial, ft, Bt, nt
                break
            lam *= 0.5
        else:
            break
    from scipy.optimize import root

    sol = root(lambda v: res(v)[0], xdot, jac=lambda v: res(v)[1], method="lm",
               options={"xtol": 1e-14, "ftol": 1e-14})
    norm = float(np.max(np.abs(res(sol.x)[0])))
    return sol.x, {"converged": norm < max(tol, 1e-9 * scale), "iterations": int(sol.nfev),
                   "residual": norm, "method": "levenberg-marquardt"}


class RosenbrockDAE(FixedStepIntegrator):
    """Rosenbrock methods on the implicit form, embedded as an index-1 DAE.

    The implicit form f(x, xdot, u(t)) = 0 is written as M Y' = F(t, Y) with
    Y = (x, z), z = xdot, M = diag(I, 0), F = (z, f(x, z, u(t))), and a Rosenbrock
    method is applied in the transformed form of Hairer & Wanner (IV.7, VI.4):

        (M / (h gamma) - J) U_i = F(t + alpha_i h, Y + sum_j a_ij U_j)
                                  + M sum_j (c_ij / h) U_j + gamma_i h F_t,
        Y+ = Y + sum_i m_i U_i,

    with J = dF/dY = [[0, I], [df/dx, df/dxdot]] at the step's start. Eliminating the
    x-rows leaves one linear system per stage with the matrix
    h gamma df/dx + df/dxdot (factored once per step): the same solvability condition
    as backward Euler and the midpoint rule (paper 000 section 3.1). ``h F_t`` uses the
    excitation's increment over the step, df/du (u(t + h) - u(t)), as paper 000 eq. 16.
    The method carries z = xdot from step to step; :meth:`start` makes it consistent.
    """

    form_kind = "implicit"
    gamma: float = 1.0
    a: tuple = ()        # a[i][j], j < i
    c: tuple = ()        # c[i][j], j < i
    m: tuple = (1.0,)
    alpha: tuple = (0.0,)
    gamma_t: tuple = (1.0,)

    def start(self, t0, x0, excitation):
        ex = getattr(self.form, "explicit_guess", None)
        z, info = consistent_state_derivative(self.form, x0, excitation(t0), ex)
        self._z = z
        self._x_last = np.array(x0, float)
        return {"consistent_init_" + k: v for k, v in info.items()}

    def step(self, t, x, h, excitation):
        if not np.array_equal(x, self._x_last):  # restarted from another state
            self._z, _ = consistent_state_derivative(self.form, x, excitation(t), self._z)
        n = x.size
        z = self._z
        u0, u1 = excitation(t), excitation(t + h)
        f0, A, B, Fu = self.form.residual_jacobians(x, z, u0)
        hg = h * self.gamma
        G = hg * A + B
        try:
            lu = _factor(G)
        except np.linalg.LinAlgError:
            return x, {"linear_solves": 0, "converged": False}
        ht = Fu @ (u1 - u0)  # h * F_t (z-rows only)
        Ux, Uz = [], []
        for i in range(len(self.m)):
            if i == 0:
                Rx, Rz = z.copy(), f0.copy()
            else:
                xi = x + sum(self.a[i][j] * Ux[j] for j in range(i))
                zi = z + sum(self.a[i][j] * Uz[j] for j in range(i))
                ui = excitation(t + self.alpha[i] * h)
                Rx = zi + sum(self.c[i][j] / h * Ux[j] for j in range(i))
                Rz = self.form.residual_jacobians(xi, zi, ui)[0]
            Rz = Rz + self.gamma_t[i] * ht
            uz = _solve(lu, -(Rz + hg * (A @ Rx)))
            Ux.append(hg * (Rx + uz))
            Uz.append(uz)
        x_new = x + sum(mi * ux for mi, ux in zip(self.m, Ux))
        self._z = z + sum(mi * uz for mi, uz in zip(self.m, Uz))
        self._x_last = x_new
        return x_new, {"linear_solves": len(self.m)}


class Rosenbrock1(RosenbrockDAE):
    name, order = "rosenbrock1", 1
    description = ("first-order Rosenbrock of paper 000 eq. 16 / Appendix A: one linear solve "
                   "per step, exact Jacobians; L-stable")


_G2 = 1.0 + 1.0 / math.sqrt(2.0)


class ROS2(RosenbrockDAE):
    """ROS2 of Verwer, Spee, Blom & Hundsdorfer (1999), gamma = 1 + 1/sqrt(2), L-stable:
    (I - gamma h J) k1 = F(t, y) + gamma h F_t,
    (I - gamma h J) k2 = F(t + h, y + h k1) - 2 k1 - gamma h F_t,  y+ = y + h (3 k1 + k2) / 2,
    here in transformed form (U_i = gamma h k_i)."""

    name, order = "ros2", 2
    description = "2-stage 2nd-order L-stable Rosenbrock (Verwer et al. 1999) on the DAE embedding"
    gamma = _G2
    a = ((), (1.0 / _G2,))
    c = ((), (-2.0 / _G2,))
    m = (1.5 / _G2, 0.5 / _G2)
    alpha = (0.0, 1.0)
    gamma_t = (_G2, -_G2)


def _factor(G):
    if G.shape[0] <= DENSE_SOLVE_MAX:
        import scipy.linalg as sla

        lu = sla.lu_factor(G, check_finite=False)
        if not np.all(np.isfinite(lu[0])) or np.any(np.diag(lu[0]) == 0):
            raise np.linalg.LinAlgError("singular iteration matrix")
        return ("dense", lu)
    return ("sparse", spla.splu(sparse.csc_matrix(G)))


def _solve(lu, b):
    kind, f = lu
    if kind == "dense":
        import scipy.linalg as sla

        return sla.lu_solve(f, b, check_finite=False)
    return f.solve(b)


class MuJoCoIntegrator(FixedStepIntegrator):
    """One of MuJoCo's own integrators stepping a MuJoCo form (``mj_step``).

    The excitation is held at u(t) over each step (MuJoCo's ``ctrl`` is constant within
    ``mj_step``). Divergence is read from MuJoCo's ``mjWARN_BADQACC`` warning (MuJoCo then
    resets the state silently rather than producing NaNs); the step then returns NaNs so
    :func:`simulate` records ``unstable``.
    """

    form_kind = "mujoco"
    mj_integrator: str = ""

    def start(self, t0, x0, excitation):
        import mujoco

        f = self.form
        f.install()
        f.model.opt.integrator = getattr(mujoco.mjtIntegrator, self.mj_integrator)
        mujoco.mj_resetData(f.model, f.data)
        f.set_state(np.asarray(x0, float))
        f.data.time = t0
        W = mujoco.mjtWarning
        self._warn = [int(w) for w in (W.mjWARN_BADQACC, W.mjWARN_BADQPOS, W.mjWARN_BADQVEL)]
        self._x_last = np.array(x0, float)
        return {}

    def step(self, t, x, h, excitation):
        import mujoco

        f = self.form
        if not np.array_equal(x, self._x_last):
            f.set_state(x)
        f.model.opt.timestep = h
        f.set_excitation(excitation(t))
        before = [f.data.warning[w].number for w in self._warn]
        f._cache.clear()
        mujoco.mj_step(f.model, f.data)
        if [f.data.warning[w].number for w in self._warn] != before:
            return np.full(f.n_states, np.nan), {"mujoco_warning": "bad qacc/qpos/qvel"}
        self._x_last = f.state(self._x_last)
        return self._x_last.copy(), {}


def _mujoco_method(name, mj, order, text):
    return type(f"MuJoCo_{mj}", (MuJoCoIntegrator,),
                {"name": name, "order": order, "mj_integrator": mj, "description": text})


MUJOCO_INTEGRATORS = (
    _mujoco_method("mujoco_euler", "mjINT_EULER", 1, "MuJoCo semi-implicit Euler"),
    _mujoco_method("mujoco_implicitfast", "mjINT_IMPLICITFAST", 1,
                   "MuJoCo implicitfast (implicit in joint damping and actuator forces only)"),
    _mujoco_method("mujoco_implicit", "mjINT_IMPLICIT", 1, "MuJoCo implicit (also Coriolis terms)"),
    _mujoco_method("mujoco_rk4", "mjINT_RK4", 4, "MuJoCo RK4 (actuator states by Euler)"),
)
try:  # 'discrete' exists in newer MuJoCo releases only
    import mujoco as _mj

    if hasattr(_mj.mjtIntegrator, "mjINT_DISCRETE"):
        MUJOCO_INTEGRATORS += (_mujoco_method("mujoco_discrete", "mjINT_DISCRETE", 1,
                                              "MuJoCo discrete-time integrator"),)
except ImportError:  # pragma: no cover - mujoco is a dependency
    pass

#: Integrators by name.
INTEGRATORS: dict[str, type[FixedStepIntegrator]] = {
    cls.name: cls for cls in (ExplicitEuler, RK4, BackwardEuler, ImplicitMidpoint, Rosenbrock1, ROS2,
                              *MUJOCO_INTEGRATORS)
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
    extra = integrator.start(0.0, x, scenario.excitation)
    k = 0
    if extra.get("consistent_init_converged") is False:
        status = "not_converged"
        message = (f"consistent initialisation failed: max |f(x0, xdot0, u0)| = "
                   f"{extra.get('consistent_init_residual'):.3g}")
        n = 0
    for k in range(1, n + 1):
        x, info = integrator.step((k - 1) * h, x, h, scenario.excitation)
        newton += info.get("newton_iterations", 0)
        if not np.all(np.isfinite(x)) or np.max(np.abs(x)) > DIVERGENCE_LIMIT:
            status, message = "unstable", f"diverged at t = {k * h:.6g} s (step {k})"
            k -= 1
            break
        if info.get("converged") is False:
            status = "not_converged"
            message = (f"Newton did not converge at t = {k * h:.6g} s (step {k})"
                       if "newton_iterations" in info else
                       f"singular iteration matrix at t = {k * h:.6g} s (step {k})")
            k -= 1
            break
        xs[k] = x
        if time_limit is not None and time.process_time() - start > time_limit:
            status, message = "timeout", f"stopped after {time_limit} s at t = {k * h:.6g} s"
            break
    cpu = time.process_time() - start
    return SimulationResult(method=method, step=h, t=np.arange(k + 1) * h, x=xs[:k + 1],
                            status=status, message=message, cpu_s=cpu, n_steps=k,
                            newton_iterations=newton, extra=extra)
