"""One fixed-step case run, measured and turned into rows: :func:`execute_case`.

Nothing here raises for a numerical outcome: divergence, Newton failure, an uncertified
or failed reference and even an unexpected exception become rows with a status and a
message (the definitions are in :mod:`bench.sweeps`).
"""

from __future__ import annotations

import math
import statistics
import time
import traceback
from dataclasses import replace

import numpy as np

from mskbench.formulations.catalog import cached_form, get_problem
from mskbench.formulations.model.problem import COORDINATE_UNITS

from ..methods import get_integrator, method_class, overhead, simulate
from ..results.store import ResultRow
from .calibration import calibration_samples
from .case import ERROR_CEILING_DEG, ERROR_CEILING_MM, MIN_SAMPLES, SAMPLE_CPU_S, Case
from .references import RunContext, native_reference_for, reference_for


def _on_grid(result, ref):
    """(t, x) of ``result`` at the reference's grid times when at least two are on it."""
    t, x = result.t, result.x
    settings = getattr(ref, "settings", None)
    if settings is not None:
        ratio = t / settings.grid_step
        on = np.abs(ratio - np.round(ratio)) < 1e-6
        if on.sum() >= 2:
            t, x = t[on], x[on]
    return t, x


def angle_errors_deg(result, ref) -> tuple[float, float]:
    """RMS and max |error| of the joint angles of ``result`` against ``ref``, deg (every
    coordinate taken as an angle: :func:`coordinate_errors` tells rotations from
    translations).

    With a certified reference, only output times on its grid are used when there are
    at least two (exact stored values); otherwise the reference is interpolated.
    """
    err = ref.angles_deg_error(*_on_grid(result, ref))
    return float(np.sqrt(np.mean(err ** 2))), float(np.max(np.abs(err)))


def coordinate_errors(result, ref, kinds) -> dict:
    """{kind: (RMS, max |error|)} of ``result`` against ``ref`` over the coordinates of each
    kind present: rotations in deg, translations (slide joints) in mm
    (:data:`~formulations.model.problem.COORDINATE_UNITS`).
    ``kinds`` is the problem's ``coordinate_kinds``, in the order of ``ref.angle_indices``."""
    return errors_of(compared(result, ref, kinds))


def compared(result, ref, kinds) -> tuple:
    """(t, ``result``'s coordinates, ``ref``'s, kinds) at the reference's grid times, each
    kind's columns by :data:`~formulations.model.problem.COORDINATE_UNITS` (every
    coordinate a rotation where ``kinds`` does not match ``ref.angle_indices``)."""
    t, x = _on_grid(result, ref)
    idx = list(ref.angle_indices)
    if len(kinds) != len(idx):
        kinds = ("rotation",) * len(idx)
    return t, np.asarray(x)[:, idx], ref(t)[:, idx], tuple(kinds)


def _by_kind(kinds):
    for kind, (unit, scale) in COORDINATE_UNITS.items():
        cols = [i for i, k in enumerate(kinds) if k == kind]
        if cols:
            yield kind, unit, scale, cols


def errors_of(c) -> dict:
    """:func:`coordinate_errors` of a :func:`compared` pair."""
    _, a, b, kinds = c
    out = {}
    for kind, _, scale, cols in _by_kind(kinds):
        e = scale * (a[:, cols] - b[:, cols])
        out[kind] = (float(np.sqrt(np.mean(e ** 2))), float(np.max(np.abs(e))))
    return out


def largest_difference(c, names, what=("MuJoCo's model", "the forms")) -> str:
    """Where the first of a :func:`compared` pair is farthest from the second, per kind
    of coordinate, in words: the coordinate (``names``), the time and both values (deg or
    mm), e.g. what the native model's model-form error is made of."""
    t, a, b, kinds = c
    if len(names) != a.shape[1]:
        return ""
    parts = []
    for _, unit, scale, cols in _by_kind(kinds):
        e = np.abs(a[:, cols] - b[:, cols])
        k, j = np.unravel_index(int(np.argmax(e)), e.shape)
        i = cols[j]
        parts.append(f"{names[i]} at t = {t[k]:.3f} s: {what[0]} {scale * a[k, i]:.4g} {unit}, "
                     f"{what[1]} {scale * b[k, i]:.4g} {unit}")
    return "largest at " + "; ".join(parts) if parts else ""


def error_rows(errors, prefix, common) -> list[ResultRow]:
    """Rows of :func:`coordinate_errors`' result: ``rms_{prefix}error_deg`` and
    ``max_...`` for rotations (``max_abs_error_deg`` for the plain error, as stored since
    the first schema), ``rms_{prefix}translation_error_mm`` for translations."""
    rows = []
    if "rotation" in errors:
        rms, mx = errors["rotation"]
        rows.append(ResultRow(metric=f"rms_{prefix}error_deg", value=rms, unit="deg", **common))
        rows.append(ResultRow(metric=f"max_{prefix}error_deg" if prefix else "max_abs_error_deg", value=mx,
                              unit="deg", **common))
    if "translation" in errors:
        rms, mx = errors["translation"]
        rows.append(ResultRow(metric=f"rms_{prefix}translation_error_mm", value=rms, unit="mm", **common))
        rows.append(ResultRow(metric=f"max_{prefix}translation_error_mm", value=mx, unit="mm", **common))
    return rows


