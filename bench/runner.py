"""Run sweeps of cases, turn every outcome into result rows, commit each case as it finishes.

A :class:`Case` is one fixed-step simulation (problem, form, method, step); a
:class:`Sweep` is the same (problem, form, method) over a list of steps, followed by a
summary case (``max_stable_step_s``, the step needed for 0.1 deg RMS). Nothing here
raises for a numerical outcome: divergence, Newton failure, an uncertified or failed
reference and even an unexpected exception become rows with a status and a message.

Definitions (also in the README)
--------------------------------
- Errors are joint-angle errors against the run's certified reference, over the whole
  scenario, at the method's own output times t_k = k h. Where h divides the reference
  grid step (or is a multiple of it) only the coinciding points are used (the stored
  values are exact there); otherwise the reference is interpolated (cubic Hermite).
- ``stable`` = 1 when the run stayed bounded (no divergence) *and* its largest angle
  error stayed below :data:`ERROR_CEILING_DEG`; a run that stays bounded but wanders off
  the solution by more than that is not a usable simulation. For the native MuJoCo
  variant (another muscle model, whose distance to the reference is model-form error)
  stable means bounded.
- ``max_stable_step_s`` = the largest swept step such that it and every smaller swept
  step are stable.
- ``step_for_0p1deg_s`` (``step_for_1deg_s``) = the step at which RMS error reaches
  0.1 deg (1 deg), interpolated log-log between the two bracketing stable steps;
  ``cpu_per_sim_s_at_0p1deg`` (``..._1deg``) = CPU seconds per simulated second there
  (cpu_s_per_step interpolated log-log alike, over the step): below 0.1 is ten times
  faster than real time. For the native MuJoCo variant these use its *integration* error
  (``rms_integration_error_deg``, against the native model's own converged solution,
  :mod:`bench.native_reference`), so every form is compared at the same integration error.
- ``cpu_s_per_step`` = median of at least :data:`MIN_SAMPLES` samples of process time
  per step, each lasting at least :data:`SAMPLE_CPU_S` (the full run, if that long, then
  the scenario's first steps, as many as last that long, repeated within a sample while
  the scenario is shorter); the raw
  samples are stored with it; ``realtime_factor`` = h / that. The stepping loop
  alone: initialisation and kernel compilation are not in it.
- ``kernel_s_per_step`` = the kernels a step called (model evaluations, LU
  factorisations, solves, ``mj_step``), each costed alone (:mod:`bench.methods.overhead`);
  ``harness_overhead`` = cpu_s_per_step / kernel_s_per_step - 1.
- Every case records the ``backend`` it ran on (``compiled`` or ``vm``) in its params;
  each (problem, form) run on the compiled backend has a ``.../kernels`` case with the
  compile time of its kernels, apart from any run time.
"""

from __future__ import annotations

import math
import os
import statistics
import time
import traceback
from dataclasses import dataclass, field, replace

import numpy as np

from formulations import cached_form, get_problem
from formulations.problems import default_scenario, scenario_duration
from reference import ReferenceCache, ReferenceSettings, certified_reference

from .methods import METHODS, check_step, overhead, simulate
from .store import ResultRow

#: Method name of the reference "case" recorded with every run that needs one.
REFERENCE_METHOD = "certified_reference"
#: Most fixed steps one case may take (``simulate --step`` refuses smaller steps): at the
#: cheapest step measured here (about 3 us on the built-in problems) that is 5 minutes of
#: CPU; the suites' smallest steps need at most 4e6 (stiff_arm, 1 us over 4 s).
MAX_STEPS = 1e8
#: Largest angle error (deg) a bounded run may have and still count as stable.
ERROR_CEILING_DEG = 10.0
#: RMS error (deg) whose step size every sweep reports.
TARGET_RMS_DEG = 0.1
#: RMS errors (deg) every sweep summary reports the step and CPU per simulated second at.
TARGETS = ((TARGET_RMS_DEG, "0p1deg"), (1.0, "1deg"))
#: Shortest timing sample, CPU s, and fewest samples per case (see _timing_repeats);
#: asv's defaults are 10 ms and 2-10 samples.
SAMPLE_CPU_S = 0.02
MIN_SAMPLES = 3


