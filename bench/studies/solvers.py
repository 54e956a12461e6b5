"""The NLP solver as a benchmark axis: the same collocation NLPs under every solver and
evaluation mode (:mod:`formulations.collocation.solvers`).

A :class:`SolverStudy` builds each NLP of its problem (the time-optimal kick of paper 002
per form, transcription and grid; or a muscle redundancy problem of paper 001,
formulation 3 from the arbitrary start) and solves it with every solver in ``solvers``
and every mode in ``compiles``. Per solve (case id ``<nlp>/<solver>/<compile>``, form
``collocation``, method = the solver) it records:

- ``converged`` (1/0; the solver's return status in the message), ``objective``,
  ``objective_rel_diff`` (against IPOPT-MUMPS on the same NLP and mode, the suite's
  reference solver, with the first of ``hessians`` that converged), ``iterations``;
- ``cpu_s`` (process time of a solve; median of ``repeats``, samples stored),
  ``cpu_s_per_iteration``, ``cpu_s_function_evals`` (IPOPT's time in CasADi's function
  and derivative evaluations), ``build_s`` (transcription, derivatives and, for ``jit``,
  code generation and compilation) and ``compile_s`` (the ``jit`` part of it; 0 when the
  library came from the cache).

``hessians`` adds IPOPT's Hessian as an axis: the exact one (IPOPT's default) and L-BFGS
(``limited-memory``; case ids end in ``/lbfgs``). ``problem="gait2d_tracking"`` is paper
000's gait tracking (:mod:`formulations.ocp.gait_tracking`, able-bodied half cycle, from the
data; its own settings are L-BFGS with :data:`~formulations.ocp.gait_tracking.IPOPT`'s
tolerances, which both Hessians keep).

A solver missing from the CasADi build is a ``skipped`` row with the reason, and so is a
generic-mode solver (``fatrop`` on the kind-ordered transcription) on an NLP larger than
``generic_max_variables``: it factorises one dense stage (measured here, trapezoidal:
1.7 s on the explicit kick at 20 points (281 variables), 61 s at 60 points (841); 32 s
on the implicit form at 20 points (461), against 0.07-0.26 s for IPOPT).
``fatrop-stages`` (FATROP on the stage-ordered transcription, :mod:`formulations.collocation.stages`)
has no size limit; on a scheme that transcription does not take it is a ``skipped`` row.
"""

from __future__ import annotations

import math
import statistics
import traceback
from dataclasses import dataclass

from mskbench.formulations.kernels.compiler import CompilerUnavailable
from mskbench.formulations.collocation import CollocationSolver, transcribe
from mskbench.formulations.collocation.solvers import NLP_SOLVERS, SolverUnavailable, get_solver
from mskbench.formulations.collocation.stages import stage_schemes
from mskbench.formulations.support.external import DataUnavailable
from mskbench.formulations.ocp.kick_time_optimal import build as build_time_optimal_kick
from mskbench.formulations.ocp.kick_time_optimal import linear_guess
from mskbench.formulations.ocp import gait_tracking as G
from mskbench.formulations.ocp.redundancy import (REDUNDANCY_PROBLEMS, arbitrary_guess, load_redundancy_data,
                                                 redundancy_problem)

from .base import Study, calibration_rows, row, timed_samples
from .gait import _start_guess

#: The problems besides the redundancy ones: paper 002's time-optimal kick and paper 000's
#: gait tracking (gait2d, able-bodied half cycle, from the data).
SOLVER_PROBLEMS = ("kick_time_optimal", "gait2d_tracking")
HESSIANS = ("exact", "limited-memory")
FORM = "collocation"
#: The solver the others are compared with (objective_rel_diff).
REFERENCE_SOLVER = "ipopt"


