"""What a timing measures: kernel costs measured alone, and the harness overhead of a run.

A method's step calls kernels (:class:`~bench.methods.base.StepCounters`: model function
evaluations, LU factorisations, solves; for MuJoCo, ``mj_step`` itself). Each kernel's
cost per call is measured alone, at the scenario's initial state:

- ``compiled``: in C (``msk_time_kernel`` / ``msk_mj_time_step``), so nothing but the
  kernel is timed;
- ``vm``: through the same Python calls the VM step loop makes (CasADi's buffer API,
  scipy's ``lu_factor``/``lu_solve``, ``mujoco.mj_step`` with Python callbacks).

For a run, ``kernel_s_per_step`` = sum over kinds of (calls x cost) / steps, and

    harness_overhead = cpu_s_per_step / kernel_s_per_step - 1,

the share of a step's time spent outside the kernels (0.5: the step costs 1.5x its
kernels). Costs are the median of 5 repeats, each long enough (>= 2 ms) for the clock.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from .base import StepCounters

REPEATS = 5
MIN_REPEAT_S = 2e-3
#: driver.c's COUNTER_* codes for msk_time_kernel.
_C_KINDS = {"rhs": 0, "newton": 1, "jacobians": 2, "residual": 3, "factorizations": 4,
            "linear_solves": 5}
#: The step MuJoCo's kernel is timed at (small, so the state stays near x0), s.
MJ_TIMING_STEP = 1e-6

_CACHE: dict = {}


def _median_per_call(fn) -> float:
    """Median over REPEATS of the CPU time per call of fn(reps) -> total seconds."""
    reps = 1
    while True:
        t = fn(reps)
        if t >= MIN_REPEAT_S or reps >= 1 << 22:
            break
        reps *= 4 if t < MIN_REPEAT_S / 8 else 2
    return statistics.median([fn(reps) / reps for _ in range(REPEATS)])


def _py_timer(call):
    def run(reps):
        t0 = time.process_time()
        for _ in range(reps):
            call()
        return time.process_time() - t0
    return run


def _point(form, scenario):
    x = np.asarray(scenario.initial_state, float)
    u = np.asarray(scenario.excitation(0.0), float)
    xdot = np.zeros_like(x)
    if form.kind == "implicit":
        from formulations.consistent import consistent_state_derivative

        xdot, _ = consistent_state_derivative(form, x, u)
    return x, xdot, u


def kernel_costs(form, scenario, backend: str, method=None, h: float = 1e-3) -> dict:
    """CPU seconds per call of each kernel ``form`` offers on ``backend`` (kind -> s).

    For the MuJoCo form ``method`` (a MuJoCo method instance) chooses the integrator whose
    ``mj_step`` is timed. Cached per (form, scenario, backend, integrator) in the process.
    """
    key = (id(form), scenario.name, backend, getattr(method, "mj_integrator", None), h)
    if key in _CACHE:
        return _CACHE[key]
    if form.kind == "mujoco":
        costs = {"mj_steps": _mujoco_step_cost(form, scenario, backend, method)}
    elif backend == "compiled":
        costs = _compiled_costs(form, scenario, h)
    else:
        costs = _vm_costs(form, scenario, h)
    _CACHE[key] = costs
    return costs


def _compiled_costs(form, scenario, h):
    import ctypes

    from . import compiled

    lib, _ = compiled.driver_library()
    cp = compiled.problem_struct(form, scenario.excitation, 1)
    x, xdot, u = _point(form, scenario)
    kinds = ["rhs"] if form.kind == "explicit" else ["newton", "jacobians", "residual",
                                                      "factorizations", "linear_solves"]
    out = {}
    for kind in kinds:
        def run(reps, code=_C_KINDS[kind]):
            return reps * lib.msk_time_kernel(ctypes.byref(cp.struct), code, x.ctypes.data,
                                              xdot.ctypes.data, u.ctypes.data, h, 1.0, reps)
        out[kind] = _median_per_call(run)
    return out


def _vm_costs(form, scenario, h):
    x, xdot, u = _point(form, scenario)
    if form.kind == "explicit":
        return {"rhs": _median_per_call(_py_timer(lambda: form.state_derivative_checked(x, u)))}
    from .newton import lu_factor, lu_solve

    f, G = form.newton_system(x, xdot, u, h, 1.0)
    factors = lu_factor(G)
    return {
        "newton": _median_per_call(_py_timer(lambda: form.newton_system(x, xdot, u, h, 1.0))),
        "jacobians": _median_per_call(_py_timer(lambda: form.residual_jacobians(x, xdot, u))),
        "residual": _median_per_call(_py_timer(lambda: form.residual_value(x, xdot, u))),
        "factorizations": _median_per_call(_py_timer(lambda: lu_factor(G))),
        "linear_solves": _median_per_call(_py_timer(lambda: lu_solve(factors, f))),
    }


def _mujoco_step_cost(form, scenario, backend, method):
    import mujoco

    x0, _, u = _point(form, scenario)
    form.install(backend)
    if method is not None:
        form.model.opt.integrator = getattr(mujoco.mjtIntegrator, method.mj_integrator)
    mujoco.mj_resetData(form.model, form.data)
    saved = form.model.opt.timestep

    def reset():
        form.set_state(x0)
        form.set_excitation(u)

    if backend == "compiled":
        from . import compiled

        lib, _ = compiled.mujoco_loop_library()

        def run(reps):
            reset()
            return reps * lib.msk_mj_time_step(form.model._address, form.data._address,
                                               MJ_TIMING_STEP, reps)
    else:
        form.model.opt.timestep = MJ_TIMING_STEP

        def run(reps):
            reset()
            t0 = time.process_time()
            for _ in range(reps):
                mujoco.mj_step(form.model, form.data)
            return time.process_time() - t0
    try:
        return _median_per_call(run)
    finally:
        form.model.opt.timestep = saved


def kernel_seconds_per_step(counters: StepCounters, n_steps: int, costs: dict) -> float:
    """Kernel time a run's steps called for, per step (s)."""
    if n_steps <= 0:
        return float("nan")
    total = sum(getattr(counters, kind) * cost for kind, cost in costs.items())
    return total / n_steps


def harness_overhead(cpu_s_per_step: float, kernel_s_per_step: float) -> float:
    """cpu_s_per_step / kernel_s_per_step - 1 (see module docstring)."""
    if not (kernel_s_per_step > 0):
        return float("nan")
    return cpu_s_per_step / kernel_s_per_step - 1.0
