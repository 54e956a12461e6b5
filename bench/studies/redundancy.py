"""Paper 001's analysis of the muscle redundancy problem, as result rows.

A :class:`RedundancyStudy` is a problem and a list of :class:`RedundancyConfig`
(formulation, activation lower bound, transcription). For every config it solves from
the hot start and from the arbitrary start on ``n_intervals`` mesh intervals and (mesh
check) on twice as many, and records per solve (case id
``<problem>/f<k>/amin=<a>/<scheme>/N=<n>/<start>``, form ``collocation``, method = the
scheme):

- ``converged`` (1/0, IPOPT's return status in the message), ``objective`` (eq. 8 over
  the solve window), ``iterations``, ``cpu_s`` (process time of the IPOPT solve; the
  median of ``repeats`` solves when one takes under
  :data:`~bench.studies.base.REPEAT_BELOW_S`), ``wall_s``,
  ``build_s`` (transcription and derivative generation), ``cpu_s_function_evals``
  (IPOPT's time in CasADi function and derivative evaluations; the rest is IPOPT's own
  linear algebra), ``max_reserve_Nm``, ``rms_reserve_Nm``, NLP size (``n_variables``,
  ``n_constraints``, ``nnz_jacobian``, ``nnz_hessian``);

and per config and start (case ``.../summary/<start>``):

- ``mesh_accuracy``: RMS difference of the excitations between n and 2n intervals,
- ``robustness``: RMS difference of the excitations between hot and arbitrary start,

both over all muscles at the data samples inside the reported cycle (paper 001). The
optimal excitations, activations and reserves at those samples are stored as series
(report Fig. 4).
"""

from __future__ import annotations

import math
import statistics
import traceback
from dataclasses import dataclass

import numpy as np

from mskbench.formulations.collocation import CollocationSolver
from mskbench.formulations.ocp.redundancy import (DataUnavailable, arbitrary_guess, hot_start_guess,
    load_redundancy_data, redundancy_problem)
from mskbench.formulations.ocp.redundancy.data import rms
from mskbench.formulations.ocp.redundancy.problem import reserve_torques

from ..results.store import ResultRow
from .base import Study, calibration_rows, timed_samples

FORM = "collocation"


@dataclass(frozen=True)
class RedundancyConfig:
    formulation: int
    activation_lower: float = 0.01
    scheme: str = "lgr3"
    tendon_force_lower: float = 0.0

    @property
    def label(self) -> str:
        extra = f"/Fmin={self.tendon_force_lower:g}" if self.tendon_force_lower else ""
        return f"f{self.formulation}/amin={self.activation_lower:g}{extra}/{self.scheme}"


@dataclass(frozen=True)
class RedundancyStudy(Study):
    kind = "redundancy"  # its rows are of kind study:redundancy
    problem: str
    configs: tuple
    n_intervals: int = 100
    mesh_check: bool = True
    starts: tuple = ("hot", "arbitrary")
    repeats: int = 3
    time_limit: float = 1800.0
    #: How the NLP's functions are evaluated (``auto``, ``none``, ``expand``, ``jit``; see
    #: :mod:`formulations.collocation.solvers`).
    compile: str = "auto"

    @property
    def meshes(self) -> tuple:
        return (self.n_intervals, 2 * self.n_intervals) if self.mesh_check else (self.n_intervals,)

    @property
    def n_cases(self) -> int:
        return len(self.configs) * len(self.starts) * (len(self.meshes) + 1)

    def case_id(self, cfg: RedundancyConfig, n: int, start: str) -> str:
        return f"{self.problem}/{cfg.label}/N={n}/{start}"

    def summary_id(self, cfg: RedundancyConfig, start: str) -> str:
        return f"{self.problem}/{cfg.label}/summary/{start}"

    @property
    def title(self) -> str:
        return (f"redundancy study {self.problem}: {len(self.configs)} configs x "
                f"{len(self.starts)} starts x meshes {self.meshes}")

    def run(self, data_dir=None, cache_dir=None, log=print):
        """The study's cases as (rows, series) batches (see :func:`run_study`)."""
        return run_study(self, data_dir, cache_dir, log)


