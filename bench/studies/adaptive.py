"""The adaptive solvers over a tolerance sweep, beside the fixed-step methods (work-precision).

Every adaptive method of :mod:`bench.methods.adaptive` at every tolerance on each problem,
read at the certified reference's grid: RMS and max angle error, the solve's CPU time
(``cpu_s``: the median of ``repeats`` solves, each beside a calibration sample) and per
simulated second, steps, rejected steps and evaluation counts (case ``<problem>/<scenario>/<method>/rtol=<rtol>``).
"""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass

from mskbench.formulations.catalog import cached_form, default_scenario, get_problem
from mskbench.formulations.support.external import DataUnavailable

from ..methods.adaptive import ADAPTIVE_METHODS, TOLERANCES, solve_adaptive
from ..results.store import ResultRow
from ..sweeps.execute import coordinate_errors, error_rows
from ..sweeps.references import reference_for, study_context
from .base import MultiProblemStudy, calibration_rows, timed_samples


@dataclass(frozen=True)
class AdaptiveStudy(MultiProblemStudy):
    """Every adaptive method over the tolerance sweep on ``problems`` (their default or
    ``scenario``), errors against the run's certified references (case
    ``<problem>/<scenario>/<method>/rtol=<rtol>``)."""

    kind = "adaptive"  # its rows are of kind study:adaptive
    problems: tuple = ("kick", "kick_compliant", "single_mtu", "stiff_arm")
    scenario: str | None = None
    methods: tuple = tuple(ADAPTIVE_METHODS)
    tolerances: tuple = TOLERANCES
    time_limit: float = 120.0
    #: Further runs (method, rtol, atol) with their own atol, e.g. MATLAB's defaults for
    #: ode23 (``scipy_rk23``, 1e-3, 1e-6; case ``.../rtol=0.001,atol=1e-06``).
    runs: tuple = ()
    #: Solves under ``repeat_below_s`` s of CPU are timed ``repeats`` times, each beside a
    #: calibration sample (:func:`~bench.studies.base.timed_samples`): one 4 ms solve timed
    #: once moved by 1.77x between two unchanged runs (kick, scipy_dop853 at rtol 1e-2).
    repeats: int = 3
    repeat_below_s: float = 2.0

    @property
    def n_cases(self) -> int:
        return len(self.problems) * (len(self.methods) * len(self.tolerances) + len(self.runs))

    @property
    def title(self) -> str:
        return (f"adaptive solvers ({', '.join(self.methods)}) over rtol {self.tolerances[0]:g}..."
                f"{self.tolerances[-1]:g} on {', '.join(self.problems)}")

    def run(self, data_dir=None, cache_dir=None, log=print):
        ctx = study_context(cache_dir)
        for name in self.problems:
            try:
                sc_name = self.scenario or default_scenario(name)
                scenario = get_problem(name).scenario(sc_name)
                ref, _ = reference_for(name, sc_name, ctx)
            except Exception as exc:  # missing data is a skip with the reason, anything else a failure
                skipped = isinstance(exc, DataUnavailable)
                yield [ResultRow(case_id=f"{name}/adaptive", problem=name, form="explicit", method=m,
                                 params={}, metric="rms_error_deg", value=None, unit="deg",
                                 status="skipped" if skipped else "failed",
                                 message=f"skipped: {exc}" if skipped else f"{type(exc).__name__}: {exc}")
                       for m in self.methods], {}
                continue
            runs = [(m, rtol, None) for m in self.methods for rtol in self.tolerances] + list(self.runs)
            for method, rtol, atol in runs:
                spec = ADAPTIVE_METHODS[method]
                form = cached_form(name, spec.form_kind)
                cid = f"{name}/{sc_name}/{method}/rtol={rtol:g}" + (f",atol={atol:g}" if atol is not None else "")
                params = {"scenario": sc_name, "rtol": rtol, "atol": rtol if atol is None else atol,
                          "adaptive": True, "duration_s": scenario.duration,
                          "library": spec.library, "jacobian": spec.jacobian,
                          "reference_certified": bool(ref.certified)}
                def solve():
                    return solve_adaptive(form, scenario, method, float(rtol), atol=atol, grid=ref.t,
                                          time_limit=self.time_limit)

                res = solve()
                calibration = {}
                cpu = timed_samples(res, solve, self.repeats, self.repeat_below_s, calibration,
                                    ok=res.status == "ok")
                if "rhs" in res.stats:
                    params["rhs"] = res.stats["rhs"]
                yield _rows(cid, name, spec, params, res, ref, scenario.duration,
                            get_problem(name).coordinate_kinds, cpu, calibration), {}
                if res.status != "ok":
                    log(f"  {cid}: {res.status}: {res.message}")


def _rows(cid, problem, spec, params, res, ref, duration, kinds, cpu, calibration):
    base = dict(case_id=cid, problem=problem, form=spec.form_kind, method=spec.name, params=params,
                status=res.status, message=res.message)
    rows = []
    if res.status == "ok":  # rotations in deg, translations in mm (bench.sweeps.execute)
        rows += error_rows(coordinate_errors(res, ref, kinds), "", base)
    # the solve's time is what the compare judges (a solve under its min_time_s, 0.05 s, is
    # too short: 2.5 ms solves moved by 1.5x between unchanged runs); per simulated second
    # is what the report reads
    rows.append(ResultRow(metric="cpu_s", value=statistics.median(cpu), unit="s", samples=list(cpu), **base))
    rows.append(ResultRow(metric="cpu_s_per_sim_s", value=statistics.median(cpu) / duration, unit="s/s",
                          samples=[v / duration for v in cpu], **base))
    rows += calibration_rows(calibration, **base)
    for k, unit in (("n_steps", "1"), ("n_rejected", "1"), ("n_rhs", "1"), ("n_jac", "1"),
                    ("n_factorizations", "1"), ("n_linear_solves", "1"), ("min_step_s", "s"),
                    ("first_step_s", "s"), ("mean_step_s", "s")):
        v = res.stats.get(k)
        if v is not None and math.isfinite(v):
            rows.append(ResultRow(metric=k, value=float(v), unit=unit, **base))
    return rows
