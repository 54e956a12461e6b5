"""Adaptive (error-controlled) solvers as benchmarked methods (the study over a tolerance
sweep is :mod:`bench.studies.adaptive`).

The solvers a methods paper is compared against first, beside the fixed-step registry
(:mod:`bench.methods`):

================  ========  ==============================================================
name              form      solver and Jacobian
================  ========  ==============================================================
``cvodes_bdf``    explicit  SUNDIALS CVODES through CasADi, BDF orders 1-5, Newton with
                            CasADi's exact Jacobian dF/dx (dense direct linear solver)
``cvodes_adams``  explicit  CVODES, Adams-Moulton orders 1-12 with functional (fixed-point)
                            iteration: no Jacobian (the non-stiff choice CVODES documents)
``idas``          implicit  SUNDIALS IDAS on f(x, xdot, u) = 0 (BDF), exact Jacobians
                            df/dx + cj df/dxdot from CasADi
``scipy_radau``   explicit  scipy ``Radau`` (5th-order Radau IIA), exact dF/dx
``scipy_bdf``     explicit  scipy ``BDF`` (NDF orders 1-5), exact dF/dx
``scipy_lsoda``   explicit  scipy ``LSODA`` (ODEPACK, Adams/BDF switching), exact dF/dx
``scipy_rk23``    explicit  scipy ``RK23``: the Bogacki-Shampine 3(2) pair of MATLAB's
                            ``ode23`` (paper 000's "correct result": ode23 at MATLAB's
                            defaults, rtol 1e-3, atol 1e-6); no Jacobian
``scipy_rk45``    explicit  scipy ``RK45``: Dormand-Prince 5(4) (MATLAB's ``ode45``)
``scipy_dop853``  explicit  scipy ``DOP853``: Dormand-Prince 8(5,3)
================  ========  ==============================================================

The explicit Runge-Kutta pairs take steps bounded by stability, not accuracy, on a stiff
model (paper 000: ode23 averaged ~2 us on DAS3), so they call the right-hand side millions
of times: they call it compiled (the explicit form's ``rhs`` kernel, :mod:`formulations.kernels.library`)
where a C compiler runs, else on CasADi's VM (the same function; ``rhs`` in the params says
which). ``mean_step_s`` is the span over the steps taken.

Each runs segment by segment between the excitation's kinks (no step straddles one) and
is read at the certified reference's grid: SUNDIALS returns its own interpolant there
(output times are ``tout``), scipy its dense output. Tolerances: ``rtol`` from the sweep,
``atol = rtol`` (the atol rule: every state of the built-in models is of order one — angles
in rad, velocities in rad/s, activations, normalised fibre lengths and tendon forces).

Per run: RMS and max angle error (deg) at the grid, CPU per simulated second, steps,
rejected steps (SUNDIALS: error-test plus Newton-convergence failures; scipy does not count
them: None), right-hand-side / residual evaluations, Jacobian evaluations, factorisations
and linear solves (SUNDIALS: Newton iterations; scipy: LU factorisations only), and the
smallest step (scipy: from its step loop; SUNDIALS does not report it through CasADi:
None, with its first step ``first_step_s``). A solver that stops (too many steps, step
size underflow, repeated error-test failures) is ``not_converged`` with the solver's
message, one over ``time_limit`` ``timeout``, an exception ``failed``.

A SUNDIALS call cannot be interrupted, and one segment can take minutes (IDAS at rtol
1e-10 on chain_n4_m2 ran for over 9 minutes against a 60 s limit, measured): with a
``time_limit`` a SUNDIALS run goes in a forked child process, killed at twice the limit
plus 30 s of wall time and recorded ``timeout`` (its partial states are lost; the CPU
figures of a finished run are the child's own).
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import scipy.integrate as si

from mskbench.formulations.forms.consistent import consistent_state_derivative
from mskbench.formulations.kernels.library import KernelUnavailable, form_kernels
from mskbench.formulations.kernels.numeric import NumericFunction
from mskbench.formulations.model.scenario import Scenario
from mskbench.reference.certified import (grid_in, reference_grid, segment_outputs, segment_params, segments,
    sundials_dae, sundials_solve)

from .bounded import run_bounded



@dataclass(frozen=True)
class AdaptiveMethod:
    name: str
    form_kind: str
    library: str
    description: str
    jacobian: str


ADAPTIVE_METHODS = {m.name: m for m in (
    AdaptiveMethod("cvodes_bdf", "explicit", "sundials", "CVODES BDF 1-5, Newton", "exact (CasADi)"),
    AdaptiveMethod("cvodes_adams", "explicit", "sundials", "CVODES Adams-Moulton 1-12, functional iteration",
                   "none (fixed-point iteration)"),
    AdaptiveMethod("idas", "implicit", "sundials", "IDAS BDF 1-5 on f(x, xdot, u) = 0", "exact (CasADi)"),
    AdaptiveMethod("scipy_radau", "explicit", "scipy", "Radau IIA order 5", "exact (CasADi)"),
    AdaptiveMethod("scipy_bdf", "explicit", "scipy", "NDF/BDF 1-5", "exact (CasADi)"),
    AdaptiveMethod("scipy_lsoda", "explicit", "scipy", "LSODA Adams/BDF switching", "exact (CasADi, dense)"),
    AdaptiveMethod("scipy_rk23", "explicit", "scipy", "RK23 Bogacki-Shampine 3(2) (MATLAB ode23)", "none"),
    AdaptiveMethod("scipy_rk45", "explicit", "scipy", "RK45 Dormand-Prince 5(4) (MATLAB ode45)", "none"),
    AdaptiveMethod("scipy_dop853", "explicit", "scipy", "DOP853 Dormand-Prince 8(5,3)", "none"),
)}

#: The scipy classes by method name, and which of them take the Jacobian.
SCIPY_CLASSES = {"scipy_radau": si.Radau, "scipy_bdf": si.BDF, "scipy_lsoda": si.LSODA,
                 "scipy_rk23": si.RK23, "scipy_rk45": si.RK45, "scipy_dop853": si.DOP853}
EXPLICIT_RK = ("scipy_rk23", "scipy_rk45", "scipy_dop853")
#: MATLAB's default tolerances (odeset: RelTol 1e-3, AbsTol 1e-6): paper 000's ode23 run.
MATLAB_DEFAULTS = {"rtol": 1e-3, "atol": 1e-6}

#: The tolerance sweep, rtol (atol = rtol).
TOLERANCES = tuple(10.0 ** -k for k in range(2, 11))


@dataclass
class AdaptiveResult:
    t: np.ndarray
    x: np.ndarray
    status: str = "ok"
    message: str = ""
    cpu_s: float = 0.0
    stats: dict = field(default_factory=dict)


def _add(stats, **kw):
    for k, v in kw.items():
        stats[k] = stats.get(k, 0) + v


def fast_rhs(form):
    """(xdot(x, u), "compiled" or "vm"): the explicit form's right-hand side compiled where a C
    compiler runs (its ``rhs`` kernel through ``casadi.external``), else the VM's."""
    try:
        fn = NumericFunction(form_kernels(form)["rhs"].function)
    except (KernelUnavailable, OSError, RuntimeError):
        return form.state_derivative, "vm"
    return (lambda x, u: fn(x, u)[0]), "compiled"