@dataclass(frozen=True)
class Case:
    """One fixed-step simulation: ``problem`` in ``form`` with ``method`` at ``step`` (s)."""

    problem: str
    form: str
    method: str
    step: float
    scenario: str | None = None
    time_limit: float | None = 600.0
    repeats: int = 1
    timing_steps: int = 2000
    variant: str | None = None
    backend: str | None = None

    @property
    def form_label(self) -> str:
        return self.form if self.variant is None else f"{self.form}-{self.variant}"

    @property
    def case_id(self) -> str:
        return f"{self.problem}/{self.scenario_name}/{self.form_label}/{self.method}/h={self.step:g}"

    @property
    def params(self) -> dict:
        p = {"step_s": self.step, "scenario": self.scenario_name, "repeats": self.repeats}
        if self.variant is not None:
            p["variant"] = self.variant
        if self.backend is not None:
            p["backend"] = self.backend
        return p

    @property
    def scenario_name(self) -> str:
        return self.scenario or default_scenario(self.problem)


@dataclass(frozen=True)
class Sweep:
    """A (problem, form, method) over a set of fixed steps."""

    problem: str
    form: str
    method: str
    steps: tuple
    scenario: str | None = None
    repeats: int = 1
    time_limit: float | None = 600.0
    variant: str | None = None
    backend: str | None = None

    def __post_init__(self):
        if self.backend is not None:
            from .methods import check_backend

            check_backend(self.backend)
        if self.form == "mujoco":
            from formulations.mujoco_form import VARIANTS

            if self.variant not in VARIANTS:
                raise ValueError(f"sweep {self.problem}/{self.method}: the mujoco form needs a "
                                 f"variant, one of {', '.join(VARIANTS)}; got {self.variant!r}")
        elif self.variant is not None:
            raise ValueError(f"form {self.form!r} has no variants")
        if len(self.steps) == 0:
            raise ValueError(f"sweep {self.problem}/{self.form}/{self.method}: the step list is "
                             f"empty; give at least one step in s")
        for h in self.steps:
            check_step(h)
        cls = METHODS.get(self.method)
        if cls is None:
            raise ValueError(f"unknown method {self.method!r}; valid methods: {', '.join(METHODS)}")
        if cls.form_kind != self.form:
            fitting = [n for n, c in METHODS.items() if c.form_kind == self.form]
            raise ValueError(f"method {self.method!r} integrates the {cls.form_kind} form, not the "
                             f"{self.form} form; methods for the {self.form} form: {', '.join(fitting)}")
        duration = scenario_duration(self.problem, self.scenario)
        too_long = [h for h in self.steps if h > duration]
        if too_long:
            raise ValueError(f"sweep {self.problem}/{self.method}: steps {too_long} s are longer "
                             f"than the scenario ({duration} s)")

    def cases(self) -> list[Case]:
        return [Case(self.problem, self.form, self.method, float(h), self.scenario,
                     self.time_limit, self.repeats, variant=self.variant, backend=self.backend)
                for h in sorted(self.steps)]

    @property
    def summary_id(self) -> str:
        sc = self.scenario or default_scenario(self.problem)
        label = self.form if self.variant is None else f"{self.form}-{self.variant}"
        return f"{self.problem}/{sc}/{label}/{self.method}/summary"


@dataclass
class RunContext:
    """What cases of one run share: certified references (in memory and on disk)."""

    cache: ReferenceCache | None = None
    settings: ReferenceSettings = field(default_factory=ReferenceSettings)
    references: dict = field(default_factory=dict)


