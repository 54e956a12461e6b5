"""Run cases, turn every outcome into result rows, commit each case as it finishes.

A :class:`Case` is data (problem, form, method, parameters). :func:`execute_case`
never raises for a numerical outcome: divergence, Newton failure, a failed
reference and even an unexpected exception become rows with a status and a message.
"""

from __future__ import annotations

import math
import time
import traceback
from dataclasses import dataclass, field

import numpy as np

from formulations import cached_form, get_problem
from reference import stiff_reference

from .integrators import INTEGRATORS, simulate
from .store import ResultRow

#: Method name of the reference "case" recorded with every run that needs one.
REFERENCE_METHOD = "radau_reference"


@dataclass(frozen=True)
class Case:
    """One unit of work: integrate ``problem`` in ``form`` with ``method`` at ``step``."""

    problem: str
    form: str
    method: str
    step: float
    scenario: str | None = None
    time_limit: float | None = 120.0

    @property
    def case_id(self) -> str:
        return f"{self.problem}/{self.form}/{self.method}/h={self.step:g}"

    @property
    def params(self) -> dict:
        return {"step_s": self.step, "scenario": self.scenario_name}

    @property
    def scenario_name(self) -> str:
        return self.scenario or next(iter(get_problem(self.problem).scenarios))


@dataclass
class RunContext:
    """What cases of one run share: references per (problem, scenario)."""

    references: dict = field(default_factory=dict)


def _reference_rows(problem: str, scenario: str, ref) -> list[ResultRow]:
    status = "ok" if ref.success else "failed"
    base = dict(case_id=f"{problem}/explicit/{REFERENCE_METHOD}/{scenario}", problem=problem,
                form="explicit", method=REFERENCE_METHOD,
                params={"scenario": scenario, "rtol": ref.rtol, "atol": ref.atol,
                        "solver": ref.method}, status=status, message=ref.message)
    return [ResultRow(metric="cpu_s", value=ref.cpu_s, unit="s", **base),
            ResultRow(metric="n_steps", value=ref.n_steps, unit="1", **base),
            ResultRow(metric="guarded_points", value=ref.guarded_points, unit="1", **base)]


def reference_for(problem: str, scenario: str, ctx: RunContext) -> tuple[object, list[ResultRow]]:
    """The run's reference for (problem, scenario), computing it (and its rows) the first time."""
    key = (problem, scenario)
    if key in ctx.references:
        return ctx.references[key], []
    p = get_problem(problem)
    ref = stiff_reference(cached_form(problem, "explicit"), p.scenario(scenario))
    ctx.references[key] = ref
    return ref, _reference_rows(problem, scenario, ref)


def angle_errors_deg(problem, result, ref) -> tuple[float, float]:
    """RMS and max |error| of the joint angles over the result's grid, deg."""
    n = problem.n_dof
    err = np.degrees(result.x[:, :n] - ref(result.t)[:, :n])
    return float(np.sqrt(np.mean(err ** 2))), float(np.max(np.abs(err)))


def execute_case(case: Case, ctx: RunContext) -> list[ResultRow]:
    """Run one case; returns its rows (the reference's rows first if computed here)."""
    start = time.process_time()
    rows: list[ResultRow] = []
    base = dict(case_id=case.case_id, problem=case.problem, form=case.form, method=case.method,
                params=case.params)
    try:
        problem = get_problem(case.problem)
        scenario = problem.scenario(case.scenario_name)
        ref, ref_rows = reference_for(case.problem, case.scenario_name, ctx)
        rows += ref_rows
        res = simulate(cached_form(case.problem, case.form), case.method, scenario, case.step,
                       time_limit=case.time_limit)
        status, msg = res.status, res.message
        common = dict(base, status=status, message=msg)
        rows.append(ResultRow(metric="stable", value=float(status not in ("unstable",)), unit="1", **common))
        rows.append(ResultRow(metric="cpu_s", value=res.cpu_s, unit="s", **common))
        rows.append(ResultRow(metric="n_steps", value=res.n_steps, unit="1", **common))
        if res.n_steps:
            rows.append(ResultRow(metric="cpu_s_per_step", value=res.cpu_s / res.n_steps, unit="s",
                                  **common))
        if INTEGRATORS[case.method].form_kind == "implicit":
            rows.append(ResultRow(metric="newton_iterations", value=res.newton_iterations, unit="1",
                                  **common))
        if status == "ok":
            simulated = res.t[-1]
            rows.append(ResultRow(metric="realtime_factor",
                                  value=simulated / res.cpu_s if res.cpu_s > 0 else math.inf,
                                  unit="1", **common))
            if ref.success:
                rms, mx = angle_errors_deg(problem, res, ref)
                rows.append(ResultRow(metric="rms_error_deg", value=rms, unit="deg", **common))
                rows.append(ResultRow(metric="max_abs_error_deg", value=mx, unit="deg", **common))
            else:
                rows.append(ResultRow(metric="rms_error_deg", value=None, unit="deg",
                                      **dict(common, message=f"no reference: {ref.message}")))
    except Exception as exc:  # a bug or bad input inside one case must not end the run
        tb = traceback.format_exc(limit=3)
        rows.append(ResultRow(metric="cpu_s", value=time.process_time() - start, unit="s",
                              status="failed", message=f"{type(exc).__name__}: {exc}\n{tb}", **base))
    return rows