def _params(study, cfg, n, start, **extra) -> dict:
    return dict({"formulation": cfg.formulation, "activation_lower": cfg.activation_lower,
                 "scheme": cfg.scheme, "n_intervals": n, "start": start,
                 "tendon_force_lower": cfg.tendon_force_lower}, **extra)


def _solve_rows(study, cfg, n, start, res, data, cpu_samples, cycle_t, calibration) -> tuple[list, dict]:
    cid = study.case_id(cfg, n, start)
    params = _params(study, cfg, n, start, return_status=res.return_status,
                     linear_solver=res.linear_solver, repeats=len(cpu_samples), compile=res.compile)
    base = dict(case_id=cid, problem=study.problem, form=FORM, method=cfg.scheme, params=params,
                status=res.status, message=res.message)
    reserves = reserve_torques(data, res)
    t = res.timing
    evals = sum(v for k, v in t.items() if k.startswith("t_proc_nlp_"))
    values = [("converged", float(res.success), "1"), ("objective", res.objective, "1"),
              ("iterations", res.iterations, "1"), ("cpu_s", statistics.median(cpu_samples), "s"),
              ("wall_s", res.wall_s, "s"), ("build_s", res.build_s, "s"), ("compile_s", res.compile_s, "s"),
              ("cpu_s_function_evals", evals, "s"),
              ("max_reserve_Nm", float(np.max(np.abs(reserves))), "N m"),
              ("rms_reserve_Nm", rms(reserves), "N m"),
              ("n_variables", res.n_variables, "1"), ("n_constraints", res.n_constraints, "1"),
              ("nnz_jacobian", res.nnz_jacobian, "1"), ("nnz_hessian", res.nnz_hessian, "1")]
    rows = [ResultRow(metric=m, value=v if v is None or math.isfinite(v) else None, unit=u,
                      samples=list(cpu_samples) if m == "cpu_s" else None, **base)
            for m, v, u in values] + calibration_rows(calibration, **base)
    M = data.n_muscles
    series = {(cid, "time"): cycle_t,
              (cid, "excitation"): res.controls_at(cycle_t)[:M],
              (cid, "activation"): res.states_at(cycle_t)[:M],
              (cid, "reserve_Nm"): 150.0 * res.controls_at(cycle_t)[M:M + data.n_coordinates],
              (cid, "muscles"): list(data.muscles), (cid, "coordinates"): list(data.coordinates)}
    return rows, series


def _failed_rows(study, cfg, n, start, exc) -> list:
    tb = traceback.format_exc(limit=4)
    return [ResultRow(case_id=study.case_id(cfg, n, start), problem=study.problem, form=FORM,
                      method=cfg.scheme, params=_params(study, cfg, n, start), metric="converged",
                      value=None, unit="1", status="failed", message=f"{type(exc).__name__}: {exc}\n{tb}")]


def skipped_rows(study: RedundancyStudy, reason: str) -> list:
    """One ``skipped`` row per case the study would have run (data not available)."""
    rows = []
    for cfg in study.configs:
        for start in study.starts:
            for n in study.meshes:
                rows.append(ResultRow(case_id=study.case_id(cfg, n, start), problem=study.problem,
                                      form=FORM, method=cfg.scheme,
                                      params=_params(study, cfg, n, start), metric="converged",
                                      value=None, unit="1", status="skipped", message=reason))
    return rows