def _scipy(form, scenario, method, rtol, atol, grid, time_limit):
    cls = SCIPY_CLASSES[method]
    sched = scenario.excitation
    x = np.asarray(scenario.initial_state, float)
    out = np.full((grid.size, x.size), np.nan)
    out[0] = x
    stats = {"n_steps": 0, "n_rhs": 0, "n_jac": 0, "n_factorizations": 0, "min_step_s": math.inf}
    rhs, stats["rhs"] = fast_rhs(form) if method in EXPLICIT_RK else (form.state_derivative, "vm")
    jac = {} if method in EXPLICIT_RK else {"jac": lambda t, y: form.state_jacobian(y, sched(t))[1]}
    start = time.process_time()
    row = 1
    for t0, t1 in segments(scenario):
        solver = cls(lambda t, y: rhs(y, sched(t)), t0, x, t1, rtol=rtol, atol=atol, **jac)
        pts = grid_in(grid, t0, t1)
        k = 0
        while solver.status == "running":
            message = solver.step()
            if solver.status == "failed":
                _add(stats, **_counts(solver))
                return AdaptiveResult(grid, out, "not_converged",
                                      f"{method} stopped at t = {solver.t:.6g} s: {message}",
                                      time.process_time() - start, stats)
            stats["n_steps"] += 1
            if solver.t > solver.t_old:
                stats["min_step_s"] = min(stats["min_step_s"], solver.t - solver.t_old)
            j = k
            while j < pts.size and pts[j] <= solver.t + 1e-12:
                j += 1
            if j > k:
                out[row + k:row + j] = solver.dense_output()(pts[k:j]).T
                k = j
            if time_limit is not None and time.process_time() - start > time_limit:
                _add(stats, **_counts(solver))
                return AdaptiveResult(grid, out, "timeout", f"over the {time_limit:g} s time limit at "
                                      f"t = {solver.t:.6g} s", time.process_time() - start, stats)
        _add(stats, **_counts(solver))
        row += pts.size
        x = solver.y
    stats["n_linear_solves"] = None  # scipy counts LU factorisations, not the solves with them
    stats["n_rejected"] = None
    stats["mean_step_s"] = scenario.duration / max(stats["n_steps"], 1)
    return AdaptiveResult(grid, out, "ok", "", time.process_time() - start, stats)


