"""Optimality verification and the time-optimal kick, as studies that yield result rows.

- :class:`CostateStudy` — costates from NLP multipliers against the closed-form (Riccati)
  costate of a linear-quadratic problem, for every transcription, over a mesh series;
  rows ``costate_max_error``, ``sensitivity_error``, ``objective_error`` per mesh and
  the observed order per transcription.
- :class:`PostOptimalityStudy` — paper 001 Table 5: re-solve over the cycle with the
  initial state fixed to the optimal one, perturb each muscle's initial activation by
  ``delta`` and compare the costate lambda_a(t0) with Delta J / Delta a; rows
  ``costate``, ``fd_sensitivity``, ``costate_fd_rel_diff`` (and ``discrete_sensitivity``,
  the bound multiplier, which is dJ/da0 of the discrete NLP) per muscle, and a
  ``verdict`` per muscle (:func:`costate_verdict`: 1 pass, -1 fail, 0 inconclusive, with
  the reason in its message).
- :class:`LimitStudy` — paper 001's second check: RMS activation difference between the
  dynamic solution and static optimisation, with the original and the limit parameters
  (time constants 5 ms, kT = 1000).
- :class:`KickStudy` — paper 002's time-optimal kick over forms, transcriptions and grid
  sizes: t_f, NLP size, iterations, CPU time, convergence from a linear start.
"""

from __future__ import annotations

import dataclasses
import math
import statistics
import traceback
from dataclasses import dataclass

import casadi as ca
import numpy as np

from mskbench.formulations.collocation import SCHEMES, CollocationSolver, OptimalControlProblem
from mskbench.formulations.collocation.transcribe import WARM_START
from mskbench.formulations.muscles.degroote2016 import DEGROOTE2016_CURVES
from mskbench.formulations.ocp.redundancy import (DataUnavailable, arbitrary_guess, load_redundancy_data,
    redundancy_problem)
from mskbench.formulations.ocp.redundancy.data import rms
from mskbench.formulations.ocp.redundancy.problem import static_optimization

from mskbench.formulations.ocp.kick_time_optimal import build as build_time_optimal_kick
from mskbench.formulations.ocp.kick_time_optimal import linear_guess

from .base import Study, calibration_rows, row, timed_samples

#: Table 5's perturbed re-solves: warm from the solution and its multipliers, the barrier
#: parameter started near its end (from 0.1 the warm start saves no iterations: 37-43 either way).
PERTURBED_WARM = dict(WARM_START, mu_init=1e-8)

#: What a collocation study's rows record as their form.
FORM = "collocation"


def _failed(case_id, problem, method, params, exc):
    return [row(case_id, problem, FORM, method, params, "converged", None, status="failed",
                message=f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=3)}")]


# -- LQ costate check ------------------------------------------------------------------------
def lq_problem(form: str = "explicit", T: float = 1.0) -> OptimalControlProblem:
    """min int_0^T x^2 + u^2, x' = u, x(0) = 1, x(T) free.

    Riccati: x* = cosh(T - t)/cosh T, lambda*(t) = 2 sinh(T - t)/cosh T, J* = tanh T."""
    x, u, p, xd = ca.SX.sym("x"), ca.SX.sym("u"), ca.SX.sym("p", 0), ca.SX.sym("xd")
    dyn = (ca.Function("f", [x, u, p], [u]) if form == "explicit"
           else ca.Function("f", [x, xd, u, p], [xd - u]))
    return OptimalControlProblem("lq", form, ("x",), ("u",), dyn,
                                 ca.Function("L", [x, u, p], [x ** 2 + u ** 2]), 0.0, T,
                                 initial_lower=[1.0], initial_upper=[1.0])


def lq_costate(t, T: float = 1.0):
    return 2 * np.sinh(T - np.asarray(t)) / np.cosh(T)


