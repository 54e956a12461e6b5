"""Paper 000's gait optimal control as a study: gait2d tracking Winter's gait, able-bodied and
with the below-knee prosthesis (:mod:`formulations.ocp.gait_tracking`), measured per
transcription, form, mesh and start.

Every solve is a case with rows ``converged``, ``iterations``, ``cpu_s`` (process time of
the solve; with ``repeats`` > 1 a converged solve under
:data:`~bench.studies.base.REPEAT_BELOW_S` is solved again from the same start and the row
holds the median and the samples, each beside a calibration sample), ``build_s``, ``objective``, its ``tracking`` and ``effort`` terms beside paper
000's (``paper_objective``, ``paper_tracking``, ``paper_effort``: 2.04 = 0.49 + 1.55
able-bodied, 2.78 = 1.52 + 1.26 with the prosthesis), the mean |z| of the ten signals, the
share of samples within half an SD of Winter's mean, and the right hip's and ankle's ranges
of motion (deg); its series are the signals against Winter's mean and SD (the report's
Fig. 6 analogue).

Starts (``starts``):

- ``data``: the tracked data itself (:func:`~formulations.ocp.gait_tracking.data_guess`);
- ``stored`` (a hot start from another mesh without solving it first): our own converged
  able-bodied solution at 25 intervals, shipped with the package
  (:func:`~formulations.ocp.gait_tracking.stored_guess`; over the full cycle with its
  mirror image);
- ``standing``: standing still, every node the same posture, the periodicity unmet;
- ``zeros``: every variable 0 (clipped into its bounds);
- ``random<k>``: uniform within the states' bounds but the coordinates, which are the
  standing posture plus up to 0.2 rad / 0.05 m of seeded noise (seed k);
- ``backward_euler`` (a hot start across transcriptions): the converged backward Euler
  solve of the same scenario, form and mesh from the first start (run first; the start is
  not one of backward Euler's own cases). From the data only backward Euler converges on
  this problem, the other schemes from its solution (docs/results/2026-12-24-gait2d.md);
- and, always, the prosthesis hot-started from the able-bodied solution of the first start
  at the same transcription, form and mesh (over the full cycle: the half-cycle solution and
  its mirror image, on twice the intervals; its right ankle muscles' states and excitations
  dropped), when both scenarios are asked for.

Dynamic consistency (``replays``): every converged solve's excitations replayed through the
model by a certified forward simulation (:mod:`reference.consistency`):
``local`` (each interval from the solution's state; rows ``replay_local_max_deg``,
``replay_local_median_deg``, ``replay_local_max_mm``) and ``open_loop`` (the whole window
from its first state; ``replay_open_loop_departure_s``, the time the coordinates first
leave the solution by 5 deg, and ``replay_open_loop_max_deg``), each with ``_certified`` and
``_cpu_s`` rows and its per-interval errors as a series.

Mesh convergence: with two or more meshes, every converged solve on a coarser mesh is
compared with the converged one on the finest, per transcription, form, scenario and start
(a case ``.../mesh_convergence/<scenario>/<start>/N=<n>``): ``objective_difference`` (the
relative change, (J_n - J_finest) / J_finest), and the coordinates' largest and RMS
difference over the coarse mesh's nodes, the finest interpolated linearly onto them
(``trajectory_difference_deg`` and ``trajectory_rms_deg`` for rotations,
``trajectory_difference_mm`` for translations).

Sensitivity to speed (``speed_delta``, off by default): every converged solve's dJ*/dv from
the multipliers of its periodicity (:func:`~formulations.ocp.gait_tracking.speed_sensitivity`)
against central finite differences of the optimal cost, re-solved at v +- ``speed_delta``
warm from the solution (its point and multipliers) (a case ``.../speed_sensitivity``: ``dJdv_multiplier``, ``dJdv_fd``, their
``dJdv_relative_difference``, and the re-solves' objectives, iterations and CPU time).

The tracked data (``tracking``: a tracking file, :func:`~formulations.ocp.gait_tracking.read_tracking`;
default Winter's), the speed and the duration (default the data's) are the study's
settings; with ``free_duration=(lower, upper)`` (s, the gait cycle's) the duration is a
variable of each solve (the data tracked in phase; the initial guess the duration), whose
cases (``gait2d_tracking/free_duration/...``) add ``cycle_duration_s``, ``data_duration_s`` and ``stride_length_m``; a malformed file or a duration that is not positive is refused when the study is
made. ``ipopt`` (a dict) holds IPOPT options over the problem's own
(:data:`~formulations.ocp.gait_tracking.IPOPT`: L-BFGS; the quick suite's small version
takes the exact Hessian). A setting the model cannot meet (a speed it cannot reach within its bounds) is solved
like any other and recorded with IPOPT's status. A failed or unconverged solve is a case
with its IPOPT status; a bug raises.
"""

