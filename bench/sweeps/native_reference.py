"""The native MuJoCo variant's own converged solution, for its integration error.

The native variant is another model (MuJoCo's muscles, exact tendons), so its distance to
the certified reference of our forms (``rms_error_deg``) is model-form error plus
integration error. To put it beside our forms *at the same integration error* (the
scaling study, the targets of the full-size models) each native case is also measured
against the native model's own converged solution: MuJoCo's RK4 at the
largest of :data:`STEPS` whose run agrees with a run at twice the step to
:data:`TOLERANCE_RAD` over the grid (then *certified*; the fine run's error is at most
about that difference at the first order MuJoCo shows here, a tenth of the 0.1 deg a
sweep resolves).

The result is a :class:`~reference.certified.CertifiedReference` on the usual 1 ms grid,
cached beside the certified references (keyed by the compiled model, the scenario and
MuJoCo's version), and recorded as a ``.../native_reference`` case.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from dataclasses import replace

import mujoco
import numpy as np

from mskbench.formulations.catalog import cached_form, get_problem
from mskbench.formulations.model.problem import COORDINATE_UNITS
from mskbench.formulations.mujoco.imported import coupling_give, describe_give
from mskbench.reference.certified import CertifiedReference, ReferenceSettings, _kinds, _shown

from ..methods import simulate

#: Method name of the native reference "case".
NATIVE_REFERENCE_METHOD = "native_reference"
#: RK4 steps tried, largest first, s.
STEPS = (1e-5, 5e-6, 2e-6, 1e-6)
#: Certification threshold of |q_h - q_2h|, rad: 0.01 deg, a tenth of the 0.1 deg the
#: sweeps resolve. MuJoCo's RK4 converges slowly on its own models (measured on
#: ``chain_n4_m2``, constant excitation: |q_h - q_2h| 9.97e-6, 7.27e-6, 5.64e-6 rad at
#: h = 20, 10, 5 us, order about 0.4: its constraint solver enforcing the joint limits is
#: not smooth), so a tighter threshold costs far more steps: at 1e-3 deg ``chain_n8_m4``
#: needed 1 us (69 s of CPU for a 1 s scenario) where 0.01 deg takes 10 us (5 s).
TOLERANCE_RAD = math.radians(1e-2)
#: CPU seconds one native reference may spend on its RK4 runs. Each run's cost is foretold
#: from the last (cost ~ 1/h); a run that would overrun the budget is not started, and the
#: finest pair run so far becomes the reference, *not certified*, saying so (MyoSuite's
#: arm at 10 us steps takes about 400 s per simulated 4 s: refining to 1 us would take over
#: an hour in the run's main process).
BUDGET_S = 900.0


def _key(form, scenario, grid_step) -> str:
    opt = form.model.opt  # the methods set the integrator and step: not part of the model
    saved = (opt.integrator, opt.timestep)
    opt.integrator, opt.timestep = 0, 0.002
    try:
        buf = np.zeros(mujoco.mj_sizeModel(form.model), dtype=np.uint8)
        mujoco.mj_saveModel(form.model, None, buf)
    finally:
        opt.integrator, opt.timestep = saved
    h = hashlib.sha256(buf.tobytes())
    if form.model.neq:  # a reference of a coupled model records how its couplings give way (issue 43)
        h.update(b"coupling give 1")
    h.update(json.dumps({"duration": scenario.duration, "x0": [float(v) for v in scenario.initial_state],
                         "times": list(scenario.excitation.times),
                         "values": [list(v) for v in scenario.excitation.values],
                         "steps": STEPS, "grid": grid_step, "tol": TOLERANCE_RAD,
                         "mujoco": mujoco.__version__}, sort_keys=True).encode())
    return h.hexdigest()


def native_reference_key(problem: str, scenario_name: str, settings: ReferenceSettings | None = None) -> str:
    """The cache key :func:`native_reference` stores (problem, scenario)'s reference under."""
    settings = settings or ReferenceSettings()
    return _key(cached_form(problem, "mujoco", "native"), get_problem(problem).scenario(scenario_name),
                settings.grid_step)