@dataclass(frozen=True)
class CostateStudy(Study):
    kind = "costate"  # its rows are of kind study:costate
    schemes: tuple = tuple(SCHEMES)
    forms: tuple = ("explicit", "implicit")
    meshes: tuple = (5, 10, 20, 40)
    problem: str = "lq_costate"
    repeats: int = 3  # timed solves (:func:`~bench.studies.base.timed_samples`)

    @property
    def n_cases(self) -> int:
        return len(self.schemes) * len(self.forms) * (len(self.meshes) + 1)

    @property
    def title(self) -> str:
        return f"costate study ({self.problem}): {len(self.schemes)} transcriptions x meshes {self.meshes}"

    def run(self, data_dir=None, cache_dir=None, log=print):
        for scheme in self.schemes:
            for form in self.forms:
                errs = []
                for n in self.meshes:
                    cid = f"{self.problem}/{form}/{scheme}/N={n}"
                    params = {"scheme": scheme, "form_of_dynamics": form, "n_intervals": n}
                    try:
                        solver = CollocationSolver(lq_problem(form), scheme, n, ipopt={"tol": 1e-12})
                        res = solver.solve()
                        cal = {}
                        cpu = timed_samples(res, solver.solve, self.repeats, calibration=cal)
                        t, lam = res.costate()
                        e = float(np.max(np.abs(lam[0] - lq_costate(t))))
                        errs.append(e)
                        st = res.status
                        yield [row(cid, self.problem, FORM, scheme, params, "costate_max_error", e, status=st),
                               row(cid, self.problem, FORM, scheme, params, "sensitivity_error",
                                   abs(res.initial_state_sensitivity()[0] - 2 * math.tanh(1.0)), status=st),
                               row(cid, self.problem, FORM, scheme, params, "objective_error",
                                   abs(res.objective - math.tanh(1.0)), status=st),
                               row(cid, self.problem, FORM, scheme, params, "cpu_s", statistics.median(cpu), "s",
                                   status=st, samples=cpu),
                               *calibration_rows(cal, case_id=cid, problem=self.problem, form=FORM, method=scheme,
                                                 params=params, status=st)], {}
                    except Exception as exc:
                        yield _failed(cid, self.problem, scheme, params, exc), {}
                cid = f"{self.problem}/{form}/{scheme}/summary"
                params = {"scheme": scheme, "form_of_dynamics": form, "meshes": list(self.meshes)}
                if len(errs) == len(self.meshes) and all(e > 0 for e in errs):
                    order = -float(np.polyfit(np.log(self.meshes), np.log(errs), 1)[0])
                    log(f"  costate {form}/{scheme}: observed order {order:.2f}, max error at "
                        f"N={self.meshes[-1]}: {errs[-1]:.2e}")
                    yield [row(cid, self.problem, FORM, scheme, params, "costate_observed_order", order)], {}
                else:
                    yield [row(cid, self.problem, FORM, scheme, params, "costate_observed_order", None,
                               status="failed", message="a mesh of the series failed")], {}


# -- paper 001 Table 5 -------------------------------------------------------------------------
#: The costate check's tolerances (:func:`costate_verdict`): relative agreement asked of
#: the costate with dJ/da0 and of the two finite differences (delta and small_delta); an
#: activation within BOUND_TOL of its lower bound in the first BOUND_WINDOW_S after t0 is
#: an active bound.
COSTATE_RTOL = 0.10
FD_RTOL = 0.10
BOUND_TOL = 1e-3
BOUND_WINDOW_S = 0.05


def _rel(a, b) -> float:
    return abs(a - b) / max(abs(a), abs(b), 1e-12)