from __future__ import annotations

import math
import statistics
import traceback
from dataclasses import dataclass

import numpy as np
from mskbench.formulations.collocation import CollocationSolver, InitialGuess
from mskbench.formulations.collocation.transcribe import WARM_START
from mskbench.formulations.forms.builders import build_explicit, build_implicit
from mskbench.formulations.ocp import gait_tracking as G
from mskbench.reference.consistency import MODES as REPLAY_MODES
from mskbench.reference.consistency import replay

from .base import Study, calibration_rows, row, timed_samples

PROBLEM = "gait2d_tracking"
HOT_SCHEME = "backward_euler"  # the start from another transcription's solution
SCENARIOS = ("able_bodied", "prosthesis")
#: The starts of their own (besides random<seed> and the hot start from backward Euler).
STARTS = ("data", "stored", "standing", "zeros")


def mesh_difference(model, coarse, fine) -> dict:
    """The coordinates of solution ``coarse`` against ``fine`` (interpolated linearly onto
    ``coarse``'s state nodes): largest and RMS rotation difference (deg), largest translation
    difference (mm)."""
    kinds = np.array(model.coordinate_kinds)
    n = kinds.size
    f = np.vstack([np.interp(coarse.tx, fine.tx, fine.X[i]) for i in range(n)])
    d = coarse.X[:n] - f
    rot, tra = d[kinds == "rotation"], d[kinds == "translation"]
    return {"trajectory_difference_deg": float(np.degrees(np.max(np.abs(rot)))),
            "trajectory_rms_deg": float(np.degrees(np.sqrt(np.mean(rot ** 2)))),
            "trajectory_difference_mm": float(1e3 * np.max(np.abs(tra))) if tra.size else 0.0}


def _start_guess(ocp, start: str) -> InitialGuess:
    model = ocp.metadata["model"]
    if start == "data":
        t, X, U = G.data_guess(ocp)
        return InitialGuess(t, X, U)
    stand = G.standing_state(model)
    if start == "stored":
        return G.stored_guess(ocp)
    if start == "standing":
        return InitialGuess.constant(stand, np.full(model.n_muscles, 0.01))
    if start == "zeros":
        return InitialGuess.constant(np.zeros(model.n_states), np.zeros(model.n_muscles))
    if start.startswith("random"):
        rng = np.random.default_rng(int(start[len("random"):]))
        k = 11
        t = np.linspace(ocp.t0, ocp.tf, k)
        X = rng.uniform(ocp.state_lower, ocp.state_upper, (k, ocp.n_states)).T
        n = model.n_dof
        X[:n] = stand[:n, None] + rng.uniform(-1, 1, (n, k)) * np.where(np.arange(n) < 2, 0.05, 0.2)[:, None]
        X[0] = ocp.metadata["speed"] * t
        return InitialGuess(t, X, rng.uniform(0, 1, (model.n_muscles, k)))
    raise ValueError(f"unknown start {start!r}: {', '.join(STARTS)}, random<seed> or {HOT_SCHEME}")


