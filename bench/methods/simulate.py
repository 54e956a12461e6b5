"""Drive a method over a scenario at a fixed step: :func:`simulate`, on either backend.

Backends (recorded in every result):

- ``compiled`` (the default where a C compiler runs): the form's functions as
  CasADi-generated C, the step loop in C (``driver.c``; MuJoCo: ``mujoco_loop.c`` with our
  muscles as C callbacks), returning to Python only between blocks of steps;
- ``vm``: CasADi's virtual machine and a Python step loop (the fallback; also what runs
  when a form's functions cannot be generated as C, which the result then says).

Both run the same method from the same class data and agree to rounding.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field

import numpy as np

from mskbench.formulations.kernels.compiler import compiler_available
from mskbench.formulations.kernels.library import KernelUnavailable, form_kernels

from . import compiled
from .base import StepCounters, check_step
from .linear_solver import resolve_linear_solver
from .registry import get_integrator

BACKENDS = ("compiled", "vm")

#: Simulation status and message for each step status (``{t}``, ``{k}``: failing step).
_OUTCOMES = {
    "unstable": ("unstable", "diverged at t = {t:.6g} s (step {k})"),
    "newton_not_converged": ("not_converged", "Newton did not converge at t = {t:.6g} s (step {k})"),
    "singular": ("not_converged", "singular iteration matrix at t = {t:.6g} s (step {k})"),
    "inner_not_converged": ("not_converged", "the model's inner solve (fiber velocity) did not "
                                             "converge at t = {t:.6g} s (step {k})"),
}


def default_backend() -> str:
    """``$MSKBENCH_BACKEND`` if set, else ``compiled`` where a C compiler runs, else ``vm``."""
    env = os.environ.get("MSKBENCH_BACKEND")
    if env:
        return check_backend(env)
    return "compiled" if compiler_available() else "vm"


def check_backend(backend: str) -> str:
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; valid backends: {', '.join(BACKENDS)}")
    if backend == "compiled":
        if not compiler_available():
            raise ValueError("backend 'compiled' needs a C compiler (cc, or $CC) and none runs "
                             "here; install one or use backend 'vm'")
    return backend


@dataclass
class SimulationResult:
    """A fixed-step simulation.

    Attributes
    ----------
    method : str
    step : float, s
    t : ndarray (n_t,), s
    x : ndarray (n_t, n_x); rows after a failure are absent
    status : str
        ``ok``, ``unstable``, ``not_converged`` or ``timeout``.
    message : str
    cpu_s : float
        Process time of the stepping loop alone, s (not the set-up: initialisation,
        kernel compilation or loading).
    n_steps : int
        Steps taken.
    newton_iterations : int
    backend : str
        ``compiled`` or ``vm`` (what actually ran).
    linear_solver : str
        ``dense`` or ``sparse`` (implicit methods; "" for the others).
    counters : StepCounters
        Kernel calls over the run.
    setup_cpu_s : float
        Process time of the set-up (initialisation, loading kernels; compilation shows in
        ``extra["compile_s"]`` as wall time).
    extra : dict
        Initialisation details, ``compile_s`` and ``kernels_from_cache`` (compiled), and
        ``backend_note`` when the requested backend could not be used.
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
    backend: str = "vm"
    linear_solver: str = ""
    counters: StepCounters = field(default_factory=StepCounters)
    setup_cpu_s: float = 0.0
    extra: dict = field(default_factory=dict)