def costate_verdict(costate, fd, fd_small, min_early, lower, difference,
                    costate_fine=None, discrete_fine=None) -> tuple[int, str]:
    """Whether the NLP-multiplier costate lambda_a(t0) estimates dJ/da0 (paper 001 Table 5):
    (1 pass | -1 fail | 0 inconclusive, the reason).

    The comparison means something only where dJ/da0 exists and is measured, so it is
    inconclusive when an activation bound is active right after t0 (the costate jumps
    there, the value function has a kink; also when the difference had to be one-sided),
    or when the central differences at delta and at small_delta disagree by more than
    FD_RTOL (the value function is not smooth at the scale of delta: finite differences
    not converged in delta). Otherwise it passes when costate and difference agree within
    COSTATE_RTOL. A larger disagreement fails only when it persists on a mesh twice as
    fine (there the costate against the NLP's exact sensitivity ``discrete_fine``, which
    the small-delta difference recovers where the value function is smooth); if it
    vanishes there, the mesh was too coarse: inconclusive."""
    if fd is None or costate is None:
        return 0, "no finite difference: the perturbed solves failed"
    if difference != "central":
        return 0, f"bound active: one-sided difference ({difference})"
    if min_early is not None and min_early <= lower + BOUND_TOL:
        return 0, (f"bound active: activation {min_early:.3g} within {BOUND_TOL:g} of its lower bound "
                   f"{lower:g} in the first {1e3 * BOUND_WINDOW_S:g} ms (the costate jumps there)")
    if fd_small is None:
        return 0, "finite differences not checked in delta (no small_delta)"
    if _rel(fd, fd_small) > FD_RTOL or fd * fd_small < 0:
        return 0, (f"finite differences not converged in delta: {fd:+.3g} vs {fd_small:+.3g} at the smaller "
                   f"delta ({100 * _rel(fd, fd_small):.0f} % apart; the value function is not smooth here)")
    rel = _rel(costate, fd)
    if rel <= COSTATE_RTOL:
        return 1, f"costate and dJ/da0 agree within {100 * rel:.1f} % (tolerance {100 * COSTATE_RTOL:g} %)"
    if costate_fine is None or discrete_fine is None:
        return 0, f"costate and dJ/da0 differ by {100 * rel:.0f} %; mesh not checked (the finer solve failed)"
    fine = _rel(costate_fine, discrete_fine)
    if fine <= COSTATE_RTOL:
        return 0, (f"mesh too coarse: costate and dJ/da0 differ by {100 * rel:.0f} %, on a mesh twice as fine "
                   f"by {100 * fine:.1f} %")
    return -1, (f"costate {costate:+.3g} and dJ/da0 {fd:+.3g} differ by {100 * rel:.0f} % (tolerance "
                f"{100 * COSTATE_RTOL:g} %), and by {100 * fine:.0f} % on a mesh twice as fine")