def _reference_rows(problem: str, scenario: str, ref) -> list[ResultRow]:
    status = "ok" if ref.success else "failed"
    base = dict(case_id=f"{problem}/{scenario}/reference", problem=problem, form="explicit+implicit",
                method=REFERENCE_METHOD,
                params={"scenario": scenario, "primary": ref.primary, "secondary": ref.secondary,
                        "rtol": ref.settings.rtol, "atol": ref.settings.atol,
                        "grid_step_s": ref.settings.grid_step,
                        "tolerance_deg": math.degrees(ref.settings.tolerance_rad),
                        "tolerance_rel": ref.settings.tolerance_rel,
                        "from_cache": ref.from_cache, "key": ref.key[:16]},
                status=status, message=ref.message, kind="reference")
    rows = [ResultRow(metric="ref_agreement_deg",
                      value=ref.agreement_deg if math.isfinite(ref.agreement_deg) else None,
                      unit="deg", **base),
            ResultRow(metric="certified", value=float(ref.certified), unit="1", **base)]
    for solver, cpu in ref.cpu_s.items():
        rows.append(ResultRow(metric=f"cpu_s_{solver}", value=cpu, unit="s", **base))
    return rows


def study_context(cache_dir: str | None) -> RunContext:
    """The run's references for a study: the disk cache beside the studies' input cache
    (``DIR/references`` next to ``DIR/redundancy_inputs``, as :mod:`bench.cli` lays a run out)."""
    return RunContext(cache=ReferenceCache(os.path.join(os.path.dirname(cache_dir), "references"))
                      if cache_dir else None)


def reference_for(problem: str, scenario: str, ctx: RunContext) -> tuple[object, list[ResultRow]]:
    """The run's certified reference for (problem, scenario); rows the first time."""
    key = (problem, scenario)
    if key in ctx.references:
        return ctx.references[key], []
    p = get_problem(problem)
    ref = certified_reference(p.scenario(scenario), explicit=cached_form(problem, "explicit"),
                              implicit=cached_form(problem, "implicit"), settings=ctx.settings,
                              cache=ctx.cache)
    ctx.references[key] = ref
    return ref, _reference_rows(problem, scenario, ref)


def warm_reference(kind: str, problem: str, scenario: str, refs_dir: str, backend=None) -> bool:
    """Compute (problem, scenario)'s certified reference (``kind`` ``certified``) or the
    native variant's own (``native``) into the disk cache ``refs_dir``: what
    :func:`bench.cli._references_in_parallel` runs in each process. True if certified."""
    ctx = RunContext(cache=ReferenceCache(refs_dir))
    if kind == "native":
        ref, _ = native_reference_for(problem, scenario, ctx, backend)
    else:
        ref, _ = reference_for(problem, scenario, ctx)
    return bool(ref.certified)


def native_reference_for(problem: str, scenario: str, ctx: RunContext, backend=None):
    """The native MuJoCo variant's own converged solution (:mod:`bench.native_reference`);
    rows the first time."""
    from .native_reference import NATIVE_REFERENCE_METHOD, native_reference

    key = ("native", problem, scenario)
    if key in ctx.references:
        return ctx.references[key], []
    ref = native_reference(problem, scenario, ctx.settings, ctx.cache, backend=backend)
    ctx.references[key] = ref
    rows = _reference_rows(problem, scenario, ref)
    for r in rows:
        r.case_id = f"{problem}/{scenario}/native_reference"
        r.form, r.method, r.kind = "mujoco-native", NATIVE_REFERENCE_METHOD, "native_reference"
        r.params = dict(r.params, tolerance_deg=math.degrees(ref.settings.tolerance_rad))
        r.params.pop("rtol", None)
        r.params.pop("atol", None)
    return ref, rows