def _vm_loop(integrator, excitation, h, n, x, state, time_limit, start, stride=1):
    xs = np.empty((n // stride + 1, x.size))
    xs[0] = x
    counters = StepCounters()
    k, code, timed_out = 0, "ok", False
    for k in range(1, n + 1):
        x_new, state, res = integrator.step((k - 1) * h, x, h, excitation, state)
        counters.add(res.counters)
        if res.status != "ok":
            code = res.status
            k -= 1
            break
        x = x_new
        if k % stride == 0:
            xs[k // stride] = x
        if time_limit is not None and time.process_time() - start > time_limit:
            timed_out = k < n
            break
    return xs, code, k, timed_out, counters


def _prepare_compiled(form, integrator, extra):
    """Compile or load what the compiled run needs; False (with a note) if it cannot."""
    if not compiled.has_c_loop(integrator):
        extra["backend_note"] = (f"compiled backend unavailable, ran on the VM: the {integrator.family!r} "
                                 f"family has no C step loop (driver.c has {', '.join(compiled.FAMILY_CODES)})")
        return False
    t0 = time.perf_counter()
    try:
        if form.kind == "mujoco":
            compiled.mujoco_loop_library()
            kl = form.kernels()
        else:
            compiled.driver_library()
            kl = form_kernels(form)
    except KernelUnavailable as exc:
        extra["backend_note"] = f"compiled backend unavailable, ran on the VM: {exc}"
        return False
    extra["compile_s"] = kl.compile_s
    extra["kernels_from_cache"] = kl.from_cache
    extra["prepare_wall_s"] = time.perf_counter() - t0
    return True


def output_stride(step: float, output_step: float | None) -> int:
    """Steps between kept states: output_step / step when that is a whole number > 1, else 1."""
    if not output_step or output_step <= step:
        return 1
    r = output_step / step
    return int(round(r)) if abs(r - round(r)) < 1e-9 * r else 1


def simulate(form, method: str, scenario, step: float, *, time_limit: float | None = None,
             backend: str | None = None, linear_solver: str | None = None,
             output_step: float | None = None) -> SimulationResult:
    """Integrate ``scenario`` with ``method`` at a fixed ``step`` (s).

    The output grid is t_k = k h for k = 0 .. floor(duration / h); with ``output_step``
    a whole multiple r of h, only every r-th state is kept (t_j = j r h: long runs of
    large models need not hold every step in memory). ``time_limit`` (s of
    process time in the stepping loop) stops the run with status ``timeout``. ``backend``
    is ``compiled``, ``vm`` or None (:func:`default_backend`); ``linear_solver`` (implicit
    methods) ``dense``, ``sparse`` or ``auto``/None (the faster of the two on this form, measured
    once: :func:`~bench.methods.linear_solver.measured_linear_solver`).
    """
    h = check_step(step)
    if h > scenario.duration:
        raise ValueError(f"step {h} s is longer than the scenario ({scenario.duration} s)")
    backend = default_backend() if backend is None else check_backend(backend)
    integrator = get_integrator(method, form)
    solver = ""
    if integrator.form_kind == "implicit":
        solver = integrator.linear_solver = resolve_linear_solver(linear_solver, form, scenario, backend)
    n = int(math.floor(scenario.duration / h + 1e-9))
    stride = output_stride(h, output_step)
    x0 = np.asarray(scenario.initial_state, float)
    extra: dict = {}
    setup_start = time.process_time()
    if backend == "compiled" and not _prepare_compiled(form, integrator, extra):
        backend = "vm"
    if form.kind == "mujoco":
        form.install(backend)
    state, init = integrator.init(0.0, x0, scenario.excitation)
    extra.update(init.info)
    run = None
    if backend == "compiled" and init.status == "ok":
        run = compiled.CompiledRun(form, integrator, scenario, state, solver or "dense")
    start = time.process_time()
    setup_cpu = start - setup_start
    if init.status != "ok":
        xs, code, k, timed_out, counters = np.array([x0]), init.status, 0, False, StepCounters()
        status, message = "not_converged", init.message
    else:
        if run is not None:
            xs, code, k, timed_out, counters = run.run(h, n, x0, time_limit, start, stride)
            code = compiled.STATUS_CODES[code]
        else:
            xs, code, k, timed_out, counters = _vm_loop(integrator, scenario.excitation, h, n, x0,
                                                        state, time_limit, start, stride)
        if code != "ok":
            status, template = _OUTCOMES[code]
            message = template.format(t=(k + 1) * h, k=k + 1)
        elif timed_out:
            status, message = "timeout", f"stopped after {time_limit} s at t = {k * h:.6g} s"
        else:
            status, message = "ok", "ok"
    cpu = time.process_time() - start
    kept = k // stride + 1
    return SimulationResult(method=method, step=h, t=np.arange(kept) * (h * stride), x=xs[:kept],
                            status=status, message=message, cpu_s=cpu, n_steps=k,
                            newton_iterations=counters.newton_iterations, backend=backend,
                            linear_solver=solver, counters=counters, setup_cpu_s=setup_cpu,
                            extra=extra)