@dataclass(frozen=True)
class PostOptimalityStudy(Study):
    kind = "post_optimality"  # its rows are of kind study:post_optimality
    problem: str = "gait10dof18musc_redundancy"
    formulations: tuple = (3, 4)
    activation_lower: float = 0.0
    scheme: str = "lgr3"
    n_intervals: int = 100
    delta: float = 1e-3
    #: A second, small perturbation: central differences with it recover the NLP's own
    #: sensitivity (the bound multiplier), separating discretisation from nonsmoothness.
    #: None: not computed.
    small_delta: float | None = 1e-5
    muscles: tuple | None = None  # None: every muscle
    tol: float = 1e-10
    #: Wall-time limit of every IPOPT solve, s (None: none); the release battery sets it.
    time_limit: float | None = None
    repeats: int = 3  # the cycle's timed solve (:func:`~bench.studies.base.timed_samples`)

    def __post_init__(self):
        if not (isinstance(self.delta, (int, float)) and self.delta > 0 and math.isfinite(self.delta)):
            raise ValueError(f"PostOptimalityStudy: delta (the perturbation of the initial "
                             f"activation) must be a positive number, got {self.delta!r}")

    @property
    def n_cases(self) -> int:
        return len(self.formulations) * 10

    @property
    def title(self) -> str:
        return (f"post-optimality study {self.problem} (paper 001 Table 5): formulations "
                f"{self.formulations}, delta {self.delta:g}")

    def run(self, data_dir=None, cache_dir=None, log=print):
        try:
            data = load_redundancy_data(self.problem, data_dir, cache_dir)
        except DataUnavailable as exc:
            log(f"skipped {self.problem}: {exc}")
            yield [row(f"{self.problem}/table5/f{f}", self.problem, FORM, self.scheme, {"formulation": f},
                       "costate", None, status="skipped", message=f"skipped: {exc}")
                   for f in self.formulations], {}
            return
        for f in self.formulations:
            yield from self.rows_for(data, f, log)

    def rows_for(self, data, f, log=print):
        """Rows (and empty series) of formulation ``f`` on ``data``, one muscle at a time."""
        base_id = f"{self.problem}/table5/f{f}/amin={self.activation_lower:g}/{self.scheme}"
        params = {"formulation": f, "activation_lower": self.activation_lower, "scheme": self.scheme,
                  "n_intervals": self.n_intervals, "delta": self.delta}
        try:
            cycle = self._solve_cycle(data, f, base_id, params)
            if isinstance(cycle, list):  # a solve that did not converge: its row
                yield cycle, {}
                return
            for name in self.muscles or data.muscles:
                yield self._muscle_rows(cycle, data, name, f"{base_id}/{name}", dict(params, muscle=name,
                                                                                       t0=cycle.t0), f, log), {}
            yield [row(base_id, self.problem, FORM, self.scheme, params, "objective", cycle.ref.objective),
                   row(base_id, self.problem, FORM, self.scheme, params, "cpu_s", statistics.median(cycle.cpu), "s",
                       samples=cycle.cpu),
                   *calibration_rows(cycle.calibration, case_id=base_id, problem=self.problem, form=FORM,
                                     method=self.scheme, params=params)], {}
        except Exception as exc:
            yield _failed(base_id, self.problem, self.scheme, params, exc), {}

    def _solve_cycle(self, data, f, base_id, params):
        """The cycle's solution from the full window's state at t0, and what every muscle's
        check reads of it (:class:`_Cycle`); a solve that fails: its ``not_converged`` row."""
        full = redundancy_problem(data, f, self.activation_lower)
        first = CollocationSolver(full, self.scheme, self.n_intervals,
                                  time_limit=self.time_limit).solve(arbitrary_guess(full))
        if not first.success:
            return [row(base_id, self.problem, FORM, self.scheme, params, "converged", 0.0,
                        status="not_converged", message=f"full-window solve: {first.return_status}")]
        t0 = data.cycle[0]
        x0 = first.states_at(np.array([t0]))[:, 0]
        cyc = redundancy_problem(data, f, self.activation_lower, window=data.cycle)
        solver = CollocationSolver(cyc, self.scheme, self.n_intervals, ipopt={"tol": self.tol},
                                   time_limit=self.time_limit)
        solver.fix_initial_state(x0)
        ref = solver.solve(first.as_guess())
        if not ref.success:
            return [row(base_id, self.problem, FORM, self.scheme, params, "converged", 0.0,
                        status="not_converged", message=f"cycle re-solve: {ref.return_status}")]
        cal = {}
        cpu = timed_samples(ref, lambda: solver.solve(first.as_guess()), self.repeats,
                            calibration=cal)
        _, lam = ref.costate()
        early = ref.tx <= ref.tx[0] + BOUND_WINDOW_S
        # the same re-solve on a mesh twice as fine: is the costate converged in the mesh?
        fine = CollocationSolver(cyc, self.scheme, 2 * self.n_intervals, ipopt={"tol": self.tol},
                                 time_limit=self.time_limit)
        fine.fix_initial_state(x0)
        fine_res = fine.solve(ref.as_guess())
        M = data.n_muscles
        # the perturbed re-solves start from the solution and its multipliers with a small
        # barrier: 15 iterations instead of 37-43 on kick_redundancy (f3, 100 intervals: 12 s
        # instead of 26 s for its 20 re-solves, the differences the same to 1e-10; measured
        # 2026-12-25)
        warm = CollocationSolver(cyc, self.scheme, self.n_intervals, ipopt={"tol": self.tol, **PERTURBED_WARM},
                                 time_limit=self.time_limit)
        return _Cycle(solver=solver, ref=ref, cpu=cpu, calibration=cal, warm=ref.as_guess(), x0=x0, t0=t0,
                      warm_solver=warm,
                      lower=cyc.state_lower[:M],
                      lam_a0=lam[:M, 0],  # lgr3's first collocation point is t0 itself
                      a_min_early=ref.X[:M][:, early].min(axis=1),
                      discrete=ref.initial_state_sensitivity()[:M],
                      lam_fine=fine_res.costate()[1][:M, 0] if fine_res.success else None,
                      disc_fine=fine_res.initial_state_sensitivity()[:M] if fine_res.success else None)

    def _muscle_rows(self, c, data, name, cid, p, f, log) -> list:
        """Muscle ``name``'s costate against finite differences of the cycle's objective."""
        m = data.muscles.index(name)
        J = c.perturbed(m, self.delta)
        Js = c.perturbed(m, self.small_delta) if self.small_delta else {}
        fd_small = ((Js[1] - Js[-1]) / (2 * self.small_delta)) if len(Js) == 2 else None
        if +1 in J and -1 in J:
            fd, how = (J[+1] - J[-1]) / (2 * self.delta), "central"
        elif +1 in J:
            fd, how = (J[+1] - c.ref.objective) / self.delta, "forward (a0 - delta below the bound)"
        else:
            fd, how = None, "perturbed solves failed"
        p["difference"] = how
        lam_a0, a_min_early = c.lam_a0, c.a_min_early
        rel = (abs(lam_a0[m] - fd) / max(abs(fd), 1e-12)) if fd is not None else None
        st = "ok" if fd is not None else "not_converged"
        verdict, reason = costate_verdict(lam_a0[m], fd, fd_small, a_min_early[m], c.lower[m], how,
                                          None if c.lam_fine is None else c.lam_fine[m],
                                          None if c.disc_fine is None else c.disc_fine[m])
        log(f"  Table 5 f{f} {name}: lambda_a(t0) {lam_a0[m]:+.5f}, dJ/da {fd if fd is None else f'{fd:+.5f}'} "
            f"({how}), discrete {c.discrete[m]:+.5f}")
        one = lambda metric, v, **kw: row(cid, self.problem, FORM, self.scheme, p, metric, v, status=st, **kw)  # noqa: E731
        return [one("costate", lam_a0[m]), one("fd_sensitivity", fd, message=how),
                one("costate_fd_rel_diff", rel), one("discrete_sensitivity", c.discrete[m]),
                one("fd_sensitivity_small_delta", fd_small,
                    message=f"central, delta {self.small_delta:g}" if self.small_delta else "not computed"),
                one("initial_activation", c.x0[m]),
                # The activation bound active right after t0 makes the costate jump (a state
                # constraint) and the value function kink.
                one("min_activation_first_50ms", a_min_early[m]),
                one("costate_fine_mesh", None if c.lam_fine is None else c.lam_fine[m],
                    message=f"{2 * self.n_intervals} intervals"),
                one("verdict", verdict, message=reason)]