def angle_errors_deg(result, ref) -> tuple[float, float]:
    """RMS and max |error| of the joint angles of ``result`` against ``ref``, deg.

    With a certified reference, only output times on its grid are used when there are
    at least two (exact stored values); otherwise the reference is interpolated.
    """
    t, x = result.t, result.x
    settings = getattr(ref, "settings", None)
    if settings is not None:
        ratio = t / settings.grid_step
        on = np.abs(ratio - np.round(ratio)) < 1e-6
        if on.sum() >= 2:
            t, x = t[on], x[on]
    err = ref.angles_deg_error(t, x)
    return float(np.sqrt(np.mean(err ** 2))), float(np.max(np.abs(err)))


def _timing_repeats(case: Case, form, scenario, first) -> tuple[list, dict]:
    """CPU per step, as raw samples (:func:`bench.compare` tests them), and (for a run that
    completed) the per-kind median of the kernel costs sampled alone after each sample, so
    both sides of ``harness_overhead`` come from the same stretch of time.

    As asv times a benchmark: every sample lasts at least :data:`SAMPLE_CPU_S` (a short
    run is repeated within one sample until it does), and a case has at least
    :data:`MIN_SAMPLES` of them (or its suite's ``repeats``, if more). The full run is the
    first sample when it lasts that long; otherwise it is a warm-up (its caches and first
    calls into a library would be its timing). The others run the scenario's first steps
    (as many as last that long, at most ``timing_steps``)."""
    method = METHODS[case.method](form)
    samples, kernels = [], []
    if first.status != "ok":  # a run that stopped early times little but its start-up
        return ([first.cpu_s / first.n_steps] if first.n_steps else []), {}
    if first.n_steps and first.cpu_s >= SAMPLE_CPU_S:
        samples.append(first.cpu_s / first.n_steps)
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
        for _ in range(number):
            r = simulate(form, case.method, short, case.step, backend=first.backend, output_step=output_step)
            cpu, steps = cpu + r.cpu_s, steps + r.n_steps
            if r.status != "ok":
                break
        if not steps:
            break
        samples.append(cpu / steps)
        kernels.append(overhead.sample_kernel_costs(form, scenario, first.backend, method,
                                                    first.linear_solver or None))
    return samples, overhead.median_costs(kernels)


def kernels_case_id(problem: str, form_label: str) -> str:
    return f"{problem}/{form_label}/kernels"