def _counts(solver) -> dict:
    """A scipy solver's evaluation counts (the explicit pairs have no Jacobian or LU)."""
    return {"n_rhs": solver.nfev, "n_jac": getattr(solver, "njev", 0), "n_factorizations": getattr(solver, "nlu", 0)}


#: IDAS's first step: never below this many times max(1, |t0|) (a first step of 5e-19 s
#: left van der Pol's Newton iteration unable to converge at rtol 1e-10, atol 1e-16).
FIRST_STEP_FLOOR = 1e-14


def idas_first_step(x, xdot, rtol: float, atol: float, t0: float, t1: float) -> float:
    """The first step IDAS takes on a segment from state ``x`` with derivative ``xdot``:
    a hundredth of the time the fastest component takes to move by its own tolerance
    (rtol |x_i| + atol), at most a thousandth of the segment and at least
    :data:`FIRST_STEP_FLOOR` max(1, |t0|). Left to IDAS's own estimate, at atol = rtol x 1e-6
    IDAS failed its error test at t = 0 on VDPOL, HIRES, OREGO and ROBER of the Bari test
    set (down to h = 6e-10 on VDPOL), where CVODES-BDF and scipy's BDF and Radau solved
    them (measured, docs/results/2026-12-24-verdicts-under-load.md)."""
    x, xdot = np.asarray(x, float), np.asarray(xdot, float)
    rate = np.abs(xdot)
    moving = rate > 0
    h = 0.01 * float(np.min((rtol * np.abs(x[moving]) + atol) / rate[moving])) if moving.any() else math.inf
    return float(max(FIRST_STEP_FLOOR * max(1.0, abs(t0)), min(h, 1e-3 * (t1 - t0))))