@dataclass
class _Cycle:
    """A cycle's re-solved solution from a fixed initial state, as Table 5's check reads it."""

    solver: object
    ref: object
    cpu: list  # the cycle solve's process times (:func:`~bench.studies.base.timed_samples`)
    calibration: dict  # the calibration samples beside them
    warm: object
    x0: np.ndarray
    t0: float
    lower: np.ndarray
    lam_a0: np.ndarray
    a_min_early: np.ndarray
    discrete: np.ndarray
    lam_fine: np.ndarray | None
    disc_fine: np.ndarray | None
    warm_solver: object = None  # built with PERTURBED_WARM: re-solves from ref and its multipliers

    def perturbed(self, m: int, delta: float) -> dict:
        """The objective re-solved from x0 with state m moved by +-delta (within its bounds):
        {+1: J+, -1: J-} for the solves that converged (warm from the solution; from its
        point alone, as a cold solve, where the warm one does not converge)."""
        J = {}
        for sign in (+1, -1):
            xp = self.x0.copy()
            xp[m] += sign * delta
            if xp[m] < self.lower[m] or xp[m] > 1.0:
                continue
            r = None
            if self.warm_solver is not None:
                self.warm_solver.fix_initial_state(xp)
                r = self.warm_solver.solve(warm_from=self.ref)
            if r is None or not r.success:
                self.solver.fix_initial_state(xp)
                r = self.solver.solve(self.warm)
            if r.success:
                J[sign] = r.objective
        self.solver.fix_initial_state(self.x0)
        return J