def kernel_rows(problem: str, form: str, variant: str | None = None) -> list[ResultRow]:
    """Compile (or find in the cache) the kernels of one (problem, form) for the compiled
    backend: rows of its ``.../kernels`` case (``compile_s``, ``generate_s``,
    ``from_cache`` and, for the explicit and implicit forms, each kernel's cost per call
    measured alone). A form that cannot be compiled is recorded ``skipped`` with the
    reason; its cases then run on the VM and say so."""
    from formulations.kernels import KernelUnavailable, form_kernels

    label = form if variant is None else f"{form}-{variant}"
    params = {"backend": "compiled", **({"variant": variant} if variant else {})}
    base = dict(case_id=kernels_case_id(problem, label), problem=problem, form=form,
                method="compiled_kernels", kind="kernels")
    try:
        f = cached_form(problem, form, variant)
        kl = f.kernels() if form == "mujoco" else form_kernels(f)
    except KernelUnavailable as exc:
        return [ResultRow(metric="compile_s", value=None, unit="s", status="skipped",
                          message=f"its cases ran on the VM: {exc}", params=params, **base)]
    if kl.library is None:
        return [ResultRow(metric="compile_s", value=0.0, unit="s", status="ok",
                          message="nothing to compile (MuJoCo's own model)", params=params, **base)]
    params = dict(params, library=kl.library.path.name)
    msg = "from the kernel cache" if kl.from_cache else "compiled"
    rows = [ResultRow(metric=m, value=v, unit=u, status="ok", message=msg, params=params, **base)
            for m, v, u in (("compile_s", kl.compile_s, "s"), ("generate_s", kl.generate_s, "s"),
                            ("from_cache", float(kl.from_cache), "1"))]
    if form != "mujoco":
        scenario = get_problem(problem).scenario()
        if form == "implicit":  # the linear solver ``auto`` picks, measured once here for every worker
            from .methods.newton import MEASURED_SOLVERS, measured_linear_solver

            choice = measured_linear_solver(f, scenario, "compiled")
            params = dict(params, linear_solver=choice["choice"])
            rows += [ResultRow(metric=f"linear_solver_{k}_s", value=choice[f"{k}_s"], unit="s", status="ok",
                               message=f"one factorisation and solve; auto uses {choice['choice']}",
                               params=params, **base) for k in MEASURED_SOLVERS]
        for kind, cost in overhead.kernel_costs(f, scenario, "compiled").items():
            rows.append(ResultRow(metric=f"kernel_s_{kind}", value=cost, unit="s", status="ok",
                                  message="one call, measured alone", params=params, **base))
    return rows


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
        rms = mx = None
        if status == "ok" and ref.success:
            rms, mx = angle_errors_deg(res, ref)
            rows.append(ResultRow(metric="rms_error_deg", value=rms, unit="deg", **common))
            rows.append(ResultRow(metric="max_abs_error_deg", value=mx, unit="deg", **common))
        summary_rms = rms
        if case.variant == "native":  # integration error: against the native model's own solution
            native, native_rows = native_reference_for(case.problem, case.scenario_name, ctx, case.backend)
            rows += native_rows
            summary_rms = None
            if status == "ok" and native.success:
                irms, imx = angle_errors_deg(res, native)
                summary_rms = irms
                rows.append(ResultRow(metric="rms_integration_error_deg", value=irms, unit="deg", **common))
                rows.append(ResultRow(metric="max_integration_error_deg", value=imx, unit="deg", **common))
        # The native MuJoCo variant is a different model (its error is model-form error), so
        # for it stable means bounded; the error ceiling applies to integrator error only.
        ceiling = math.inf if case.variant == "native" else ERROR_CEILING_DEG
        stable = status == "ok" and mx is not None and mx <= ceiling
        if status == "ok" and mx is not None and not stable:  # bounded, off the solution
            common["message"] = (f"bounded but max error {mx:.3g} deg exceeds the "
                                 f"{ERROR_CEILING_DEG:g} deg ceiling")
            for r in rows:
                if r.case_id == case.case_id:
                    r.message = common["message"]
        rows.append(ResultRow(metric="stable", value=float(stable), unit="1", **common))
        rows.append(ResultRow(metric="cpu_s", value=res.cpu_s, unit="s", **common))
        rows.append(ResultRow(metric="n_steps", value=res.n_steps, unit="1", **common))
        samples, costs = _timing_repeats(case, form, scenario, res)
        per_step = statistics.median(samples) if samples else math.nan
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
        if METHODS[case.method].form_kind == "implicit" and res.newton_iterations:
            rows.append(ResultRow(metric="newton_iterations", value=res.newton_iterations, unit="1",
                                  **common))
        outcome = {"step": case.step, "status": status, "stable": stable, "rms": summary_rms,
                   "per_step": per_step}
    except Exception as exc:  # a bug or bad input inside one case must not end the run
        tb = traceback.format_exc(limit=4)
        rows.append(ResultRow(metric="cpu_s", value=time.process_time() - start, unit="s",
                              status="failed", message=f"{type(exc).__name__}: {exc}\n{tb}", **base))
    return rows, outcome


IMPORT_METHOD = "mjcf_import"


