"""OpenSim Moco side by side with our collocation solves, as studies yielding result rows.

- :class:`ActivationCheckStudy` — the OpenSim activation-dynamics cross-check (finding
  ``activation_defect_detected``).
- :class:`MocoComparisonStudy` — MocoInverse and our solver on the same problem:
  ``gait10dof18musc_redundancy``'s model (left-leg muscles removed), muscles (OpenSim's
  DeGrooteFregly2016 with the properties ModOpReplaceMusclesWithDeGrooteFregly2016 gives
  them; ours with :data:`OPENSIM_DGF2016_CURVES` and the same time constants, fiber
  damping and control bounds), reserves (150 N m, weight 1000 at the right hip, knee,
  ankle), window, cost (sum of squared excitations), tendon dynamics (implicit, Moco's
  auxiliary-derivative penalty off: our formulation 3 leaves u_F unpenalised), scheme
  (Hermite-Simpson) and mesh. Remaining differences, stated in the report: Moco enforces
  every degree of freedom's dynamics with the kinematics splined in the solve, the other
  coordinates driven by cost-free actuators (no muscle spans them), while we impose
  OpenSim's inverse-dynamics torques at the three right-leg coordinates; Moco differentiates
  by finite differences, we by CasADi.
- :class:`MocoPeerTestStudy` — Moco's own ``testMocoInverse`` setup (18-muscle armless
  Rajagopal model, 0.45-1.0 s, 0.025 s mesh, tolerances 1e-4) run here against Moco's
  stored solution, and our redundancy solve on the same model and data against it.

Without opensim in the environment every case is recorded as ``skipped`` with the fix.
"""

from __future__ import annotations

import dataclasses
import math
import statistics
import traceback
from dataclasses import dataclass

import numpy as np

from mskbench.formulations.collocation import CollocationSolver
from mskbench.formulations.muscles.opensim_dgf2016 import OPENSIM_DGF2016_CURVES
from mskbench.formulations.ocp.redundancy import (DataUnavailable, arbitrary_guess, load_redundancy_data,
    redundancy_problem)
from mskbench.formulations.ocp.redundancy.data import rms
from mskbench.formulations.ocp.redundancy.moco import (OpenSimUnavailable, activation_cross_check, run_moco_inverse,
    solution_controls)
from mskbench.formulations.ocp.redundancy.opensim_inputs import opensim_redundancy_data
from mskbench.formulations.ocp.redundancy.problems import GAIT10DOF18MUSC, data_directory

from .base import Study, row


@dataclass(frozen=True)
class ActivationCheckStudy(Study):
    kind = "activation_check"  # its rows are of kind study:activation_check
    time_constants: tuple = ((0.015, 0.060), (0.100, 0.060))
    problem: str = "opensim_activation_check"
    n_cases = 3

    @property
    def title(self) -> str:
        return "OpenSim DeGrooteFregly2016Muscle activation dynamics vs eqs. 1-2 (one process)"

    def run(self, data_dir=None, cache_dir=None, log=print):
        try:
            out = activation_cross_check(self.time_constants)
        except OpenSimUnavailable as exc:
            yield [row(f"{self.problem}/summary", self.problem, "opensim", "activation_check", {},
                       "activation_defect_detected", None, status="skipped", message=f"skipped: {exc}")], {}
            return
        except Exception as exc:
            yield [row(f"{self.problem}/summary", self.problem, "opensim", "activation_check", {},
                       "activation_defect_detected", None, status="failed",
                       message=f"{type(exc).__name__}: {exc}")], {}
            return
        for m in out["muscles"]:
            cid = f"{self.problem}/tau_a={m['tau_activation']:g}/tau_d={m['tau_deactivation']:g}"
            p = {"tau_activation": m["tau_activation"], "tau_deactivation": m["tau_deactivation"],
                 "activation": out["activation"], "excitation": out["excitation"]}
            yield [row(cid, self.problem, "opensim", "activation_check", p, "opensim_activation_derivative",
                       m["opensim"], "1/s"),
                   row(cid, self.problem, "opensim", "activation_check", p, "expected_activation_derivative",
                       m["expected"], "1/s"),
                   row(cid, self.problem, "opensim", "activation_check", p, "rel_diff", m["rel_diff"])], {}
        msg = ("FINDING: OpenSim 4.6 DeGrooteFregly2016Muscle gives every muscle in a process the "
               "first evaluated muscle's activation/deactivation time constants "
               + ", ".join(f"(tau_a {m['tau_activation']:g} s: {m['opensim']:.4f} vs eqs. 1-2 "
                           f"{m['expected']:.4f} 1/s)" for m in out["muscles"])
               + "; worked around in the Moco runs by requiring one pair of time constants for all muscles"
               if out["defect_detected"] else "OpenSim's activation derivatives match eqs. 1-2")
        log(f"  {msg}")
        yield [row(f"{self.problem}/summary", self.problem, "opensim", "activation_check",
                   {"time_constants": [list(t) for t in self.time_constants]},
                   "activation_defect_detected", float(out["defect_detected"]), message=msg)], {}