# -- paper 001 static-dynamic limit ------------------------------------------------------------
LIMIT_CURVES = dataclasses.replace(DEGROOTE2016_CURVES, name="degroote2016_limit",
                                   tau_activation=0.005, tau_deactivation=0.005)
LIMIT_TENDON_STIFFNESS = 1000.0


@dataclass(frozen=True)
class LimitStudy(Study):
    kind = "limit"  # its rows are of kind study:limit
    problem: str = "gait10dof18musc_redundancy"
    formulation: int = 3
    activation_lower: float = 0.0
    scheme: str = "lgr3"
    n_intervals: int = 100
    repeats: int = 3  # timed solves (:func:`~bench.studies.base.timed_samples`)

    @property
    def n_cases(self) -> int:
        return 2

    @property
    def title(self) -> str:
        return f"static-dynamic limit study {self.problem} (paper 001): original vs 5 ms, kT 1000"

    def run(self, data_dir=None, cache_dir=None, log=print):
        try:
            data = load_redundancy_data(self.problem, data_dir, cache_dir)
        except DataUnavailable as exc:
            log(f"skipped {self.problem}: {exc}")
            yield [row(f"{self.problem}/limit/{k}", self.problem, FORM, self.scheme, {}, "rms_static_dynamic",
                       None, status="skipped", message=f"skipped: {exc}") for k in ("original", "limit")], {}
            return
        t = np.asarray(data.time)
        tc = t[(t >= data.cycle[0] - 1e-9) & (t <= data.cycle[1] + 1e-9)]
        for label, curves, kT in (("original", DEGROOTE2016_CURVES, None),
                                  ("limit", LIMIT_CURVES, LIMIT_TENDON_STIFFNESS)):
            cid = f"{self.problem}/limit/{label}"
            params = {"formulation": self.formulation, "activation_lower": self.activation_lower,
                      "scheme": self.scheme, "n_intervals": self.n_intervals,
                      "tau_activation": curves.tau_activation, "tau_deactivation": curves.tau_deactivation,
                      "tendon_stiffness": kT or curves.tendon_stiffness}
            try:
                ocp = redundancy_problem(data, self.formulation, self.activation_lower, curves=curves,
                                         tendon_stiffness=kT)
                solver = CollocationSolver(ocp, self.scheme, self.n_intervals)
                res = solver.solve(arbitrary_guess(ocp))
                cal = {}
                cpu = timed_samples(res, lambda: solver.solve(arbitrary_guess(ocp)), self.repeats,
                                    calibration=cal)
                # The static problem matches the dynamic one as closely as possible (paper
                # 001), including its tendon-force bound F~_T >= 0: without it the published
                # passive curve lets short fibers push in the static solution only
                # (gait10dof18musc: 0.0337 -> 0.0265 without, 0.0232 -> 0.0010 with).
                a_static, _, st = static_optimization(data, tc, curves, activation_lower=self.activation_lower,
                                                      tendon_force_lower=ocp.metadata["tendon_force_lower"])
                a_dyn = res.states_at(tc)[:data.n_muscles]
                d = rms(a_static, a_dyn)
                status = "ok" if res.success else "not_converged"
                log(f"  limit {label}: RMS activation static vs dynamic {d:.4f} ({res.return_status})")
                yield [row(cid, self.problem, FORM, self.scheme, params, "rms_static_dynamic", d, status=status,
                           message=res.return_status),
                       row(cid, self.problem, FORM, self.scheme, params, "objective", res.objective, status=status),
                       row(cid, self.problem, FORM, self.scheme, params, "cpu_s", statistics.median(cpu), "s",
                           status=status, samples=cpu),
                       *calibration_rows(cal, case_id=cid, problem=self.problem, form=FORM, method=self.scheme,
                                         params=params, status=status)], \
                    {(cid, "time"): tc, (cid, "activation_static"): a_static, (cid, "activation_dynamic"): a_dyn,
                     (cid, "muscles"): list(data.muscles)}
            except Exception as exc:
                yield _failed(cid, self.problem, self.scheme, params, exc), {}