def _beyond_ceiling(errors) -> str:
    """Why a bounded run is off its solution ('' if within both ceilings)."""
    out = []
    if "rotation" in errors and errors["rotation"][1] > ERROR_CEILING_DEG:
        out.append(f"max error {errors['rotation'][1]:.3g} deg exceeds the {ERROR_CEILING_DEG:g} deg ceiling")
    if "translation" in errors and errors["translation"][1] > ERROR_CEILING_MM:
        out.append(f"max translation error {errors['translation'][1]:.3g} mm exceeds the "
                   f"{ERROR_CEILING_MM:g} mm ceiling")
    return "; ".join(out)


#: The metric of the share of a CPU a case's timing samples had (process time over wall
#: time, each sample with its calibration): about 1 for a CPU-bound loop with a core to
#: itself; lower when another process (or the VM's host) took the core from it. The
#: compare does not judge timings taken with less than ``compare.SHARE_MIN`` of one.
CPU_SHARE = "timing_cpu_share"


def _share(wall0: float, cpu0: float) -> float:
    wall = time.perf_counter() - wall0
    return (time.process_time() - cpu0) / wall if wall > 0 else 1.0


def _timing_repeats(case: Case, form, scenario, first) -> tuple[list, dict, dict]:
    """CPU per step, as raw samples (:func:`bench.results.compare` tests them), and (for a run that
    completed) the per-kind median of the kernel costs sampled alone after each sample, so
    both sides of ``harness_overhead`` come from the same stretch of time.

    As asv times a benchmark: every sample lasts at least :data:`SAMPLE_CPU_S` (a short
    run is repeated within one sample until it does), and a case has at least
    :data:`MIN_SAMPLES` of them (or its suite's ``repeats``, if more). The full run is the
    first sample when it lasts that long; otherwise it is a warm-up (its caches and first
    calls into a library would be its timing). The others run the scenario's first steps
    (as many as last that long, at most ``timing_steps``). Beside each sample, one sample
    of the fixed calibration workloads (:mod:`bench.sweeps.calibration`) and the share of a
    CPU the sample had (:data:`CPU_SHARE`), returned third: {metric: samples}."""
    method = get_integrator(case.method, form)
    samples, kernels, calibration = [], [], {}
    if first.status != "ok":  # a run that stopped early times little but its start-up
        return ([first.cpu_s / first.n_steps] if first.n_steps else []), {}, {}
    if first.n_steps and first.cpu_s >= SAMPLE_CPU_S:
        samples.append(first.cpu_s / first.n_steps)
        wall, cpu = time.perf_counter(), time.process_time()
        for k, v in calibration_samples(first.backend).items():
            calibration.setdefault(k, []).append(v)
        calibration.setdefault(CPU_SHARE, []).append(_share(wall, cpu))
        kernels.append(overhead.sample_kernel_costs(form, scenario, first.backend, method,
                                                    first.linear_solver or None))
    # A sample runs the scenario's first steps, as many as last SAMPLE_CPU_S at the full
    # run's cost per step (at most timing_steps), repeated while shorter than that.
    per_step = first.cpu_s / first.n_steps if first.n_steps else 0.0
    n_short = case.timing_steps if per_step <= 0 else min(case.timing_steps, math.ceil(SAMPLE_CPU_S / per_step))
    short = replace(scenario, duration=min(scenario.duration, max(1, n_short) * case.step))
    per_run = per_step * max(1, round(short.duration / case.step))
    number = max(1, math.ceil(SAMPLE_CPU_S / per_run)) if per_run > 0 else 1
    output_step = first.t[1] - first.t[0] if first.t.size > 1 else None
    while len(samples) < max(case.repeats, MIN_SAMPLES):
        cpu = steps = 0
        wall0, cpu0 = time.perf_counter(), time.process_time()
        for _ in range(number):
            r = simulate(form, case.method, short, case.step, backend=first.backend, output_step=output_step)
            cpu, steps = cpu + r.cpu_s, steps + r.n_steps
            if r.status != "ok":
                break
        if not steps:
            break
        samples.append(cpu / steps)
        for k, v in calibration_samples(first.backend).items():  # beside each sample: the machine's speed now
            calibration.setdefault(k, []).append(v)
        calibration.setdefault(CPU_SHARE, []).append(_share(wall0, cpu0))
        kernels.append(overhead.sample_kernel_costs(form, scenario, first.backend, method,
                                                    first.linear_solver or None))
    return samples, overhead.median_costs(kernels), calibration


