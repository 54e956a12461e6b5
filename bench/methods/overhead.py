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
kernels). These machines have slow spells lasting from milliseconds to seconds, so a case
samples its kernels alone *between* its own timing repeats (:func:`sample_kernel_costs`,
about :data:`SAMPLE_S` per kernel kind) and uses the medians of both: the two sides of
the ratio come from the same stretch of time. :func:`kernel_costs` (median of
:data:`REPEATS` samples, cached per process) is the figure for tables of kernel costs.
"""

from __future__ import annotations

import ctypes
import statistics
import time

import mujoco
import numpy as np

from mskbench.formulations.forms.consistent import consistent_state_derivative

from . import compiled
from .base import StepCounters
from .lu import lu_solve
from .newton import factorize

#: The linear solvers whose factorisations and solves can be timed (``auto`` is resolved
#: before: :func:`bench.methods.linear_solver.resolve_linear_solver`).
TIMED_SOLVERS = ("dense", "sparse", "schur")

REPEATS = 9
#: CPU time of one sample of one kernel kind, s.
SAMPLE_S = 2e-3
#: driver.c's COUNTER_* codes for msk_time_kernel.
_C_KINDS = {"rhs": 0, "jacobians": 1, "residual": 2, "factorizations": 3, "linear_solves": 4}
#: The step MuJoCo's kernel is timed at (small, so the state stays near x0), s.
MJ_TIMING_STEP = 1e-6

_TIMERS: dict = {}
_COSTS: dict = {}


class _Timer:
    """fn(reps) -> total CPU s, with the number of calls per sample calibrated once."""

    def __init__(self, fn):
        self.fn, self.reps = fn, None

    def sample(self) -> float:
        """CPU seconds per call over one sample of about SAMPLE_S."""
        if self.reps is None:
            reps = 1
            while True:
                t = self.fn(reps)
                if t >= SAMPLE_S or reps >= 1 << 22:
                    break
                reps *= 4 if t < SAMPLE_S / 8 else 2
            self.reps = reps
        return self.fn(self.reps) / self.reps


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
        xdot, _ = consistent_state_derivative(form, x, u)
    return x, xdot, u


def _timers(form, scenario, backend: str, method=None, h: float = 1e-3,
            linear_solver: str | None = None) -> dict:
    """kind -> _Timer for every kernel ``form`` offers on ``backend`` (cached per process).

    For the MuJoCo form ``method`` (a MuJoCo method instance) chooses the integrator whose
    ``mj_step`` is timed. ``h`` is the c_x of the iteration matrix timed (its value does
    not change the cost). ``linear_solver`` (implicit forms: ``dense``, ``sparse`` or
    ``schur``, resolved by the caller) is the one whose factorisations and solves are timed."""
    if form.kind == "implicit" and linear_solver not in TIMED_SOLVERS:
        raise ValueError(f"linear_solver must be one of {', '.join(TIMED_SOLVERS)} to time an implicit "
                         f"form's kernels, got {linear_solver!r} (resolve 'auto' first)")
    solver = linear_solver if form.kind == "implicit" else "dense"
    key = (id(form), scenario.name, backend, getattr(method, "mj_integrator", None), solver)
    if key not in _TIMERS:
        if form.kind == "mujoco":
            fns = {"mj_steps": _mujoco_step_timer(form, scenario, backend, method)}
        elif backend == "compiled":
            fns = _compiled_timers(form, scenario, h, solver)
        else:
            fns = _vm_timers(form, scenario, h, solver)
        _TIMERS[key] = (form, {k: _Timer(f) for k, f in fns.items()})  # form kept alive: id stays unique
    return _TIMERS[key][1]


def sample_kernel_costs(form, scenario, backend: str, method=None, linear_solver=None) -> dict:
    """One short sample of each kernel's CPU seconds per call (kind -> s)."""
    return {kind: t.sample() for kind, t in
            _timers(form, scenario, backend, method, linear_solver=linear_solver).items()}


def kernel_costs(form, scenario, backend: str, method=None, linear_solver=None, repeats=REPEATS) -> dict:
    """Median over ``repeats`` samples of each kernel's CPU seconds per call (cached)."""
    timers = _timers(form, scenario, backend, method, linear_solver=linear_solver)
    key = (id(form), scenario.name, backend, getattr(method, "mj_integrator", None), linear_solver, repeats)
    if key not in _COSTS:
        _COSTS[key] = {kind: statistics.median(t.sample() for _ in range(repeats))
                       for kind, t in timers.items()}
    return _COSTS[key]


def median_costs(samples: list) -> dict:
    """Per-kind medians of a list of :func:`sample_kernel_costs` results."""
    return {kind: statistics.median(s[kind] for s in samples) for kind in samples[0]} if samples else {}