def _common_rms(t_a, E_a, t_b, E_b, t0, t1) -> float:
    t = np.linspace(t0, t1, 201)
    A = np.vstack([np.interp(t, t_a, row) for row in E_a])
    B = np.vstack([np.interp(t, t_b, row) for row in E_b])
    return rms(A, B)


def _solve_moco(req, case_id, problem, params, metric):
    """(reply, None) from MocoInverse, or (None, rows) recording why it did not run."""
    try:
        return run_moco_inverse(req), None
    except OpenSimUnavailable as exc:
        return None, [row(case_id, problem, "moco", "MocoInverse", params, metric, None,
                          status="skipped", message=f"skipped: {exc}")]
    except Exception as exc:
        return None, [row(case_id, problem, "moco", "MocoInverse", params, metric, None, status="failed",
                          message=f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=3)}")]


def _matched_problem(data, props: dict, **kw):
    """Our formulation 3 with the muscle properties OpenSim's DGF replacement produced."""
    curves = dataclasses.replace(OPENSIM_DGF2016_CURVES, tau_activation=props["tau_activation"],
                                 tau_deactivation=props["tau_deactivation"])
    kT = math.log(6.0) / props["tendon_strain_at_one_norm_force"]
    return redundancy_problem(data, 3, props["min_control"], curves=curves, tendon_stiffness=kT,
                              fiber_damping=props["fiber_damping"], excitation_lower=props["min_control"],
                              **kw)


def _median(values):
    vals = [v for v in values if v is not None and math.isfinite(v)]
    return statistics.median(vals) if vals else math.nan


def _side_rows(cid, problem, form, method, params, runs, extra=()):
    """A side's rows over its repeated runs: converged only when every run converged; the
    medians of objective, iterations and wall time (the wall samples stored)."""
    ok = all(r["success"] for r in runs)
    status = "ok" if ok else "not_converged"
    message = "; ".join(sorted({str(r["status"]) for r in runs}))
    rows = [row(cid, problem, form, method, params, m, v, u, status=status, message=message)
            for m, v, u in (("converged", float(ok), "1"), ("runs_converged", sum(r["success"] for r in runs), "1"),
                            ("objective", _median([r["objective"] for r in runs]), "1"),
                            ("objective_spread", (max(r["objective"] for r in runs) - min(r["objective"] for r in runs))
                             / abs(_median([r["objective"] for r in runs])), "1"),
                            ("iterations", _median([r["iterations"] for r in runs]), "1"),
                            ("wall_s", _median([r["wall_s"] for r in runs]), "s")) + tuple(extra)]
    rows[5].samples = [r["wall_s"] for r in runs]
    return rows, ok