# -- paper 002 time-optimal kick ---------------------------------------------------------------
@dataclass(frozen=True)
class KickStudy(Study):
    kind = "time_optimal"  # its rows are of kind study:time_optimal
    forms: tuple = ("explicit", "implicit")
    schemes: tuple = tuple(SCHEMES)
    grid_points: tuple = (10, 20, 40, 60)
    repeats: int = 3
    #: How the NLP's functions are evaluated (:data:`~formulations.collocation.solvers.COMPILE_MODES`):
    #: ``expand`` builds in 0.2-3 s; ``jit`` solves 1.5-4x faster (kick, 60 points) after a
    #: compile of 4-9 s per NLP that the library cache makes once per NLP and machine.
    compile: str = "expand"
    problem: str = "kick_time_optimal"

    @property
    def n_cases(self) -> int:
        return len(self.forms) * len(self.schemes) * len(self.grid_points)

    @property
    def title(self) -> str:
        return (f"time-optimal kick (paper 002): forms {self.forms} x {len(self.schemes)} "
                f"transcriptions x grid points {self.grid_points}")

    def run(self, data_dir=None, cache_dir=None, log=print):
        for form in self.forms:
            ocp = build_time_optimal_kick(form)
            for scheme in self.schemes:
                for g in self.grid_points:
                    cid = f"{self.problem}/{form}/{scheme}/G={g}"
                    params = {"form_of_dynamics": form, "scheme": scheme, "grid_points": g,
                              "n_intervals": g - 1, "start": "linear", "compile": self.compile,
                              "ipopt_options": ocp.ipopt_options}
                    try:
                        solver = CollocationSolver(ocp, scheme, g - 1, compile=self.compile)
                        guess = linear_guess(ocp)
                        res = solver.solve(guess)
                        cal = {}
                        cpu = timed_samples(res, lambda: solver.solve(guess), self.repeats, calibration=cal)
                        st = res.status
                        rows = [row(cid, self.problem, form, scheme, params, m, v, u, status=st,
                                    message=res.return_status)
                                for m, v, u in (("converged", float(res.success), "1"), ("tf_s", res.tf, "s"),
                                                ("iterations", res.iterations, "1"),
                                                ("cpu_s", statistics.median(cpu), "s"),
                                                ("build_s", solver.build_s, "s"),
                                                ("compile_s", solver.compile_s, "s"),
                                                ("n_variables", res.n_variables, "1"),
                                                ("n_free_variables", res.n_free_variables, "1"),
                                                ("n_constraints", res.n_constraints, "1"),
                                                ("nnz_jacobian", res.nnz_jacobian, "1"),
                                                ("nnz_hessian", res.nnz_hessian, "1"))]
                        for r in rows:  # the solves' own times: what bench.results.compare tests
                            if r.metric == "cpu_s":
                                r.samples = cpu
                        rows += calibration_rows(cal, case_id=cid, problem=self.problem, form=form, method=scheme,
                                                 params=params, status=st, message=res.return_status)
                        log(f"  {cid}: {st}, t_f {res.tf:.4f} s, {res.iterations} iterations, "
                            f"cpu {statistics.median(cpu):.3f} s")
                        yield rows, {(cid, "time"): res.tx, (cid, "states"): res.X[:4],
                                     (cid, "control_time"): res.tu, (cid, "excitation"): res.U}
                    except Exception as exc:
                        yield _failed(cid, self.problem, scheme, params, exc), {}