def _compiled_timers(form, scenario, h, linear_solver="dense"):
    lib, _ = compiled.driver_library()
    cp = compiled.problem_struct(form, scenario.excitation, 1, linear_solver)
    x, xdot, u = _point(form, scenario)
    kinds = ["rhs"] if form.kind == "explicit" else ["jacobians", "residual", "factorizations",
                                                      "linear_solves"]

    def timer(code):
        def run(reps):
            return reps * lib.msk_time_kernel(ctypes.byref(cp.struct), code, x.ctypes.data,
                                              xdot.ctypes.data, u.ctypes.data, h, 1.0, reps)
        run.keep = (cp, x, xdot, u)
        return run
    return {kind: timer(_C_KINDS[kind]) for kind in kinds}


def _vm_timers(form, scenario, h, linear_solver="dense"):
    x, xdot, u = _point(form, scenario)
    if form.kind == "explicit":
        return {"rhs": _py_timer(lambda: form.state_derivative_checked(x, u))}
    f, A, B, _ = form.residual_jacobians(x, xdot, u)
    G = h * A + B
    factors = factorize(G, linear_solver, form)
    return {
        "jacobians": _py_timer(lambda: form.residual_jacobians(x, xdot, u)),
        "residual": _py_timer(lambda: form.residual_value(x, xdot, u)),
        "factorizations": _py_timer(lambda: factorize(G, linear_solver, form)),
        "linear_solves": _py_timer(lambda: lu_solve(factors, f)),
    }


def _mujoco_start(form, scenario, backend, method):
    """A function that puts the MuJoCo form at the scenario's start, on ``backend``, with
    ``method``'s integrator (if given)."""
    x0, _, u = _point(form, scenario)
    integrator = getattr(mujoco.mjtIntegrator, method.mj_integrator) if method is not None else None

    def prepare():
        form.install(backend)
        if integrator is not None:
            form.model.opt.integrator = integrator
        form.set_state(x0)
        form.set_excitation(u)
    return prepare


def _mujoco_step_timer(form, scenario, backend, method):
    prepare = _mujoco_start(form, scenario, backend, method)

    if backend == "compiled":
        lib, _ = compiled.mujoco_loop_library()

        def run(reps):
            saved = form.model.opt.timestep
            prepare()
            t = reps * lib.msk_mj_time_step(form.model._address, form.data._address,
                                            MJ_TIMING_STEP, reps)
            form.model.opt.timestep = saved
            return t
    else:
        def run(reps):
            saved = form.model.opt.timestep
            prepare()
            form.model.opt.timestep = MJ_TIMING_STEP
            t0 = time.process_time()
            for _ in range(reps):
                mujoco.mj_step(form.model, form.data)
            t = time.process_time() - t0
            form.model.opt.timestep = saved
            return t
    return run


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


#: MuJoCo's timers that :func:`mujoco_step_split` reads (msk_mj_time_split's order).
MJ_SPLIT = ("step", "forward", "position", "velocity", "actuation", "constraint", "advance")


def mujoco_step_split(form, scenario, method=None, reps: int = 2000, repeats: int = REPEATS) -> dict:
    """s per ``mj_step`` and its parts by MuJoCo's own timers (``mjcb_time`` set to the
    monotonic clock in C, ``msk_mj_time_split``), medians of ``repeats`` samples of
    ``reps`` steps of :data:`MJ_TIMING_STEP` from the scenario's start: ``step``,
    ``forward`` and its parts ``position`` (mj_fwdPosition: kinematics, tendons, inertia),
    ``velocity``, ``actuation``, ``constraint``; ``acceleration`` (mj_fwdAcceleration,
    which has no timer of its own: forward less those four); ``advance`` (the
    integrator's update); ``untimed``: CPU s per step with no timer set
    (``msk_mj_time_step``), sampled between, so the timers' own cost can be read off."""
    lib, _ = compiled.mujoco_loop_library()
    prepare = _mujoco_start(form, scenario, "compiled", method)
    out = (ctypes.c_double * len(MJ_SPLIT))()
    samples = []
    saved = form.model.opt.timestep
    try:
        for _ in range(repeats):
            prepare()
            lib.msk_mj_time_split(form.model._address, form.data._address, MJ_TIMING_STEP, reps, out)
            sample = dict(zip(MJ_SPLIT, map(float, out)))
            prepare()
            sample["untimed"] = lib.msk_mj_time_step(form.model._address, form.data._address, MJ_TIMING_STEP, reps)
            samples.append(sample)
    finally:
        form.model.opt.timestep = saved
    split = median_costs(samples)
    split["acceleration"] = split["forward"] - sum(split[k] for k in ("position", "velocity", "actuation",
                                                                      "constraint"))
    return split