def _speed_rows(cid, problem, params, moco_runs, ours_runs, moco_ok, ours_ok, objective_rel):
    """The speed ratio where both sides converged; otherwise a row saying which did not."""
    if moco_ok and ours_ok:
        ratio = _median([r["wall_s"] for r in moco_runs]) / _median([r["wall_s"] for r in ours_runs])
        return [row(cid, problem, "moco", "MocoInverse", params, "speedup_ours_vs_moco", ratio,
                    message=f"objective within {100 * objective_rel:.2f} %")]
    who = " and ".join(n for n, ok in (("MocoInverse", moco_ok), ("ours", ours_ok)) if not ok)
    return [row(cid, problem, "moco", "MocoInverse", params, "speedup_ours_vs_moco", None, status="not_converged",
                message=f"no speed ratio: {who} did not converge at this tolerance")]


@dataclass(frozen=True)
class MocoComparisonStudy(Study):
    """MocoInverse and ours on one problem on which both converge, at the same tolerances.

    Per tolerance in ``tolerances`` (IPOPT's ``tol`` and ``constr_viol_tol`` on both
    sides: Moco's convergence and constraint tolerances are those two), each side runs
    ``repeats`` times; rows give the medians, and a speed ratio only where every run of
    both sides converged (case ``<problem>/moco/tol=<tol>/...``).
    """

    kind = "moco"  # its rows are of kind study:moco
    problem: str = GAIT10DOF18MUSC.name
    #: Solve window, s, clipped to the data (gait10dof18musc's start 0.533 s): the issue-16
    #: problem on which Moco converges with its default settings (about 12 s, 42 iterations).
    window: tuple = (0.5, 1.0)
    n_intervals: int = 25
    scheme: str = "hermite_simpson"
    repeats: int = 3
    #: MocoInverse's defaults (1e-3) and the tighter 1e-4. At 1e-6 Moco stopped at its
    #: 3000-iteration cap after 910 s on the full cycle (50 intervals): not a speed.
    tolerances: tuple = (1e-3, 1e-4)

    @property
    def n_cases(self) -> int:
        return 2 * len(self.tolerances)

    @property
    def title(self) -> str:
        return (f"MocoInverse vs ours on {self.problem} ({self.scheme}, {self.n_intervals} intervals, "
                f"tolerances {', '.join(f'{t:g}' for t in self.tolerances)}, {self.repeats} runs a side)")

    def run(self, data_dir=None, cache_dir=None, log=print):
        base = {"scheme": self.scheme, "n_intervals": self.n_intervals, "formulation": 3}
        try:
            data = load_redundancy_data(self.problem, data_dir, cache_dir)
        except DataUnavailable as exc:
            yield [row(f"{self.problem}/moco/{k}", self.problem, f, m, base, "objective", None,
                       status="skipped", message=f"skipped: {exc}")
                   for k, f, m in (("MocoInverse", "moco", "MocoInverse"), ("ours", "collocation", self.scheme))], {}
            return
        t0 = max(self.window[0], float(data.time[0]))
        t1 = min(self.window[1], float(data.time[-1]))
        base = dict(base, window=[t0, t1])
        paths = GAIT10DOF18MUSC.paths(data_directory(data_dir))
        free = ["pelvis_tilt", "pelvis_tx", "pelvis_ty", "hip_flexion_l", "knee_angle_l", "ankle_angle_l",
                "lumbar_extension"]
        reserves = {c: 150.0 for c in data.coordinates}
        reserves.update({c: 1000.0 for c in free})
        weights = {f"mskbench_reserve_{c}": 1000.0 for c in data.coordinates}
        weights.update({f"mskbench_reserve_{c}": 0.0 for c in free})
        M = data.n_muscles
        for tol in self.tolerances:
            params = dict(base, tolerance=tol)
            moco_id, ours_id = f"{self.problem}/moco/tol={tol:g}/MocoInverse", f"{self.problem}/moco/tol={tol:g}/ours"
            req = {"model": paths["model"], "coordinates": paths["ik"], "external_loads": paths["grf_xml"],
                   "t0": t0, "t1": t1, "mesh_interval": (t1 - t0) / self.n_intervals,
                   "keep_muscles": list(data.muscles), "reserves": reserves, "control_weights": weights,
                   "tendon_dynamics": "implicit", "aux_derivatives": False, "tolerance": tol}
            moco_runs = []
            for _ in range(self.repeats):
                moco, rows = _solve_moco(req, moco_id, self.problem, params, "objective")
                if rows:
                    yield rows, {}
                    return
                moco_runs.append(moco)
            props = next(iter(moco_runs[0]["muscles"].values()))
            ocp = _matched_problem(data, props, ignore_passive_fiber_force=props["ignore_passive_fiber_force"],
                                   window=(t0, t1))
            try:
                solver = CollocationSolver(ocp, self.scheme, self.n_intervals, compile="expand",
                                           ipopt={"tol": tol, "constr_viol_tol": tol})
                guess = arbitrary_guess(ocp)
                results = [solver.solve(guess) for _ in range(self.repeats)]
            except Exception as exc:
                yield [row(ours_id, self.problem, "collocation", self.scheme, params, "converged", None,
                           status="failed", message=f"{type(exc).__name__}: {exc}")], {}
                continue
            ours = results[0]
            ours_runs = [{"success": r.success, "status": r.return_status, "objective": r.objective,
                          "iterations": r.iterations, "wall_s": r.wall_s} for r in results]
            moco_E = np.vstack([moco_runs[0]["columns"][f"/forceset/{m}"] for m in data.muscles])
            d_exc = _common_rms(ours.tu, ours.U[:M], moco_runs[0]["time"], moco_E, t0, t1)
            obj_moco = _median([r["objective"] for r in moco_runs])
            obj_ours = _median([r["objective"] for r in ours_runs])
            rel = abs(obj_ours - obj_moco) / abs(obj_moco)
            p_moco = dict(params, settings=moco_runs[0]["settings"], muscle_properties=props,
                          differences="Moco: all DOFs' dynamics with splined kinematics, other DOFs by "
                                      "cost-free actuators, finite-difference derivatives; ours: OpenSim "
                                      "ID torques at the right hip, knee, ankle, exact derivatives")
            moco_rows, moco_ok = _side_rows(moco_id, self.problem, "moco", "MocoInverse", p_moco, moco_runs, (
                ("cpu_s", _median([r["cpu_s"] for r in moco_runs]), "s"),
                ("solver_duration_s", _median([r["solver_duration_s"] for r in moco_runs]), "s"),
                ("rms_excitation_diff_vs_ours", d_exc, "1"), ("objective_rel_diff_vs_ours", rel, "1")))
            ours_rows, ours_ok = _side_rows(ours_id, self.problem, "collocation", self.scheme,
                                            dict(params, side_by_side="moco", compile=solver.compile), ours_runs,
                                            (("build_s", solver.build_s, "s"),))
            speed = _speed_rows(moco_id, self.problem, p_moco, moco_runs, ours_runs, moco_ok, ours_ok, rel)
            log(f"  tol {tol:g}: MocoInverse {obj_moco:.5f} ({sum(r['success'] for r in moco_runs)}/{self.repeats} "
                f"converged, median {moco_rows[5].value:.2f} s); ours {obj_ours:.5f} "
                f"({sum(r['success'] for r in ours_runs)}/{self.repeats}, {ours_rows[5].value:.3f} s); objective "
                f"rel. diff {rel:.2e}, excitation RMS diff {d_exc:.4f}; speed ratio {speed[0].value}")
            yield moco_rows + speed, {(moco_id, "time"): moco_runs[0]["time"], (moco_id, "excitation"): moco_E,
                                      (moco_id, "muscles"): list(data.muscles)}
            yield ours_rows, {(ours_id, "time"): ours.tu, (ours_id, "excitation"): ours.U[:M],
                              (ours_id, "muscles"): list(data.muscles)}