def _sundials(form, scenario, method, rtol, atol, grid, time_limit):
    n = form.n_states
    plugin = "idas" if method == "idas" else "cvodes"
    dae = sundials_dae(form, plugin)
    # SUNDIALS' step cap counts steps between two output times (1 ms apart on the reference
    # grid): 2e4 is 25x what CVODES-Adams takes on stiff_arm (about 750 per ms, measured), and
    # ends a solve that cannot progress within seconds (the time limit is checked between
    # segments here; inside a segment solve_adaptive's forked child enforces it).
    opts = {"abstol": atol, "reltol": rtol, "max_num_steps": 20000}
    if method == "idas":
        # Each segment starts from xdot solved by Newton (consistent_state_derivative), polished
        # by IDACalcIC: without it IDAS failed its error test at rtol 1e-9 and 1e-10 on kick
        # (measured); where IDACalcIC itself fails (IDA_LINESEARCH_FAIL on stiff_arm at 1e-4)
        # the segment is solved again from the Newton xdot alone (``calc_ic_fallbacks``).
        opts["calc_ic"] = True
        opts["suppress_algebraic"] = True
    elif method == "cvodes_adams":
        opts.update(linear_multistep_method="adams", nonlinear_solver_iteration="functional")
    sched = scenario.excitation
    xa = np.asarray(scenario.initial_state, float)
    out = np.full((grid.size, n), np.nan)
    out[0] = xa
    stats = {"n_steps": 0, "n_rhs": 0, "n_jac": 0, "n_factorizations": 0, "n_linear_solves": 0,
             "n_rejected": 0}
    # The integrators are built before the clock starts: CPU is the solves'. IDAS's are
    # built per segment once its first step is known (idas_first_step, from the segment's
    # start), their construction timed apart and left out.
    pieces = []
    for t0, t1 in segments(scenario):
        pts = grid_in(grid, t0, t1)
        tout = segment_outputs(pts, t1)
        F = ca.integrator(method, plugin, dae, t0, tout, opts) if method != "idas" else None
        pieces.append((t0, t1, sched(t0), segment_params(scenario, t0, t1), pts, F, tout))
    start = time.process_time()
    building = 0.0
    row = 1
    for t0, t1, ua, params, pts, F, tout in pieces:
        args = {"x0": xa, "p": params}
        fallback = None
        if method == "idas":
            args["z0"], info = consistent_state_derivative(form, xa, ua)
            if not info["converged"]:
                return AdaptiveResult(grid, out, "failed", f"no consistent xdot at t = {t0:g} s (residual "
                                      f"{info['residual']:.3g})", time.process_time() - start - building, stats)
            b0 = time.process_time()
            seg = dict(opts, step0=idas_first_step(xa, args["z0"], rtol, atol, t0, t1))
            F = ca.integrator(method, plugin, dae, t0, tout, seg)
            G = ca.integrator(method, plugin, dae, t0, tout, dict(seg, calc_ic=False))
            fallback = lambda G=G: G  # noqa: E731
            building += time.process_time() - b0
        res, message, F, fell_back = sundials_solve(F, args, fallback)
        if fell_back:
            stats["calc_ic_fallbacks"] = stats.get("calc_ic_fallbacks", 0) + 1
        s = F.stats()
        _add(stats, n_steps=int(s.get("nsteps", 0)), n_rhs=int(s.get("nfevals", 0)),
             n_jac=int(s.get("n_call_jacF", 0)), n_factorizations=int(s.get("nlinsetups", 0)),
             n_linear_solves=int(s.get("nniters", 0)),
             n_rejected=int(s.get("netfails", 0)) + int(s.get("nncfails", 0)))
        stats.setdefault("first_step_s", float(s.get("hinused", math.nan)))
        if res is None:
            return AdaptiveResult(grid, out, "not_converged",
                                  f"{method} stopped on [{t0:g}, {t1:g}] s: {message}",
                                  time.process_time() - start - building, stats)
        xf = np.asarray(res["xf"]).T
        out[row:row + pts.size] = xf[:pts.size]
        row += pts.size
        xa = xf[-1]
        # Checked before the next segment: a run that reached the end is a result, however
        # long its last segment took (CVODES-Adams on stiff_arm: ~80 s, measured).
        if time_limit is not None and t1 < scenario.duration and time.process_time() - start - building > time_limit:
            return AdaptiveResult(grid, out, "timeout", f"over the {time_limit:g} s time limit at t = {t1:g} s",
                                  time.process_time() - start - building, stats)
    if method == "cvodes_adams":
        stats["n_jac"] = stats["n_factorizations"] = stats["n_linear_solves"] = 0
    stats["min_step_s"] = None  # not reported by SUNDIALS through CasADi
    stats["mean_step_s"] = scenario.duration / max(stats["n_steps"], 1)
    return AdaptiveResult(grid, out, "ok", "", time.process_time() - start - building, stats)


def solve_adaptive(form, scenario: Scenario, method: str, rtol: float, atol: float | None = None,
                   grid=None, time_limit: float | None = None) -> AdaptiveResult:
    """Integrate ``scenario`` with adaptive solver ``method`` (see module docstring).

    ``form`` must be of the method's kind (explicit for all but ``idas``); ``grid`` the
    output times (default: every 1 ms); ``atol`` defaults to ``rtol``.
    """
    if method not in ADAPTIVE_METHODS:
        raise ValueError(f"unknown adaptive method {method!r}; valid: {', '.join(ADAPTIVE_METHODS)}")
    kind = ADAPTIVE_METHODS[method].form_kind
    if getattr(form, "kind", None) != kind:
        raise ValueError(f"adaptive method {method!r} needs the {kind} form, got a {getattr(form, 'kind', None)} one")
    if not (isinstance(rtol, float) and math.isfinite(rtol) and rtol > 0):
        raise ValueError(f"rtol must be a finite number > 0, got {rtol!r}")
    atol = rtol if atol is None else atol
    if grid is None:
        grid = reference_grid(scenario.duration, 1e-3)
    grid = np.asarray(grid, float)
    run = _scipy if ADAPTIVE_METHODS[method].library == "scipy" else _sundials

    def call():
        try:
            return run(form, scenario, method, rtol, atol, grid, time_limit)
        except (ValueError, np.linalg.LinAlgError, RuntimeError, FloatingPointError) as exc:
            return AdaptiveResult(grid, np.full((grid.size, form.n_states), np.nan), "failed",
                                  f"{type(exc).__name__}: {exc}")

    if run is _scipy or time_limit is None or not hasattr(os, "fork"):
        return call()  # scipy's step loop checks the limit itself
    # A finished segment past the limit still counts (above), so the kill waits longer.
    wall = 2 * time_limit + 30.0
    res, status, message = run_bounded(call, wall, "a SUNDIALS call (which cannot be interrupted)")
    if res is None:
        return AdaptiveResult(grid, np.full((grid.size, form.n_states), np.nan), status, message)
    return res