def execute_case(case: Case, ctx: RunContext) -> tuple[list[ResultRow], dict]:
    """Run one case; returns its rows (the reference's first if computed here) and a
    summary dict (status, step, rms, max error, stable) for the sweep summary."""
    start = time.process_time()
    rows: list[ResultRow] = []
    base = dict(case_id=case.case_id, problem=case.problem, form=case.form, method=case.method,
                params=case.params, kind="case")
    outcome = {"step": case.step, "status": "failed", "stable": False, "rms": None}
    try:
        problem = get_problem(case.problem)
        scenario = problem.scenario(case.scenario_name)
        ref, ref_rows = reference_for(case.problem, case.scenario_name, ctx)
        rows += ref_rows
        form = cached_form(case.problem, case.form, case.variant)
        res = simulate(form, case.method, scenario, case.step, time_limit=case.time_limit,
                       backend=case.backend, output_step=ctx.settings.grid_step)
        status, msg = res.status, res.message
        params = dict(case.params, reference_certified=bool(ref.certified), backend=res.backend)
        if res.linear_solver:
            params["linear_solver"] = res.linear_solver
        if res.extra.get("backend_note"):
            params["backend_note"] = res.extra["backend_note"]
        if res.n_steps:
            params["kernel_calls_per_step"] = {k: v / res.n_steps
                                               for k, v in res.counters.as_dict().items() if v}
        if not ref.certified:
            msg = f"{msg}; reference {ref.message}"
        common = dict(base, params=params, status=status, message=msg)
        kinds = problem.coordinate_kinds
        errors = coordinate_errors(res, ref, kinds) if status == "ok" and ref.success else {}
        rows += error_rows(errors, "", common)
        summary_rms = errors.get("rotation", (None,))[0]
        judged = errors
        model_form, where = [], ""  # the native variant's model-form rows, and where it is largest
        if case.variant == "native":
            # The native variant is MuJoCo's model: its distance to our forms' reference is
            # model-form error (the path surrogates', rows above); it is judged, as every
            # variant, on its own integration error, against the native model's solution.
            native, native_rows = native_reference_for(case.problem, case.scenario_name, ctx, case.backend)
            rows += native_rows
            judged = coordinate_errors(res, native, kinds) if status == "ok" and native.success else None
            summary_rms = judged.get("rotation", (None,))[0] if judged else None
            if judged:
                rows += error_rows(judged, "integration_", common)
            if native.success and ref.success:  # MuJoCo's model against ours, no integrator in it
                pair = compared(native, ref, kinds)
                model_form = error_rows(errors_of(pair), "model_form_", common)
                where = largest_difference(pair, problem.coordinate_names)
                rows += model_form
        if status == "ok" and judged is None:  # no native solution to judge it on
            stable = True
            common["message"] = f"{common['message']}; bounded (no native reference to judge its error on)"
        else:
            why = _beyond_ceiling(judged) if status == "ok" else ""
            stable = status == "ok" and bool(judged) and not why
            if why:  # bounded, off the solution
                common["message"] = f"bounded but {why}"
        told = {id(r) for r in model_form} if where else set()
        for r in rows:
            if r.case_id == case.case_id and r.kind == "case":
                r.message = where if id(r) in told else common["message"]
        rows.append(ResultRow(metric="stable", value=float(stable), unit="1", **common))
        rows.append(ResultRow(metric="cpu_s", value=res.cpu_s, unit="s", **common))
        rows.append(ResultRow(metric="n_steps", value=res.n_steps, unit="1", **common))
        samples, costs, calibration = _timing_repeats(case, form, scenario, res)
        per_step = statistics.median(samples) if samples else math.nan
        for metric, values in calibration.items():
            rows.append(ResultRow(metric=metric, value=statistics.median(values),
                                  unit="1" if metric == CPU_SHARE else "s", samples=values, **common))
        if math.isfinite(per_step):
            rows.append(ResultRow(metric="cpu_s_per_step", value=per_step, unit="s", samples=samples,
                                  **common))
            rows.append(ResultRow(metric="realtime_factor", value=case.step / per_step, unit="1",
                                  **common))
            ks = overhead.kernel_seconds_per_step(res.counters, res.n_steps, costs) if costs else math.nan
            if math.isfinite(ks) and ks > 0:
                rows.append(ResultRow(metric="kernel_s_per_step", value=ks, unit="s", **common))
                rows.append(ResultRow(metric="harness_overhead",
                                      value=overhead.harness_overhead(per_step, ks), unit="1",
                                      **common))
        if method_class(case.method).form_kind == "implicit" and res.newton_iterations:
            rows.append(ResultRow(metric="newton_iterations", value=res.newton_iterations, unit="1",
                                  **common))
        outcome = {"step": case.step, "status": status, "stable": stable, "rms": summary_rms,
                   "per_step": per_step}
    except Exception as exc:  # a bug or bad input inside one case must not end the run
        tb = traceback.format_exc(limit=4)
        rows.append(ResultRow(metric="cpu_s", value=time.process_time() - start, unit="s",
                              status="failed", message=f"{type(exc).__name__}: {exc}\n{tb}", **base))
    return rows, outcome