def import_rows(name: str) -> list[ResultRow]:
    """What the import of an imported problem made of it: sizes, preparation, muscle
    mapping, the path surrogates' held-out errors per muscle and the default scenarios
    (case ``<problem>/import``; the report's imported-models section reads it)."""
    import mujoco

    from formulations.mjcf_import import muscle_mapping

    p = get_problem(name)
    model = p.mujoco_model()
    mapping = [muscle_mapping(model, a, (f.min_length_m, f.max_length_m))
               for a, f in zip(p.actuator_ids, p.path_fits)]
    fits = [{"muscle": f.muscle, "coordinates": len(f.coordinates), "terms": len(f.exponents),
             "rms_length_mm": f.rms_length_mm, "max_length_mm": f.max_length_mm,
             "rms_moment_arm_mm": f.rms_moment_arm_mm, "max_moment_arm_mm": f.max_moment_arm_mm,
             "max_jump_mm": f.max_jump_mm}
            for f in p.path_fits]
    jumps = [{"muscle": f.muscle, "jump_mm": f.max_jump_mm,
              "tendon_slack_mm": 1e3 * a.muscle.tendon_slack_length,
              "at": {p.coupled.independent_joints[c].name: v for c, v in zip(f.coordinates, f.jump_at)}}
             for f, a in zip(p.path_fits, p.actuators) if f.discontinuous]
    params = {"source": p.source, "options": {k: getattr(p.options, k) for k in
                                               ("tendon", "weld_free_joints", "path_degree", "test_postures")},
              "preparation": list(p.preparation), "muscle_notes": list(p.muscle_notes),
              "remapped": [m["muscle"] for m in mapping if m["remapped"]],
              "scenarios": {k: p.scenario(k).description for k in p.scenarios},
              "fits": fits, "discontinuous": jumps, "mujoco": mujoco.__version__}
    base = dict(case_id=f"{name}/import", problem=name, form="mjcf", method=IMPORT_METHOD, params=params,
                status="ok", message=p.description, kind="import")
    ma = np.array([f.rms_moment_arm_mm for f in p.path_fits])
    ln = np.array([f.rms_length_mm for f in p.path_fits])
    values = [("n_states", p.n_states, "1"), ("n_dof", p.n_dof, "1"), ("n_muscles", p.n_muscles, "1"),
              ("moment_arm_rms_mm_median", float(np.median(ma)), "mm"),
              ("moment_arm_rms_mm_worst", float(ma.max()), "mm"),
              ("length_rms_mm_median", float(np.median(ln)), "mm"), ("length_rms_mm_worst", float(ln.max()), "mm"),
              ("n_remapped", float(len(params["remapped"])), "1"),
              ("n_discontinuous_paths", float(len(jumps)), "1")]
    # the import's own time (its first load in this process; a later get_problem is cached)
    values += [("load_s", p.import_s, "s"), ("fits_from_cache", float(p.fits_from_cache), "1")]
    return [ResultRow(metric=m, value=float(v), unit=u, **base) for m, v, u in values]


def unavailable_rows(sweep: Sweep, status: str, reason: str) -> list[ResultRow]:
    """Rows of a sweep whose problem cannot be loaded: one per case and its summary.

    ``status`` is ``skipped`` (external data not available) or ``failed`` (the model
    could not be imported); ``reason`` says why and what to do.
    """
    rows = [ResultRow(case_id=c.case_id, problem=c.problem, form=c.form, method=c.method,
                      params=c.params, metric="stable", value=None, unit="1", status=status,
                      message=reason, kind="case") for c in sweep.cases()]
    params = {"steps_s": list(sweep.steps), "scenario": sweep.scenario or default_scenario(sweep.problem)}
    if sweep.variant is not None:
        params["variant"] = sweep.variant
    rows.append(ResultRow(case_id=sweep.summary_id, problem=sweep.problem, form=sweep.form,
                          method=sweep.method, params=params, metric="max_stable_step_s",
                          value=None, unit="s", status=status, message=reason, kind="summary"))
    return rows


def _interp(h, h0, v0, h1, v1):
    """log-log interpolation at h between (h0, v0) and (h1, v1)."""
    if not (v0 and v1 and v0 > 0 and v1 > 0) or h1 == h0:
        return v0
    w = (math.log(h) - math.log(h0)) / (math.log(h1) - math.log(h0))
    return math.exp((1 - w) * math.log(v0) + w * math.log(v1))