def _without_ankle_muscles(able_ocp, prosthesis_ocp, result) -> InitialGuess:
    """The able-bodied solution as a guess for the prosthesis: over the full cycle (a
    half-cycle solution and its mirror image), the states and excitations of the muscles the
    prosthesis keeps."""
    t, X, U = result.tx, result.X, np.vstack([np.interp(result.tx, result.tu, r) for r in result.U])
    if able_ocp.metadata["cycle"] == "half" and prosthesis_ocp.metadata["cycle"] == "full":
        t, X, U = G.full_cycle(able_ocp, result.tx, result.X, result.tu, result.U)
    names = list(able_ocp.state_names)
    keep = [names.index(n) for n in prosthesis_ocp.state_names]
    controls = list(able_ocp.control_names)
    ukeep = [controls.index(n) for n in prosthesis_ocp.control_names]
    return InitialGuess(t, X[keep], U[ukeep], float(t[-1] - t[0]) + prosthesis_ocp.t0)


@dataclass(frozen=True)
class GaitTrackingStudy(Study):
    """Paper 000's gait experiment over transcriptions, forms, meshes and starts (module
    docstring)."""

    kind = "gait_tracking"  # its rows are of kind study:gait_tracking
    scenarios: tuple = SCENARIOS
    schemes: tuple = ("backward_euler",)
    forms: tuple = ("implicit",)
    meshes: tuple = (50,)
    starts: tuple = ("data",)
    time_limit: float = 1800.0
    replays: tuple = ("local",)
    speed_delta: float | None = None
    tracking: str | None = None
    speed: float | None = None
    duration: float | None = None
    free_duration: tuple | None = None
    ipopt: tuple = ()
    repeats: int = 1
    problem: str = PROBLEM

    def __post_init__(self):
        try:
            opts = dict(self.ipopt)
        except (TypeError, ValueError):
            opts = None
        if opts is None or not all(isinstance(k, str) for k in opts):
            raise ValueError(f"GaitTrackingStudy ipopt must be IPOPT options (a dict of option names to values) "
                             f"over the problem's own (formulations.ocp.gait_tracking.IPOPT), got {self.ipopt!r}")
        object.__setattr__(self, "ipopt", tuple(sorted(opts.items())))
        if not (isinstance(self.repeats, int) and self.repeats >= 1):
            raise ValueError(f"GaitTrackingStudy repeats must be a whole number >= 1, got {self.repeats!r}")
        bad = [s for s in self.starts if not (s in STARTS or s == HOT_SCHEME
                                              or (s.startswith("random") and s[len("random"):].isdigit()))]
        if bad:
            raise ValueError(f"GaitTrackingStudy starts {bad} unknown: give {', '.join(STARTS)}, random<seed> or "
                             f"{HOT_SCHEME}")
        for name in ("speed", "duration"):
            v = getattr(self, name)
            if v is not None and not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise ValueError(f"GaitTrackingStudy {name} must be None or a finite number, got {v!r}")
        if self.duration is not None and self.duration <= 0:
            raise ValueError(f"GaitTrackingStudy duration must be a positive number of s (the gait cycle's), "
                             f"got {self.duration!r}")
        if self.free_duration is not None:
            fd = self.free_duration
            if not (isinstance(fd, (tuple, list)) and len(fd) == 2
                    and all(isinstance(v, (int, float)) and math.isfinite(v) for v in fd) and 0 < fd[0] <= fd[1]):
                raise ValueError(f"GaitTrackingStudy free_duration must be None or (lower, upper) of the gait "
                                 f"cycle's duration in s with 0 < lower <= upper, got {fd!r}")
            object.__setattr__(self, "free_duration", (float(fd[0]), float(fd[1])))
        if self.tracking is not None:
            G.read_tracking(self.tracking)  # a malformed file is refused here, naming it and its column
        d = self.speed_delta
        if d is not None and not (isinstance(d, (int, float)) and math.isfinite(d) and 0 < d < 0.5):
            raise ValueError(f"GaitTrackingStudy speed_delta must be None or a speed step in (0, 0.5) m/s, got {d!r}")
        if HOT_SCHEME in self.starts and (HOT_SCHEME not in self.schemes or self.starts[0] == HOT_SCHEME):
            raise ValueError(f"GaitTrackingStudy start {HOT_SCHEME!r} starts from the {HOT_SCHEME} solve of the "
                             f"first start: give schemes with {HOT_SCHEME!r} and another start first, got "
                             f"schemes {self.schemes}, starts {self.starts}")
        bad = [m for m in self.replays if m not in REPLAY_MODES]
        if bad:
            raise ValueError(f"GaitTrackingStudy replays must be among {REPLAY_MODES}, got {bad}")

    @property
    def _prefix(self) -> str:
        """Its case ids' first part: the problem, and ``free_duration`` when the duration is free
        (so that a suite may hold both)."""
        return self.problem + ("/free_duration" if self.free_duration is not None else "")

    @property
    def ipopt_options(self) -> dict:
        """IPOPT's options for every solve: the problem's own with this study's over them."""
        return dict(G.IPOPT, **dict(self.ipopt))

    def _starts(self, scheme: str) -> tuple:
        """The starts solved with ``scheme`` (backward Euler's solution is no start of its own)."""
        return tuple(s for s in self.starts if not (s == HOT_SCHEME and scheme == HOT_SCHEME))

    @property
    def n_cases(self) -> int:
        able = "able_bodied" in self.scenarios
        # the solves, at most one mesh-convergence case per solve on a coarser mesh, and a
        # sensitivity case per converged solve
        per_mesh = 2 if self.speed_delta else 1
        total = 0
        for scheme in self.schemes:
            k = len(self._starts(scheme))
            per = k * able + ("prosthesis" in self.scenarios) * (1 if able else k)
            total += len(self.forms) * (per_mesh * len(self.meshes) + len(self.meshes) - 1) * per
        return total

    @property
    def title(self) -> str:
        return (f"gait tracking (paper 000, Fig. 6): {'/'.join(self.scenarios)} x {len(self.schemes)} "
                f"transcriptions x {len(self.forms)} forms x meshes {self.meshes} x starts {self.starts}")

    def _problem(self, prosthesis: bool, form: str, speed: float | None = None):
        """The tracking problem of a scenario with this study's tracking file, speed and duration."""
        tracking = None if self.tracking is None else G.read_tracking(self.tracking)
        return G.tracking_problem(prosthesis=prosthesis, form=form, tracking=tracking,
                                  speed=self.speed if speed is None else speed, duration=self.duration,
                                  free_duration=self.free_duration)

    @staticmethod
    def _guess(ocp, scenario, form, n, start, hot):
        """The start's guess; for the hot start, None when backward Euler's solve did not converge."""
        if start != HOT_SCHEME:
            return _start_guess(ocp, start)
        res = hot.get((scenario, form, n))
        return res.as_guess() if res is not None and res.success else None

    def _no_hot_start(self, cid, scenario, form, scheme, n):
        return [row(cid, self.problem, form, scheme, {"scenario": scenario, "scheme": scheme, "form_of_dynamics": form,
                                                      "n_intervals": n, "start": HOT_SCHEME},
                    "converged", None, status="failed",
                    message=f"the {HOT_SCHEME} solve it starts from ({self.starts[0]!r} start, same form and "
                            f"mesh) did not converge")]

    def _solve(self, cid, scenario, ocp, scheme, form, n, start, guess, log, built):
        params = {"scenario": scenario, "scheme": scheme, "form_of_dynamics": form, "n_intervals": n,
                  "start": start, "cycle": ocp.metadata["cycle"], "speed_m_s": ocp.metadata["speed"],
                  "duration_s": ocp.metadata["duration"], "tracking": ocp.metadata["tracking"].source,
                  "ipopt_options": self.ipopt_options}
        if ocp.metadata["free_duration"] is not None:
            params["free_duration_s"] = list(ocp.metadata["free_duration"])
        try:
            solver = CollocationSolver(ocp, scheme, n, ipopt=self.ipopt_options, time_limit=self.time_limit)
            res = solver.solve(guess)
            cal = {}
            cpu = timed_samples(res, lambda: solver.solve(guess), self.repeats, calibration=cal)
            ev = G.evaluate(ocp, res)
        except Exception as exc:
            return None, [row(cid, self.problem, form, scheme, params, "converged", None, status="failed",
                              message=f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=3)}")], {}
        st, msg = res.status, res.return_status
        paper = G.PAPER[scenario]
        values = (("converged", float(res.success), "1"), ("iterations", res.iterations, "1"),
                  ("build_s", solver.build_s, "s"), ("objective", res.objective, "1"),
                  ("tracking", ev["tracking"], "1"), ("effort", ev["effort"], "1"),
                  ("paper_objective", paper[0], "1"), ("paper_tracking", paper[1], "1"),
                  ("paper_effort", paper[2], "1"), ("mean_abs_z", ev["mean_abs_z"], "SD"),
                  ("within_half_sd", ev["within_half_sd"], "1"), ("hip_rom_r_deg", ev["hip_rom_r_deg"], "deg"),
                  ("ankle_rom_r_deg", ev["ankle_rom_r_deg"], "deg"), ("n_variables", res.n_variables, "1"))
        if ocp.metadata["free_duration"] is not None:
            # the cycle's duration and stride the solve chose, beside the tracked data's
            cycle_s = (res.tf - ocp.t0) / ocp.metadata["cycle_share"]
            values += (("cycle_duration_s", cycle_s, "s"), ("data_duration_s", ocp.metadata["tracking"].duration, "s"),
                       ("stride_length_m", cycle_s * ocp.metadata["speed"], "m"))
        rows = [row(cid, self.problem, form, scheme, params, m, v, u, status=st, message=msg) for m, v, u in values]
        rows += [row(cid, self.problem, form, scheme, params, "cpu_s", statistics.median(cpu), "s", status=st,
                     message=msg, samples=cpu),
                 *calibration_rows(cal, case_id=cid, problem=self.problem, form=form, method=scheme, params=params,
                                   status=st)]
        log(f"  {cid}: {st} ({msg}), objective {res.objective:.3f} = {ev['tracking']:.3f} tracking + "
            f"{ev['effort']:.3f} effort (paper {paper[0]} = {paper[1]} + {paper[2]}), {res.iterations} iterations, "
            f"cpu {statistics.median(cpu):.1f} s" + (f" (median of {len(cpu)})" if len(cpu) > 1 else ""))
        series = {(cid, "time"): ev["time"], (cid, "signals"): ev["signals"], (cid, "winter_mean"): ev["mean"],
                  (cid, "winter_sd"): ev["sd"]}
        if res.success:
            for mode in self.replays:
                more, ser = self._replay(cid, ocp, res, form, scheme, params, mode, log, built)
                rows += more
                series.update(ser)
        return res, rows, series

    def _replay(self, cid, ocp, res, form, scheme, params, mode, log, built):
        """One replay of a converged solve; ``built`` caches each problem's two model forms."""
        if ocp.name not in built:
            model = ocp.metadata["model"]
            built[ocp.name] = (build_explicit(model), build_implicit(model))
        rp = replay(res, *built[ocp.name], mode=mode)
        m = f"replay_{mode}"
        values = ([(f"{m}_max_deg", rp.max_deg, "deg"), (f"{m}_median_deg", rp.median_deg, "deg"),
                   (f"{m}_max_mm", rp.max_mm, "mm")] if mode == "local" else
                  [(f"{m}_departure_s", rp.departure_s, "s"), (f"{m}_max_deg", rp.max_deg, "deg")])
        values += [(f"{m}_certified", float(rp.certified), "1"), (f"{m}_cpu_s", rp.cpu_s, "s")]
        log(f"  {cid}: {mode} replay {rp.status}, max {rp.max_deg:.3g} deg, {rp.message}, cpu {rp.cpu_s:.0f} s")
        rows = [row(cid, self.problem, form, scheme, params, k, v, u, status=rp.status, message=rp.message)
                for k, v, u in values]
        return rows, {(cid, f"{m}_t"): rp.t[1:], (cid, f"{m}_deg"): rp.rotation_deg}

    def _speed_sensitivity(self, cid, scenario, ocp, res, form, log):
        """The case comparing a converged solve's dJ*/dv from its multipliers with central
        differences of re-solves at v +- speed_delta (module docstring)."""
        v, d = ocp.metadata["speed"], float(self.speed_delta)
        cid = f"{cid}/speed_sensitivity"
        params = {"measurement": "speed_sensitivity", "scenario": scenario, "scheme": res.scheme,
                  "form_of_dynamics": form, "n_intervals": res.n_intervals, "speed_m_s": v, "speed_delta": d,
                  "ipopt_options": self.ipopt_options}
        solves = {}
        for sign in (1, -1):
            try:
                meta = ocp.metadata  # the same problem (tracking, duration, cycle) at another speed
                o = G.tracking_problem(prosthesis=scenario == "prosthesis", form=form, cycle=meta["cycle"],
                                       tracking=meta["tracking"], duration=meta["duration"], speed=v + sign * d,
                                       free_duration=meta["free_duration"])
                solves[sign] = CollocationSolver(o, res.scheme, res.n_intervals, ipopt=dict(self.ipopt_options, **WARM_START),
                                                 time_limit=self.time_limit).solve(warm_from=res)
            except Exception as exc:  # a bug in a re-solve is this case's failure, not the run's
                return [row(cid, self.problem, form, res.scheme, params, "dJdv_multiplier", None, status="failed",
                            message=f"re-solve at v {'+-'[sign < 0]} {d:g}: {type(exc).__name__}: {exc}")], {}
        mult = G.speed_sensitivity(ocp, res)
        fd = (solves[1].objective - solves[-1].objective) / (2 * d)
        ok = all(r.success for r in solves.values())
        status = "ok" if ok else "not_converged"
        message = "" if ok else "; ".join(f"re-solve at v {'+-'[k < 0]} {d:g}: {r.return_status}"
                                          for k, r in solves.items() if not r.success)
        values = [("dJdv_multiplier", mult, "1/(m/s)"), ("dJdv_fd", fd, "1/(m/s)"),
                  ("dJdv_relative_difference", (mult - fd) / abs(fd) if fd else math.nan, "1"),
                  ("objective", res.objective, "1"), ("objective_plus", solves[1].objective, "1"),
                  ("objective_minus", solves[-1].objective, "1"),
                  ("iterations_plus", solves[1].iterations, "1"), ("iterations_minus", solves[-1].iterations, "1"),
                  ("cpu_s", solves[1].cpu_s + solves[-1].cpu_s, "s")]
        log(f"  {cid}: dJ/dv {mult:.4f} from the multipliers, {fd:.4f} by central differences "
            f"(v +- {d:g} m/s), {status}")
        return [row(cid, self.problem, form, res.scheme, params, m, val, u, status=status, message=message)
                for m, val, u in values], {}

    def _mesh_convergence(self, scheme, form, solved, log):
        """Cases comparing every coarser converged solve with the finest (module docstring);
        ``solved`` maps (scenario, start) to the problem and {n: result} of its converged solves."""
        for (scenario, start), (ocp, by_n) in solved.items():
            finest = max(by_n)
            ref = by_n[finest]
            for n in sorted(by_n):
                if n == finest:
                    continue
                res = by_n[n]
                cid = f"{self._prefix}/{form}/{scheme}/mesh_convergence/{scenario}/{start}/N={n}"
                params = {"measurement": "mesh_convergence", "scenario": scenario, "scheme": scheme,
                          "form_of_dynamics": form, "n_intervals": n, "finest_n_intervals": finest,
                          "start": start}
                d = mesh_difference(ocp.metadata["model"], res, ref)
                values = [("objective", res.objective, "1"), ("finest_objective", ref.objective, "1"),
                          ("objective_difference", (res.objective - ref.objective) / abs(ref.objective), "1"),
                          ("trajectory_difference_deg", d["trajectory_difference_deg"], "deg"),
                          ("trajectory_rms_deg", d["trajectory_rms_deg"], "deg"),
                          ("trajectory_difference_mm", d["trajectory_difference_mm"], "mm")]
                log(f"  {cid}: objective {res.objective:.4f} vs {ref.objective:.4f} at N={finest}, coordinates "
                    f"within {d['trajectory_difference_deg']:.2f} deg (RMS {d['trajectory_rms_deg']:.2f}), "
                    f"{d['trajectory_difference_mm']:.1f} mm")
                yield [row(cid, self.problem, form, scheme, params, m, v, u) for m, v, u in values], {}

    def run(self, data_dir=None, cache_dir=None, log=print):
        built = {}  # the models' explicit and implicit forms, for the replays
        hot = {}  # (scenario, form, n) -> backward Euler's solve from the first start
        # backward Euler first: the other schemes may start from its solutions
        for scheme in sorted(self.schemes, key=lambda sc: sc != HOT_SCHEME):
            for form in self.forms:
                able = self._problem(False, form) if "able_bodied" in self.scenarios else None
                prost = self._problem(True, form) if "prosthesis" in self.scenarios else None
                solved = {}  # (scenario, start) -> (problem, {n: converged result}), for mesh convergence
                for n in self.meshes:
                    for start in self._starts(scheme):
                        base = f"{self._prefix}/{form}/{scheme}/N={n}"
                        solved_able = None
                        if able is not None:
                            cid = f"{base}/able_bodied/{start}"
                            guess = self._guess(able, "able_bodied", form, n, start, hot)
                            if guess is None:
                                yield self._no_hot_start(cid, "able_bodied", form, scheme, n), {}
                                continue
                            solved_able, rows, series = self._solve(cid, "able_bodied", able, scheme, form, n,
                                                                    start, guess, log, built)
                            yield rows, series
                            if scheme == HOT_SCHEME and start == self.starts[0]:
                                hot[("able_bodied", form, n)] = solved_able
                            if solved_able is not None and solved_able.success:
                                solved.setdefault(("able_bodied", start), (able, {}))[1][n] = solved_able
                                if self.speed_delta:
                                    yield self._speed_sensitivity(cid, "able_bodied", able, solved_able, form, log)
                        if prost is None:
                            continue
                        if able is not None:
                            if start != self.starts[0]:
                                continue  # one hot start per mesh: from the first start's solution
                            how = "able_bodied_solution"
                            if solved_able is None:
                                cid = f"{base}/prosthesis/{how}"
                                yield [row(cid, self.problem, form, scheme, {"scenario": "prosthesis", "start": how},
                                           "converged", None, status="failed",
                                           message="the able-bodied solve it starts from failed")], {}
                                continue
                            guess = _without_ankle_muscles(able, prost, solved_able)
                        else:
                            guess, how = self._guess(prost, "prosthesis", form, n, start, hot), start
                            if guess is None:
                                yield self._no_hot_start(f"{base}/prosthesis/{how}", "prosthesis", form, scheme,
                                                         n), {}
                                continue
                        # the full cycle at the half cycle's resolution: twice the intervals
                        n_full = 2 * n if prost.metadata["cycle"] == "full" and able is not None and \
                            able.metadata["cycle"] == "half" else n
                        cid = f"{base}/prosthesis/{how}"
                        res, rows, series = self._solve(cid, "prosthesis", prost, scheme, form, n_full, how, guess,
                                                        log, built)
                        yield rows, series
                        if scheme == HOT_SCHEME and start == self.starts[0] and able is None:
                            hot[("prosthesis", form, n)] = res
                        if res is not None and res.success:
                            solved.setdefault(("prosthesis", how), (prost, {}))[1][n_full] = res
                            if self.speed_delta:
                                yield self._speed_sensitivity(cid, "prosthesis", prost, res, form, log)
                yield from self._mesh_convergence(scheme, form, solved, log)