@dataclass(frozen=True)
class SolverStudy(Study):
    kind = "solvers"  # its rows are of kind study:solvers
    #: ``kick_time_optimal`` or a redundancy problem of :mod:`formulations.ocp.redundancy.problems`.
    problem: str = "kick_time_optimal"
    forms: tuple = ("explicit", "implicit")
    schemes: tuple = ("trapezoidal",)
    #: Grid points (time-optimal kick) or mesh intervals (redundancy problems).
    sizes: tuple = (20,)
    solvers: tuple = tuple(NLP_SOLVERS)
    compiles: tuple = ("expand", "jit")
    repeats: int = 3
    time_limit: float = 300.0
    generic_max_variables: int = 300
    #: Solves taking longer than this (s) are not repeated.
    repeat_below_s: float = 2.0

    #: IPOPT's Hessian: ``exact`` (IPOPT's default; case ids as before) and/or
    #: ``limited-memory`` (L-BFGS; case ids end in ``/lbfgs``). The gait problem's own
    #: settings (:data:`~formulations.ocp.gait_tracking.IPOPT`) are L-BFGS.
    hessians: tuple = ("exact",)

    def __post_init__(self):
        if self.problem not in (*SOLVER_PROBLEMS, *REDUNDANCY_PROBLEMS):
            raise ValueError(f"SolverStudy(problem={self.problem!r}): expected one of "
                             f"{', '.join((*SOLVER_PROBLEMS, *REDUNDANCY_PROBLEMS))}")
        bad = [h for h in self.hessians if h not in HESSIANS]
        if bad or not self.hessians:
            raise ValueError(f"SolverStudy(hessians={self.hessians!r}): expected a non-empty tuple of "
                             f"{', '.join(HESSIANS)}")

    @property
    def redundancy(self) -> bool:
        return self.problem not in SOLVER_PROBLEMS

    @property
    def n_cases(self) -> int:
        forms = 1 if self.redundancy else len(self.forms)
        return (forms * len(self.schemes) * len(self.sizes) * len(self.solvers) * len(self.compiles)
                * len(self.hessians))

    @property
    def title(self) -> str:
        return (f"NLP solvers on {self.problem}: {', '.join(self.solvers)} x evaluation "
                f"{', '.join(self.compiles)}")

    def _nlps(self, data_dir, cache_dir):
        """(nlp id, problem, guess, scheme, n_intervals, params) for every NLP of the study."""
        if self.redundancy:
            data = load_redundancy_data(self.problem, data_dir, cache_dir)
            ocp = redundancy_problem(data, 3, 0.01)
            for scheme in self.schemes:
                for n in self.sizes:
                    yield (f"{self.problem}/f3/{scheme}/N={n}/arbitrary", ocp, arbitrary_guess(ocp), scheme, n,
                           {"formulation": 3, "start": "arbitrary", "n_intervals": n})
            return
        if self.problem == "gait2d_tracking":
            for form in self.forms:
                ocp = G.tracking_problem(form=form)
                for scheme in self.schemes:
                    for n in self.sizes:
                        yield (f"{self.problem}/{form}/{scheme}/N={n}/data", ocp, _start_guess(ocp, "data"), scheme, n,
                               {"form_of_dynamics": form, "n_intervals": n, "start": "data",
                                "scenario": "able_bodied"})
            return
        for form in self.forms:
            ocp = build_time_optimal_kick(form)
            for scheme in self.schemes:
                for g in self.sizes:
                    yield (f"{self.problem}/{form}/{scheme}/G={g}", ocp, linear_guess(ocp), scheme, g - 1,
                           {"form_of_dynamics": form, "grid_points": g, "n_intervals": g - 1, "start": "linear"})

    def run(self, data_dir=None, cache_dir=None, log=print):
        try:
            nlps = list(self._nlps(data_dir, cache_dir))
        except Exception as exc:  # data unavailable (skipped) or broken (failed)
            skipped = isinstance(exc, DataUnavailable)
            yield [row(f"{self.problem}/solvers", self.problem, FORM, s, {"solver": s}, "converged", None,
                       status="skipped" if skipped else "failed",
                       message=f"skipped: {exc}" if skipped else f"{type(exc).__name__}: {exc}")
                   for s in self.solvers], {}
            return
        for nlp_id, ocp, guess, scheme, n, base in nlps:
            reference = {}
            for compile_mode, hessian in ((c, h) for c in self.compiles for h in self.hessians):
                for name in self.solvers:
                    cid = f"{nlp_id}/{name}/{compile_mode}" + ("/lbfgs" if hessian == "limited-memory" else "")
                    ipopt = self._ipopt(hessian)
                    params = dict(base, nlp=nlp_id, scheme=scheme, solver=name, compile=compile_mode,
                                  hessian=hessian, ipopt_options={**ocp.ipopt_options, **ipopt})
                    try:
                        rows, obj = self._solve(cid, ocp, guess, scheme, n, name, compile_mode, params, log,
                                                ipopt)
                    except Exception as exc:
                        rows, obj = [row(cid, self.problem, FORM, name, params, "converged", None, status="failed",
                                         message=f"{type(exc).__name__}: {exc}\n"
                                                  f"{traceback.format_exc(limit=3)}")], None
                    if name == REFERENCE_SOLVER and obj is not None:
                        reference.setdefault(compile_mode, obj)
                    ref = reference.get(compile_mode)
                    if obj is not None and ref is not None:
                        st = rows[0].status
                        rows.append(row(cid, self.problem, FORM, name, rows[0].params, "objective_rel_diff",
                                        abs(obj - ref) / abs(ref), status=st, message=rows[0].message))
                    yield rows, {}

    def _ipopt(self, hessian: str) -> dict:
        """IPOPT's options for ``hessian``: the gait problem's own settings (L-BFGS) or them
        with the exact Hessian; IPOPT's defaults or L-BFGS on the other problems."""
        if self.problem == "gait2d_tracking":
            base = {k: v for k, v in G.IPOPT.items() if not k.startswith("limited_memory")}
            return dict(base, hessian_approximation="limited-memory" if hessian == "limited-memory" else "exact")
        return {"hessian_approximation": "limited-memory"} if hessian == "limited-memory" else {}

    def _skip_reason(self, choice, scheme, params) -> str | None:
        """Why solver ``choice`` is not run on this case (before building its NLP), or None."""
        name = choice.name
        if not choice.is_ipopt and params.get("hessian") == "limited-memory":
            return (f"{name} has no limited-memory Hessian here (CasADi's FATROP interface uses the "
                    f"exact one: its solve is the case without /lbfgs)")
        if choice.layout == "stages" and scheme not in stage_schemes():
            return (f"{name} needs the stage-ordered transcription, which takes the one-step schemes "
                    f"({', '.join(stage_schemes())}), not {scheme}")
        if choice.layout == "stages" and self.problem == "gait2d_tracking":
            # FATROP has no time limit, so what it cannot finish would hang the run
            return (f"{name} on paper 000's gait NLP did not finish its first iteration in 120 s even at "
                    f"5 intervals (measured 2026-12-25), and FATROP has no time limit to stop it")
        return None

    def _solve(self, cid, ocp, guess, scheme, n, name, compile_mode, params, log, ipopt=None):
        choice = get_solver(name)
        reason = self._skip_reason(choice, scheme, params)
        if reason is None:
            size = int(transcribe(ocp, scheme, n).lbw.size)
            params = dict(params, n_variables=size, layout=choice.layout)
            if not choice.is_ipopt and choice.layout != "stages" and size > self.generic_max_variables:
                reason = (f"{name} runs in its generic mode on this transcription (one dense stage) and the "
                          f"NLP has {size} variables, over generic_max_variables = {self.generic_max_variables}")
        if reason is not None:
            return [row(cid, self.problem, FORM, name, params, "converged", None, status="skipped",
                        message=f"skipped: {reason}")], None
        try:
            solver = CollocationSolver(ocp, scheme, n, solver=name, compile=compile_mode,
                                       time_limit=self.time_limit,
                                       ipopt=(ipopt or None) if choice.is_ipopt else None)
        except (SolverUnavailable, CompilerUnavailable) as exc:
            return [row(cid, self.problem, FORM, name, params, "converged", None, status="skipped",
                        message=f"skipped: {exc}")], None
        res = solver.solve(guess)
        calibration = {}
        cpu = timed_samples(res, lambda: solver.solve(guess), self.repeats, self.repeat_below_s, calibration)
        evals = sum(v for k, v in res.timing.items() if k.startswith("t_proc_nlp_"))
        median = statistics.median(cpu)
        st, msg = res.status, res.return_status
        rows = [row(cid, self.problem, FORM, name, params, m, v, u, status=st, message=msg)
                for m, v, u in (("converged", float(res.success), "1"), ("objective", res.objective, "1"),
                                ("iterations", res.iterations, "1"), ("cpu_s", median, "s"),
                                ("cpu_s_per_iteration", median / max(res.iterations, 1), "s"),
                                ("cpu_s_function_evals", evals if res.timing else math.nan, "s"),
                                ("build_s", solver.build_s, "s"), ("compile_s", solver.compile_s, "s"))]
        rows[3].samples = cpu
        rows += calibration_rows(calibration, case_id=cid, problem=self.problem, form=FORM, method=name,
                                 params=params, status=st, message=msg)
        log(f"  {cid}: {st}, {res.iterations} iterations, cpu {median:.3f} s, build {solver.build_s:.1f} s")
        return rows, (res.objective if res.success else None)