def native_reference(problem: str, scenario_name: str, settings: ReferenceSettings | None = None,
                     cache=None, backend: str | None = None, time_limit: float = 3600.0,
                     budget_s: float = BUDGET_S):
    """The native variant's converged solution of ``scenario_name`` (see module docstring);
    its RK4 runs stop at ``budget_s`` CPU seconds (:data:`BUDGET_S`)."""
    settings = settings or ReferenceSettings()
    form = cached_form(problem, "mujoco", "native")
    scenario = get_problem(problem).scenario(scenario_name)
    key = _key(form, scenario, settings.grid_step)
    if cache is not None:
        ref = cache.load(key)
        if ref is not None:
            return ref
    cpu, runs, message, done = {}, None, "", {}
    over_budget = ""

    def affordable(*steps) -> bool:
        nonlocal over_budget
        if not cpu:
            return True
        h_last, c_last = min((float(k[4:]), v) for k, v in cpu.items())
        need = sum(c_last * h_last / h for h in steps if h not in done)
        if sum(cpu.values()) + need > budget_s:
            over_budget = (f"; refining stopped: RK4 at {min(steps):g} s would take about {need:.0f} s "
                           f"more CPU, beyond the {budget_s:g} s budget")
            return False
        return True

    def run(h):
        if h not in done:
            t0 = time.process_time()
            done[h] = simulate(form, "mujoco_rk4", scenario, h, backend=backend,
                               output_step=settings.grid_step, time_limit=time_limit)
            cpu[f"rk4_{h:g}"] = time.process_time() - t0
        return done[h]

    idx = list(form.angle_indices)
    for h in STEPS:  # the largest step whose run agrees with the run at twice it
        if not affordable(h, 2 * h):
            break
        fine = run(h)
        if fine.status != "ok":
            message = f"RK4 at {h:g} s: {fine.status} ({fine.message})"
            continue
        coarse = run(2 * h)
        runs = (h, fine, coarse)
        if (coarse.status == "ok" and coarse.t.size == fine.t.size
                and np.max(np.abs(fine.x[:, idx] - coarse.x[:, idx])) <= TOLERANCE_RAD):
            break
    if runs is None:
        t = np.array([0.0])
        x = np.asarray(scenario.initial_state, float)[None, :]
        ref = CertifiedReference(problem, scenario_name, t, x, np.zeros_like(x), tuple(idx), False,
                                 math.inf, "mujoco_rk4", "mujoco_rk4", cpu, settings,
                                 f"no native reference: {message}{over_budget}", key, success=False)
    else:
        h, fine, coarse = runs
        ok = coarse.status == "ok" and coarse.t.size == fine.t.size
        agree = float(np.max(np.abs(fine.x[:, idx] - coarse.x[:, idx]))) if ok else math.inf
        certified = ok and agree <= TOLERANCE_RAD
        xdot = np.gradient(fine.x, fine.t, axis=0)
        # rotations in deg, translations (slide joints) in mm, each of its kind
        diff = np.abs(fine.x[:, idx] - coarse.x[:, idx]) if ok else None
        by_kind = {}
        if ok:
            kinds = _kinds(form, idx)
            for kind in COORDINATE_UNITS:
                cols = [i for i, k in enumerate(kinds) if k == kind]
                if cols:
                    by_kind[kind] = float(np.max(diff[:, cols]))
        shown = _shown(diff, form, idx) if ok else ""
        ref = CertifiedReference(
            problem, scenario_name, fine.t, fine.x, xdot, tuple(idx), certified, agree,
            f"mujoco_rk4 h={h:g}", f"mujoco_rk4 h={2 * h:g}", cpu,
            ReferenceSettings(grid_step=settings.grid_step, tolerance_rad=TOLERANCE_RAD),
            (f"certified: native RK4 at {h:g} s and {2 * h:g} s agree to {shown}"
             if certified else f"NOT certified: native RK4 at {h:g} s and {2 * h:g} s "
             + (f"differ by {shown}" if ok else f"(coarse run {coarse.status})")
             + over_budget),
            key, agreement_by_kind=by_kind)
        # MuJoCo's soft couplings: how far the coupled joints give way in this run (the forms
        # hold them exactly), measured at the same step in this process
        give = coupling_give(form, scenario, h)
        if give:
            ref = replace(ref, coupling_give={k: list(v) if isinstance(v, tuple) else v for k, v in give.items()},
                          message=f"{ref.message}; {describe_give(give)}")
    if cache is not None:
        cache.store(ref)
    return ref