@dataclass(frozen=True)
class MocoPeerTestStudy(Study):
    """Moco's testMocoInverse (opensim-core OpenSim/Moco/Test) reproduced here."""

    kind = "moco_peer_test"  # its rows are of kind study:moco_peer_test
    problem: str = "moco_test_inverse_18musc"
    folder: str = "opensim-core-moco-tests"
    t0: float = 0.45
    t1: float = 1.0
    mesh_interval: float = 0.025
    tolerance: float = 1e-4
    #: Runs a side (medians; a speed ratio only where every run of both sides converged).
    repeats: int = 3
    n_cases = 2

    @property
    def title(self) -> str:
        return "Moco's testMocoInverse (18-muscle armless model): Moco here and ours vs its stored solution"

    def _paths(self, data_dir):
        import os

        base = os.path.join(data_dir, self.folder)
        return {"model": os.path.join(base, "subject_walk_armless_18musc.osim"),
                "coordinates": os.path.join(base, "subject_walk_armless_coordinates.mot"),
                "external_loads": os.path.join(base, "subject_walk_armless_external_loads.xml"),
                "std": os.path.join(base, "std_testMocoInverse_subject_18musc_solution.sto")}

    def run(self, data_dir=None, cache_dir=None, log=print):
        import os

        data_dir = data_directory(data_dir)
        moco_id, ours_id = f"{self.problem}/MocoInverse", f"{self.problem}/ours"
        params = {"t0": self.t0, "t1": self.t1, "mesh_interval": self.mesh_interval, "tolerance": self.tolerance}
        paths = self._paths(data_dir) if data_dir else None
        if paths is None or not all(os.path.isfile(p) for p in paths.values()):
            msg = ("skipped: needs --data DIR (or MSKBENCH_DATA) with opensim-core-moco-tests/ "
                   "(Moco's testMocoInverse files)")
            yield [row(moco_id, self.problem, "moco", "MocoInverse", params, "rms_controls_vs_stored", None,
                       status="skipped", message=msg)], {}
            return
        t_std, std = solution_controls(paths["std"])
        muscles = [k.split("/")[2] for k in std if k.startswith("/forceset/") and k.count("/") == 2
                   and not k.split("/")[2].startswith(("reserve_", "torque_"))]
        req = {"model": paths["model"], "coordinates": paths["coordinates"],
               "external_loads": paths["external_loads"], "t0": self.t0, "t1": self.t1,
               "mesh_interval": self.mesh_interval, "weld_joints": ["subtalar_r", "subtalar_l", "mtp_r", "mtp_l"],
               "ignore_passive": True, "tendon_dynamics": "implicit", "tolerance": self.tolerance}
        moco_runs = []
        for _ in range(self.repeats):
            moco, rows = _solve_moco(req, moco_id, self.problem, params, "rms_controls_vs_stored")
            if rows:
                yield rows, {}
                return
            moco_runs.append(moco)
        moco = moco_runs[0]
        names = [c for c in moco["controls"] if c in std]
        A = np.vstack([np.interp(t_std, moco["time"], moco["columns"][c]) for c in names])
        B = np.vstack([std[c] for c in names])
        d = rms(A, B)
        moco_rows, moco_ok = _side_rows(moco_id, self.problem, "moco", "MocoInverse",
                                        dict(params, settings=moco["settings"]), moco_runs,
                                        (("rms_controls_vs_stored", d, "1"),))
        log(f"  testMocoInverse here: objective {moco_rows[2].value:.4f} ({moco_rows[4].value:.0f} iterations, "
            f"median {moco_rows[5].value:.1f} s over {self.repeats}); RMS of controls vs stored solution "
            f"{d:.2e} (Moco accepts < 1e-2)")
        # Our solve on the same model and data.
        try:
            ours_rows, ours_runs, ours_ok, series = self._ours(paths, moco, std, t_std, muscles, cache_dir, ours_id,
                                                               params, log)
        except Exception as exc:
            yield moco_rows, {}
            yield [row(ours_id, self.problem, "collocation", "hermite_simpson", params, "converged", None,
                       status="failed", message=f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=3)}")], {}
            return
        rel = next(r.value for r in ours_rows if r.metric == "objective_rel_diff_vs_stored")
        yield moco_rows + _speed_rows(moco_id, self.problem, params, moco_runs, ours_runs, moco_ok, ours_ok,
                                      rel if rel is not None else math.nan), {}
        yield ours_rows, series

    def _ours(self, paths, moco, std, t_std, muscles, cache_dir, cid, params, log):
        coords = [f"{c}_{s}" for s in ("r", "l") for c in ("hip_flexion", "hip_adduction", "hip_rotation",
                                                           "knee_angle", "ankle_angle")]
        data = opensim_redundancy_data(self.problem, paths["model"], paths["coordinates"],
                                       paths["external_loads"], coords, muscles, (self.t0, self.t1),
                                       (self.t0, self.t1), cache_dir=cache_dir)
        # The model's own reserves (weight 1, as every control in Moco's effort goal): hip
        # flexion 35 N m, adduction 100, rotation 35; none at knee and ankle.
        reserve = np.array([{"hip_flexion": 35.0, "hip_adduction": 100.0, "hip_rotation": 35.0}.get(
            c.rsplit("_", 1)[0], 0.0) for c in coords])
        props = moco["muscles"][muscles[0]]
        w_aux = moco["settings"]["implicit_auxiliary_derivatives_weight"] \
            if moco["settings"]["minimize_implicit_auxiliary_derivatives"] else 0.0
        ocp = _matched_problem(data, props, ignore_passive_fiber_force=True, reserve_torque=reserve,
                               reserve_weight=1.0, tendon_force_rate_weight=w_aux)
        n = int(round((self.t1 - self.t0) / self.mesh_interval))
        solver = CollocationSolver(ocp, "hermite_simpson", n, compile="expand",
                                   ipopt={"tol": self.tolerance, "constr_viol_tol": self.tolerance})
        guess = arbitrary_guess(ocp)
        results = [solver.solve(guess) for _ in range(self.repeats)]
        res = results[0]
        runs = [{"success": r.success, "status": r.return_status, "objective": r.objective,
                 "iterations": r.iterations, "wall_s": r.wall_s} for r in results]
        # Moco's stored objective restricted to the terms our problem has: muscle excitations,
        # the hip reserves, and (weight w_aux) the tendon-force derivatives; its pelvis and
        # lumbar actuators are fixed by the kinematics and not part of our problem.
        leg = [k for k in std if k.startswith("/forceset/reserve_hip")]
        aux = [k for k in std if "implicitderiv" in k]
        same_terms = float(np.trapezoid(sum(std[f"/forceset/{m}"] ** 2 for m in muscles)
                                        + sum(std[k] ** 2 for k in leg), t_std)
                           + w_aux * np.trapezoid(sum(std[k] ** 2 for k in aux), t_std))
        rigid = [m for m, pr in moco["muscles"].items() if pr.get("ignore_tendon_compliance")]
        M = data.n_muscles
        E = np.vstack([np.interp(t_std, res.tu, row) for row in res.U[:M]])
        S = np.vstack([std[f"/forceset/{m}"] for m in muscles])
        d = rms(E, S)
        log(f"  ours on testMocoInverse's data: {res.return_status}, objective {res.objective:.4f} "
            f"(Moco's stored solution, same terms: {same_terms:.4f}), {res.iterations} iterations, "
            f"{res.wall_s:.2f} s; RMS of excitations vs Moco's stored solution {d:.4f}")
        p = dict(params, reserve_torque=reserve.tolist(), tendon_force_rate_weight=w_aux,
                 rigid_tendon_in_moco=rigid,
                 differences="ours: OpenSim ID torques at hip (3 DOF), knee, ankle of both legs; pelvis "
                             "and lumbar actuators (fixed by the kinematics) not in our cost; every "
                             f"tendon compliant in ours, rigid in Moco for {rigid}")
        rows, ok = _side_rows(cid, self.problem, "collocation", "hermite_simpson", p, runs, (
            ("rms_excitation_diff_vs_stored", d, "1"), ("moco_stored_objective_same_terms", same_terms, "1"),
            ("objective_rel_diff_vs_stored", abs(res.objective - same_terms) / same_terms, "1")))
        return rows, runs, ok, \
            {(cid, "time"): t_std, (cid, "excitation"): E, (cid, "muscles"): muscles}