def run_study(study: RedundancyStudy, data_dir: str | None = None, cache_dir: str | None = None,
              log=print):
    """Run a study; yields (rows, series) per finished case so each can be committed."""
    try:
        data = load_redundancy_data(study.problem, data_dir, cache_dir)
    except DataUnavailable as exc:
        log(f"skipped {study.problem}: {exc}")
        yield skipped_rows(study, f"skipped: {exc}"), {}
        return
    except Exception as exc:  # a broken data set is a failed (not a crashed) study
        yield [ResultRow(case_id=f"{study.problem}/inputs", problem=study.problem, form=FORM,
                         method="inputs", params={}, metric="inputs_ok", value=0.0, unit="1",
                         status="failed", message=f"{type(exc).__name__}: {exc}")], {}
        return
    t = np.asarray(data.time)
    cycle_t = t[(t >= data.cycle[0] - 1e-9) & (t <= data.cycle[1] + 1e-9)]
    guesses = {}
    for cfg in study.configs:
        excit = {}
        for n in study.meshes:
            try:
                ocp = redundancy_problem(data, cfg.formulation, cfg.activation_lower,
                                         tendon_force_lower=cfg.tendon_force_lower)
                solver = CollocationSolver(ocp, cfg.scheme, n, time_limit=study.time_limit,
                                           compile=study.compile)
            except Exception as exc:
                for start in study.starts:
                    yield _failed_rows(study, cfg, n, start, exc), {}
                continue
            for start in study.starts:
                try:
                    key = (cfg.formulation, cfg.activation_lower, cfg.tendon_force_lower, start)
                    if key not in guesses:
                        guesses[key] = (hot_start_guess(data, ocp) if start == "hot"
                                        else arbitrary_guess(ocp))
                    res = solver.solve(guesses[key])
                    calibration = {}
                    cpu = timed_samples(res, lambda: solver.solve(guesses[key]), study.repeats,
                                        calibration=calibration)
                    rows, series = _solve_rows(study, cfg, n, start, res, data, cpu, cycle_t, calibration)
                    if res.success:
                        excit[(n, start)] = res.controls_at(cycle_t)[:data.n_muscles]
                    log(f"  {study.case_id(cfg, n, start)}: {res.status} ({res.return_status}), "
                        f"objective {res.objective:.4f}, {res.iterations} iterations, "
                        f"cpu {statistics.median(cpu):.2f} s")
                    yield rows, series
                except Exception as exc:
                    yield _failed_rows(study, cfg, n, start, exc), {}
        yield _summary_rows(study, cfg, excit), {}


def _summary_rows(study, cfg, excit) -> list:
    rows = []
    n = study.n_intervals
    for start in study.starts:
        cid = study.summary_id(cfg, start)
        base = dict(case_id=cid, problem=study.problem, form=FORM, method=cfg.scheme,
                    params=_params(study, cfg, n, start))
        if study.mesh_check:
            a, b = excit.get((n, start)), excit.get((2 * n, start))
            ok = a is not None and b is not None
            rows.append(ResultRow(metric="mesh_accuracy", value=rms(a, b) if ok else None, unit="1",
                                  status="ok" if ok else "not_converged",
                                  message="" if ok else f"needs converged solves on {n} and {2 * n} intervals",
                                  **base))
        if len(study.starts) >= 2:
            a, b = excit.get((n, "hot")), excit.get((n, "arbitrary"))
            ok = a is not None and b is not None
            rows.append(ResultRow(metric="robustness", value=rms(a, b) if ok else None, unit="1",
                                  status="ok" if ok else "not_converged",
                                  message="" if ok else "needs converged solves from both starts",
                                  **base))
    return rows


def paper_configs(schemes=("lgr3",), transcriptions=("trapezoidal", "midpoint", "hermite_simpson"),
                  sensitivity: bool = False):
    """Tables 1-4 configs (formulations 1-4 at a >= 0.01, 3-4 at a >= 0) and formulation 3
    over the other transcriptions; with ``sensitivity`` also formulations 3-4 with the
    tendon force allowed down to -0.1 (see :func:`redundancy_problem`)."""
    cfgs = [RedundancyConfig(f, 0.01, s) for s in schemes for f in (1, 2, 3, 4)]
    cfgs += [RedundancyConfig(f, 0.0, s) for s in schemes for f in (3, 4)]
    cfgs += [RedundancyConfig(3, 0.01, s) for s in transcriptions]
    if sensitivity:
        cfgs += [RedundancyConfig(f, 0.01, "lgr3", -0.1) for f in (3, 4)]
    return tuple(cfgs)

