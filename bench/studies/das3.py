"""Paper 000 on its own model: the DAS3 checks and the experiment measured the paper's way.

:class:`Das3Study` (problem ``das3`` or one of its path sets, ``das3_2019`` and ``das3_osim``
(:data:`~formulations.problems.das3.VARIANTS`); needs ``--data``; skipped with the reason
without it; case ids below start with the problem's name):

1. **checks** (case ``das3/checks``): our skeleton against OpenSim's mass matrix, inverse
   dynamics, body origins and the conoid and contact stations at random states
   (``mass_matrix_rel``, ``inverse_dynamics_rel``, ``body_origin_m``, ``station_m``), and
   per muscle element the polynomial path's RMS and largest difference from OpenSim's path
   (case ``das3/checks/paths/<element>``: ``path_rms_mm``, ``path_max_mm``);
2. **experiment** (case ``das3/<scenario>/experiment``): the certified reference's eleven
   joint angles over time (series: Fig. 5a), the passive equilibrium it starts from (and
   how far it lies beyond each coordinate's range, ``equilibrium_beyond_range_<c>_deg``), and
   the paper's own measure beside ours: ode23 at MATLAB's defaults (scipy ``RK23``, the
   same Bogacki-Shampine pair; rtol 1e-3, atol 1e-6) is the paper's "correct result"; its
   own error against the certified reference (``rk23_rms_error_deg``), its mean step
   (``rk23_mean_step_s``), each joint's range over the test (``reference_range_<c>_deg``),
   and Rosenbrock-1's RMS error at each of ``steps`` against both
   (``rosenbrock1_rms_vs_rk23_deg`` is what the paper measured, ``..._vs_reference_deg``
   ours; case ``.../experiment/h=<step>``), and against the reference in each phase of the
   test (``rosenbrock1_rms_<ramp|hold|release|settle>_deg``: where the error is made).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from mskbench.formulations.catalog import cached_form, get_problem
from mskbench.formulations.support.external import DataUnavailable
from mskbench.formulations.problems import das3

from ..methods.adaptive import MATLAB_DEFAULTS, solve_adaptive
from ..methods.simulate import simulate
from ..results.store import ResultRow
from ..sweeps.references import reference_for, study_context
from .base import Study


def _phases(scenario) -> dict:
    """Paper 000's test in its phases: the ramp, the hold, the 0.3 s after the switch-off
    (the arm swings down like a pendulum) and the rest, each (start, end) in s."""
    ramp, hold = das3.EXPERIMENT["ramp_end"], das3.EXPERIMENT["hold_end"]
    out = {"ramp": (0.0, ramp), "hold": (ramp, hold), "release": (hold, hold + 0.3),
           "settle": (hold + 0.3, scenario.duration)}
    return {k: (lo, min(hi, scenario.duration)) for k, (lo, hi) in out.items() if lo < scenario.duration}


def _failure(exc) -> dict:
    """Status and message of a part that could not run: missing data is a skip with the
    reason, anything else a failure."""
    if isinstance(exc, DataUnavailable):
        return {"status": "skipped", "message": f"skipped: {exc}"}
    return {"status": "failed", "message": f"{type(exc).__name__}: {exc}"}


@dataclass(frozen=True)
class Das3Study(Study):
    """DAS3 against OpenSim and paper 000's experiment the paper's way (module docstring)."""

    kind = "das3"
    problem: str = "das3"
    scenario: str = "paper000"
    steps: tuple = (0.001, 0.003, 0.006)
    samples: int = 20
    time_limit: float = 3600.0

    @property
    def n_cases(self) -> int:
        return 2 + 138

    @property
    def title(self) -> str:
        return f"{self.problem}: checks against OpenSim, paper 000's experiment ({self.scenario}) the paper's way"

    def on_scenario(self, scenario):
        from dataclasses import replace

        return replace(self, scenario=scenario)

    def run(self, data_dir=None, cache_dir=None, log=print):
        yield from self._checks(log)
        yield from self._experiment(cache_dir, log)

    def _checks(self, log):
        base = dict(case_id=f"{self.problem}/checks", problem=self.problem, form="skeleton", method="opensim",
                    params={"samples": self.samples, "seed": 0})
        try:
            problem = get_problem(self.problem)
            c = das3.opensim_checks(problem, das3.read_das3(samples=self.samples, seed=0))
        except Exception as exc:
            yield [ResultRow(metric="mass_matrix_rel", value=None, unit="1", **_failure(exc), **base)], {}
            return
        yield [ResultRow(metric=k, value=c[k], unit=u, status="ok", **base)
               for k, u in (("mass_matrix_rel", "1"), ("inverse_dynamics_rel", "1"), ("body_origin_m", "m"),
                            ("station_m", "m"))], {}
        for m in problem.muscle_names:
            b = dict(base, case_id=f"{self.problem}/checks/paths/{m}", form="path", method="musclepoly")
            yield [ResultRow(metric="path_rms_mm", value=1e3 * c["path_rms_m"][m], unit="mm", status="ok", **b),
                   ResultRow(metric="path_max_mm", value=1e3 * c["path_max_m"][m], unit="mm", status="ok", **b)], {}
        rms = np.array(list(c["path_rms_m"].values()))
        log(f"  {self.problem} vs OpenSim: mass matrix {c['mass_matrix_rel']:.1e}, inverse dynamics "
            f"{c['inverse_dynamics_rel']:.1e} relative; paths median {1e3 * np.median(rms):.1f} mm RMS")

    def _experiment(self, cache_dir, log):
        base = dict(case_id=f"{self.problem}/{self.scenario}/experiment", problem=self.problem, form="implicit",
                    method="rosenbrock1", params={"scenario": self.scenario, "steps": list(self.steps),
                                                  "rk23": dict(MATLAB_DEFAULTS)})
        start = time.process_time()
        try:
            problem = get_problem(self.problem)
            scenario = problem.scenario(self.scenario)
            ref, _ = reference_for(self.problem, self.scenario, study_context(cache_dir))
            grid = ref.t
            rk23 = solve_adaptive(cached_form(self.problem, "explicit"), scenario, "scipy_rk23",
                                  MATLAB_DEFAULTS["rtol"], atol=MATLAB_DEFAULTS["atol"], grid=grid,
                                  time_limit=self.time_limit)
        except Exception as exc:
            yield [ResultRow(metric="rk23_rms_error_deg", value=None, unit="deg", **_failure(exc), **base)], {}
            return
        n = problem.n_dof
        q_ref = ref(grid)[:, :n]

        def rms(a, b):
            return float(np.degrees(np.sqrt(np.nanmean((a - b) ** 2))))

        rows = [ResultRow(metric="reference_certified", value=float(ref.certified), unit="1", status="ok", **base)]
        rows += [ResultRow(metric=f"equilibrium_{c}_deg", value=math.degrees(v), unit="deg", status="ok", **base)
                 for c, v in zip(problem.coordinate_names, scenario.initial_state[:n])]
        beyond = das3.beyond_ranges(problem, scenario.initial_state)
        rows += [ResultRow(metric=f"equilibrium_beyond_range_{c}_deg", value=beyond.get(c, 0.0), unit="deg",
                           status="ok", **base) for c in problem.coordinate_names]
        rows += [ResultRow(metric=f"reference_range_{c}_deg", value=float(np.degrees(np.ptp(q_ref[:, i]))),
                           unit="deg", status="ok", **base) for i, c in enumerate(problem.coordinate_names)]
        status, message = rk23.status, rk23.message
        if rk23.status == "ok":
            rows += [ResultRow(metric="rk23_rms_error_deg", value=rms(rk23.x[:, :n], q_ref), unit="deg",
                               status="ok", **base),
                     ResultRow(metric="rk23_mean_step_s", value=rk23.stats["mean_step_s"], unit="s",
                               status="ok", **base),
                     ResultRow(metric="rk23_cpu_s", value=rk23.cpu_s, unit="s", status="ok", **base)]
        else:
            rows.append(ResultRow(metric="rk23_rms_error_deg", value=None, unit="deg", status=status,
                                  message=message, **base))
        cid = base["case_id"]  # series are keyed (case, name) in the store
        series = {(cid, "t"): grid, **{(cid, f"reference_{c}_deg"): np.degrees(q_ref[:, i])
                                       for i, c in enumerate(problem.coordinate_names)}}
        log(f"  {self.problem}/{self.scenario}: ode23-equivalent {rk23.status}"
            + (f", mean step {1e6 * rk23.stats['mean_step_s']:.2f} us" if rk23.status == "ok" else "")
            + f" [{time.process_time() - start:.0f} s]")
        yield rows, series
        implicit = cached_form(self.problem, "implicit")
        for h in self.steps:
            run = simulate(implicit, "rosenbrock1", scenario, h, time_limit=self.time_limit)
            b = dict(base, params=dict(base["params"], step_s=h),
                     case_id=f"{self.problem}/{self.scenario}/experiment/h={h:g}")
            rows = []
            if run.status != "ok":
                yield [ResultRow(metric="rosenbrock1_rms_vs_reference_deg", value=None, unit="deg",
                                 status=run.status, message=run.message, **b)], {}
                continue
            mine, theirs = run.x[:, :n], ref(run.t)[:, :n]
            rows.append(ResultRow(metric="rosenbrock1_rms_vs_reference_deg", value=rms(mine, theirs),
                                  unit="deg", status="ok", **b))
            for phase, (lo, hi) in _phases(scenario).items():  # where the error is made
                m = (run.t >= lo) & (run.t <= hi)
                if m.sum() > 1:
                    rows.append(ResultRow(metric=f"rosenbrock1_rms_{phase}_deg", value=rms(mine[m], theirs[m]),
                                          unit="deg", status="ok", **b))
            # the paper's measure: against ode23, at the times both have (its output grid is the reference's)
            k = np.round(run.t / (grid[1] - grid[0])).astype(int)
            on = (k < grid.size) & np.isclose(grid[np.minimum(k, grid.size - 1)], run.t, rtol=0, atol=1e-9)
            if rk23.status == "ok" and on.sum() > 1:
                rows.append(ResultRow(metric="rosenbrock1_rms_vs_rk23_deg", value=rms(mine[on], rk23.x[k[on], :n]),
                                      unit="deg", status="ok", **b))
            cid = b["case_id"]
            series = {(cid, "t"): run.t, **{(cid, f"rosenbrock1_{c}_deg"): np.degrees(run.x[:, i])
                                            for i, c in enumerate(problem.coordinate_names)}}
            yield rows, series