def _target_rows(stable_prefix, target, metric, base) -> list[ResultRow]:
    """The step at RMS error ``target`` (deg) and the CPU per simulated second there."""
    pts = [(o["step"], o["rms"], o.get("per_step")) for o in stable_prefix
           if o["rms"] is not None and o["rms"] > 0]
    value = cost = None
    below = [p for p in pts if p[1] <= target]
    above = [p for p in pts if p[1] > target]
    if not pts:
        msg = "no stable step with an error"
    elif not below:
        msg = f"RMS error above {target:g} deg at every stable step (smallest {pts[0][0]:g} s)"
    elif not above:
        value, cost = below[-1][0], below[-1][2]
        msg = f"RMS error below {target:g} deg at every stable step: at least this step"
    else:
        (h0, e0, c0), (h1, e1, c1) = below[-1], min(above, key=lambda p: p[0])
        if h1 > h0:
            slope = (math.log(e1) - math.log(e0)) / (math.log(h1) - math.log(h0))
            value = math.exp(math.log(h0) + (math.log(target) - math.log(e0)) / slope) if slope > 0 else h0
            cost = _interp(value, h0, c0, h1, c1)
            msg = f"interpolated between {h0:g} s and {h1:g} s"
        else:
            value, cost, msg = h0, c0, "error not monotonic in step; largest step below target"
    rows = [ResultRow(metric=f"step_for_{metric}_s", value=value, unit="s",
                      status="ok" if value is not None else "not_converged", message=msg, **base)]
    if value is not None and cost is not None and math.isfinite(cost):
        # CPU seconds per simulated second at that accuracy (< 1: faster than real time)
        rows.append(ResultRow(metric=f"cpu_per_sim_s_at_{metric}", value=cost / value, unit="s/s",
                              status="ok", message=msg, **base))
    return rows


def sweep_summary(sweep: Sweep, outcomes: list[dict]) -> list[ResultRow]:
    """``max_stable_step_s``, and for each of :data:`TARGETS` the step reaching it and the
    CPU time per simulated second there, of a finished sweep."""
    outcomes = sorted(outcomes, key=lambda o: o["step"])
    params = {"steps_s": [o["step"] for o in outcomes], "scenario": sweep.scenario or default_scenario(sweep.problem),
              "error_ceiling_deg": ERROR_CEILING_DEG,
              "target_rms_deg": TARGET_RMS_DEG}
    if sweep.variant is not None:
        params["variant"] = sweep.variant
    base = dict(case_id=sweep.summary_id, problem=sweep.problem, form=sweep.form,
                method=sweep.method, params=params, kind="summary")
    rows = []
    stable_prefix = []
    # a step that timed out says nothing about stability: judged on the others, saying so
    timed_out = [o["step"] for o in outcomes if o.get("status") == "timeout"]
    judged = [o for o in outcomes if o.get("status") != "timeout"]
    for o in judged:
        if not o["stable"]:
            break
        stable_prefix.append(o)
    note = (f"; {len(timed_out)} step(s) timed out and were not judged "
            f"({', '.join(f'{h:g}' for h in timed_out)} s)" if timed_out else "")
    if stable_prefix:
        h = stable_prefix[-1]["step"]
        more = " (largest swept step)" if len(stable_prefix) == len(judged) else ""
        rows.append(ResultRow(metric="max_stable_step_s", value=h, unit="s", status="ok",
                              message=f"largest stable swept step{more}{note}", **base))
        pst = stable_prefix[-1].get("per_step")
        if pst and math.isfinite(pst):
            rows.append(ResultRow(metric="realtime_factor_at_max_stable", value=h / pst, unit="1",
                                  status="ok", message="", **base))
    else:
        rows.append(ResultRow(metric="max_stable_step_s", value=None,
                              unit="s", status="unstable" if judged else "timeout",
                              message=("no swept step was stable" if judged else "every swept step timed out") + note,
                              **base))
    for target, metric in TARGETS:
        rows += _target_rows(stable_prefix, target, metric, base)
    return rows
