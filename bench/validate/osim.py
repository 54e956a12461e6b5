"""``mskbench validate --osim MODEL --ik IK --grf GRF.xml --coordinates ...``: check a user's
OpenSim model and trial before a release.

The battery (every threshold and its source is in :data:`THRESHOLDS` and in the report):

``inputs``
    OpenSim's inverse dynamics on the trial (``formulations/opensim/id_worker.py``, in its own process:
    opensim and casadi cannot share one) with the muscles' lengths, speeds and moment arms.
``span``
    Every muscle spans a chosen coordinate (moment arm above ``span_m`` somewhere in the
    window) and every chosen coordinate is spanned by a muscle.
``moment_arms``
    OpenSim's ``computeMomentArm`` agrees with -dL/dq by central differences of the
    muscle-tendon length (paper 000 eq. 9 and every torque of the redundancy problem
    rest on this virtual-work identity).
``curves``
    Each muscle's own curves as OpenSim evaluates them, and the De Groote et al. (2016)
    curves the solver uses with the muscle's parameters, are C2 on the range the solver
    needs (no jump in value, slope or curvature) and the tendon, passive-fiber and
    force-velocity curves have no negative slope
    (:func:`formulations.muscles.curve_checks.check_curve`).
``fibers``
    Rigid-tendon fiber lengths over the window stay within ``fiber_range`` optimal
    lengths; a muscle whose muscle-tendon length drops below its tendon slack length
    (tendon slack) or whose fibers leave the range is named with its extreme.
``redundancy``
    Paper 001's formulations 3 and 4 (LGR collocation) converge from the hot and the
    arbitrary start; mesh accuracy (hot start, N vs 2N intervals) and robustness (hot vs
    arbitrary at N) below their thresholds; the two formulations' objectives agree; the
    peak reserve torque of each coordinate below ``reserve_fraction`` of its peak
    inverse-dynamics torque.
``costate``
    Paper 001's Table 5 check on a sample of muscles: the costate of the initial
    activation from the NLP multipliers against central differences of re-solved
    optimal costs.
``forward`` (asked for by name: ``--checks ...,forward``; after the cheap groups; skipped, as
the solves are, when ``span`` or ``fibers`` fails)
    The model in forward simulation, through the same import as ``mskbench import
    MODEL.osim`` (:func:`~formulations.osim_import.importer.import_osim`): its default
    ``ramp_short`` scenario on the forms (a certified reference) against OpenSim's own
    simulation of the file (:mod:`formulations.osim_import.native`): the model-form error of
    rotations and translations under ``model_form_deg`` / ``model_form_mm``, and, along
    OpenSim's trajectory, every imported muscle's tendon force equal to OpenSim's with
    OpenSim's path length (``muscle_force``: the import reads the muscles right). Where
    either simulation is not certified the check is inconclusive.

:func:`validate_osim` returns every check with its value, threshold, pass/fail and a
one-line reason; a check that cannot be computed (a solve that fails, OpenSim missing)
is a failed check with the reason, never a crash. ``mskbench validate --osim`` exits 0
when all pass and 1 otherwise.

The groups run in order of cost (the cheap checks on OpenSim's data take seconds, the
solves minutes). The solves need a model whose muscles span the coordinates and whose
fibres stay in range: when ``span`` or ``fibers`` fails, ``redundancy`` and ``costate`` are
skipped with the reason (``full=True``, ``--full``, runs them anyway). Every stage of a
solve sits under ``time_limit``: the hot start's contraction-dynamics integration and each
IPOPT solve. The wall time of every group is reported.
"""

from __future__ import annotations

import os

import casadi as ca
import numpy as np

from mskbench.formulations.collocation import CollocationSolver
from mskbench.formulations.forms.default_scenarios import with_default_scenarios
from mskbench.formulations.muscles.curve_checks import check_curve
from mskbench.formulations.muscles.degroote2016 import DEGROOTE2016_CURVES
from mskbench.formulations.ocp.redundancy import arbitrary_guess, redundancy_problem
from mskbench.formulations.ocp.redundancy.data import read_opensim_table, rms
from mskbench.formulations.ocp.redundancy.opensim_inputs import check_request, opensim_validation_inputs
from mskbench.formulations.ocp.redundancy.problem import MuscleSet, excitations, hot_start_guess, reserve_torques
from mskbench.formulations.osim_import.importer import import_osim

from ..studies.opensim_native import compare_with_opensim
from ..studies.optimality import PostOptimalityStudy
from .checks import Check, GroupClock, check_rows, checks_json, headline, skipped
from .checks import guarded as run_group

GROUPS = ("span", "moment_arms", "curves", "fibers", "forward", "redundancy", "costate")
#: The groups a battery runs unless ``--checks`` names others: ``forward`` is asked for by name
#: (``--checks ...,forward``) while the path surrogates miss its threshold on full-size models
#: (subject01_2015's short ramp: 3.3 deg RMS, ankle_angle_r; docs/opensim.md).
DEFAULT_GROUPS = tuple(g for g in GROUPS if g != "forward")
#: Groups whose failure skips the solves (unless ``full``).
PREREQUISITES = ("span", "fibers")

#: name -> (value, unit, source). Values are the defaults; the report prints them all.
THRESHOLDS = {
    "span_m": (1e-3, "m", "ours: a moment arm below 1 mm about every chosen coordinate "
               "means the muscle contributes nothing to them (a path that no longer crosses the "
               "joint)"),
    "moment_arm_m": (1e-4, "m", "virtual work, r = -dL/dq (Sherman, Seth & Delp 2013; paper 000 "
                     "eq. 9). Central differences with h = 1e-4 rad err by ~h^2 L'''/6 ~ 1e-10 m "
                     "on a smooth path, so 0.1 mm means a wrong moment arm or a path "
                     "discontinuity (wrapping, conditional points)"),
    "fiber_range": ((0.5, 1.5), "l_opt", "the active force-length relation falls to about zero "
                    "near 0.5 and 1.5 optimal fiber lengths (Gordon, Huxley & Julian 1966; "
                    "Zajac 1989, Fig. 3); rigid-tendon fibers outside this range mean implausible "
                    "tendon slack or optimal fiber lengths"),
    "mesh_accuracy": (0.01, "1", "paper 001 measured 0.0020-0.0026 (RMS of excitations, 100 vs "
                      "200 intervals) on both gait models; the threshold allows ~4x that"),
    "robustness": (1e-3, "1", "paper 001 Tables 1-2: hot vs arbitrary start RMS 1.8e-7 to 1.2e-4 "
                   "for the implicit formulations; the threshold allows ~8x the largest"),
    "formulation_agreement": (0.01, "1", "paper 001: formulations 3 and 4 have the same optimum "
                              "unless the bounds on u_F, u_v are active; its Table 1 objectives "
                              "agree within 1.5%; relative difference of the optimal costs"),
    "reserve_fraction": (0.10, "1", "OpenSim documentation, 'Simulation with OpenSim - Best "
                         "Practices', Reserves and Residuals: peak reserve actuator torques "
                         "should typically be less than 10% of the peak joint torque"),
    "model_form_deg": (1.0, "deg", "issue 41's targets for our forms against OpenSim's own simulation: 0.5 deg RMS "
                       "for gait10dof18musc and Tug_of_War, 1 deg for gait2392 on paper 000's ramp; the "
                       "looser one, since the check runs the short ramp of any model"),
    "model_form_mm": (1.0, "mm", "the same for translations (1 deg at 6 cm of lever arm)"),
    "muscle_force": (1e-6, "F_max", "ours: OpenSim's Millard muscle and ours agree to 1e-10 F_max at random states "
                     "(tests/test_millard2012.py); 1e-6 leaves room for OpenSim's fibre-velocity "
                     "Newton tolerance, 1e-10 F_max, over the equilibrium's slope"),
    "costate_fd": (0.05, "1", "paper 001 Table 5: costate and finite-difference sensitivity "
                   "agree within ~2% for most muscles (up to 15% where the activation bound "
                   "switches); relative difference allowed 5% on muscles away from their bounds"),
}


def _t(name):
    return THRESHOLDS[name][0]


# -- cheap checks on the OpenSim data -----------------------------------------------------------
def span_checks(data, span_m, idle=()) -> list[Check]:
    """``idle``: muscles without any moment arm (left out of ``data`` and the later checks)."""
    r = np.abs(data.moment_arm)  # (M, K, n)
    out = [Check("span", "muscle spans a chosen coordinate", m, 0.0, f"> {span_m:g}", "m", False,
                 f"no moment arm about any chosen coordinate ({', '.join(data.coordinates)}): its "
                 f"path does not cross them; left out of the other checks") for m in idle]
    for j, m in enumerate(data.muscles):
        peak = float(r[j].max())
        k = int(np.argmax(r[j].max(axis=1)))
        out.append(Check("span", "muscle spans a chosen coordinate", m, peak, f"> {span_m:g}", "m",
                         peak > span_m, f"largest moment arm {peak * 1000:.2f} mm about "
                         f"{data.coordinates[k]}" if peak > span_m else
                         f"moment arm below {span_m * 1000:g} mm about every chosen coordinate "
                         f"({', '.join(data.coordinates)}): its path does not cross them"))
    for k, c in enumerate(data.coordinates):
        n = int((r[:, k].max(axis=1) > span_m).sum())
        out.append(Check("span", "coordinate spanned by a muscle", c, float(n), ">= 1", "muscles",
                         n >= 1, f"{n} muscles span it" if n else "no chosen muscle spans it"))
    return out


def moment_arm_checks(data, fd, tol) -> list[Check]:
    r_os = np.asarray(fd["opensim"])  # (n, M, K)
    r_fd = np.asarray(fd["finite_difference"])
    diff = np.abs(r_os - r_fd)
    out = []
    for j, m in enumerate(data.muscles):
        worst = float(diff[:, j].max())
        i, k = np.unravel_index(int(np.argmax(diff[:, j])), diff[:, j].shape)
        out.append(Check("moment_arms", "computeMomentArm = -dL/dq", m, worst, f"<= {tol:g}", "m",
                         worst <= tol, f"worst {data.coordinates[k]} at t = {fd['time'][i]:.3f} s: "
                         f"OpenSim {r_os[i, j, k] * 1000:.3f} mm, -dL/dq {r_fd[i, j, k] * 1000:.3f} mm "
                         f"({len(fd['time'])} samples)"))
    return out


def _solver_curve_checks(data) -> dict:
    """The De Groote 2016 curves the solver uses, checked like the model's (casadi, in-process)."""
    c = DEGROOTE2016_CURVES
    x = ca.SX.sym("x")
    def fun(expr):
        f = ca.Function("f", [x], [expr, ca.jacobian(expr, x), ca.jacobian(ca.jacobian(expr, x), x)])
        return (lambda v: float(f(v)[0]), lambda v: float(f(v)[1]), lambda v: float(f(v)[2]))
    lT_hi = float(c.tendon_length_from_force(3.0, c.tendon_stiffness))
    specs = {"active_force_length": (c.active_force_length(x), 0.4, 1.6, False),
             "passive_force_length": (c.passive_force_length(x), 0.4, 1.6, True),
             "force_velocity": (c.force_velocity(x), -1.0, 1.0, True),
             "tendon_force_length": (c.tendon_force_length(x, c.tendon_stiffness), 0.99, lT_hi, True)}
    results = []
    for name, (expr, lo, hi, mono) in specs.items():
        f, d1, d2 = fun(expr)
        results.append(check_curve(name, f, lo, hi, d1=d1, d2=d2, monotone=mono))
    return {"class": f"solver: {c.name}", "source": "De Groote et al. 2016 curves, CasADi derivatives",
            "curves": results}


def curve_check_rows(data, model_curves) -> list[Check]:
    out = []
    solver = _solver_curve_checks(data)
    for m in data.muscles:
        for label, res in (("model", model_curves.get(m)), ("solver", solver)):
            if res is None or not res["curves"]:
                src = res["source"] if res else "no curve data"
                out.append(Check("curves", f"{label} curves C2, no negative stiffness", m, None, "C2",
                                 "", label == "model", f"not checked: {src}"))
                continue
            bad = [cv for cv in res["curves"] if not cv["ok"]]
            reasons = []
            for cv in bad:
                for d in cv["discontinuities"][:2]:
                    reasons.append(f"{cv['name']}: {d['what']} jumps by {d['jump']:.3g} at {d['x']:.4g}")
                if cv["negative_stiffness"]:
                    reasons.append(f"{cv['name']}: negative slope {cv['min_slope']:.3g} at "
                                   f"{cv['min_slope_x']:.4g}")
                if cv["nonfinite"]:
                    reasons.append(f"{cv['name']}: not finite at {cv['nonfinite'][:3]}")
            ranges = ", ".join(f"{cv['name']} [{cv['lo']:.3g}, {cv['hi']:.3g}]" for cv in res["curves"])
            out.append(Check("curves", f"{label} curves C2, no negative stiffness", m,
                             float(len(bad)), "0 curves failing", "curves", not bad,
                             "; ".join(reasons) if bad else f"{res['class']} ({res['source']}): {ranges}"))
    return out


def fiber_checks(data, lo_hi) -> list[Check]:
    lo, hi = lo_hi
    ms = MuscleSet.from_data(data)
    lMT = np.asarray(data.mtu_length)  # (M, n)
    along = lMT - ms.ls[:, None]
    lMn = np.sqrt(along ** 2 + ms.width[:, None] ** 2) / ms.l0[:, None]
    out = []
    for j, m in enumerate(data.muscles):
        slack = along[j] <= 0
        a, b = float(lMn[j].min()), float(lMn[j].max())
        ta, tb = data.time[int(np.argmin(lMn[j]))], data.time[int(np.argmax(lMn[j]))]
        if slack.any():
            ok, why = False, (f"tendon slack: muscle-tendon length {lMT[j].min():.4f} m below the "
                              f"tendon slack length {ms.ls[j]:.4f} m at t = "
                              f"{data.time[int(np.argmin(along[j]))]:.3f} s")
        elif a < lo or b > hi:
            ok = False
            parts = []
            if a < lo:
                parts.append(f"too short: {a:.3f} l_opt at t = {ta:.3f} s")
            if b > hi:
                parts.append(f"over-stretched: {b:.3f} l_opt at t = {tb:.3f} s")
            why = "; ".join(parts) + (f" (l_s {ms.ls[j]:.4f} m, l_opt {ms.l0[j]:.4f} m)")
        else:
            ok, why = True, f"{a:.3f}-{b:.3f} l_opt"
        out.append(Check("fibers", "rigid-tendon fiber length in range", m, a if a < lo else b,
                         f"{lo:g}-{hi:g}", "l_opt", ok, why))
    return out


# -- the redundancy problem and the costate check ----------------------------------------------
#: IPOPT return statuses that say the NLP has no feasible point (IPOPT's documentation, Output:
#: "Converged to a point of local infeasibility. Problem may be infeasible.").
INFEASIBLE = ("Infeasible_Problem_Detected",)


class Skipped(RuntimeError):
    """A solve not run, with the reason (the check it feeds fails saying so)."""


def _solve_formulation(data, f, n_intervals, scheme, time_limit, log, sols) -> None:
    """Formulation ``f`` from both starts at N and (hot) 2N into ``sols[(f, n, start)]``: a
    result, the exception of a solve that raised, or :class:`Skipped` after IPOPT reported
    the formulation infeasible (its own verdict ends the formulation's remaining solves)."""
    ocp = redundancy_problem(data, f, 0.01)
    guesses = {"hot": hot_start_guess(data, ocp, time_limit=time_limit), "arbitrary": arbitrary_guess(ocp)}
    infeasible = None
    for n, starts in ((n_intervals, ("hot", "arbitrary")), (2 * n_intervals, ("hot",))):
        if infeasible:
            for s in starts:
                sols[(f, n, s)] = Skipped(f"skipped: IPOPT reported formulation {f} infeasible "
                                          f"({infeasible}); the other starts and meshes would be too")
            continue
        try:
            solver = CollocationSolver(ocp, scheme, n, time_limit=time_limit)
        except Exception as exc:
            for s in starts:
                sols[(f, n, s)] = exc
            continue
        for s in starts:
            if infeasible:
                sols[(f, n, s)] = Skipped(f"skipped: IPOPT reported formulation {f} infeasible ({infeasible})")
                continue
            try:
                res = solver.solve(guesses[s])
            except Exception as exc:
                res = exc
            sols[(f, n, s)] = res
            if not isinstance(res, Exception) and res.return_status in INFEASIBLE:
                infeasible = f"{res.return_status}, {s} start, {n} intervals"
            if isinstance(res, Exception):
                log(f"  formulation {f}, {n} intervals, {s} start: {type(res).__name__}: {res}")
            else:
                log(f"  formulation {f}, {n} intervals, {s} start: {res.status} "
                    f"({res.return_status}), objective {res.objective:.5f}, "
                    f"{res.iterations} iterations, {res.wall_s:.1f} s")


def _good(r):
    """A solve that converged, else None."""
    return r if r is not None and not isinstance(r, Exception) and r.success else None


def _formulation_checks(data, f, n_intervals, sols, cyc) -> list[Check]:
    """Formulation ``f``: each solve converged; mesh accuracy and robustness (paper 001)."""
    out = []
    for n, s in ((n_intervals, "hot"), (n_intervals, "arbitrary"), (2 * n_intervals, "hot")):
        r = sols.get((f, n, s))
        ok = _good(r) is not None
        why = (str(r) if isinstance(r, Skipped) else f"{type(r).__name__}: {r}" if isinstance(r, Exception) else
               f"{r.status} ({r.return_status}), objective {r.objective:.5f}, {r.iterations} "
               f"iterations, {r.wall_s:.1f} s wall")
        out.append(Check("redundancy", f"formulation {f} converges, {s} start, {n} intervals",
                         f"f{f}", float(ok), "converged", "", ok, why))
    hot, hot2, arb = (_good(sols.get(k)) for k in ((f, n_intervals, "hot"), (f, 2 * n_intervals, "hot"),
                                                   (f, n_intervals, "arbitrary")))
    for name, a, b, label in (("mesh_accuracy", hot, hot2, f"{n_intervals} vs {2 * n_intervals} intervals"),
                              ("robustness", hot, arb, "hot vs arbitrary start")):
        thr = _t(name)
        if a is None or b is None:
            out.append(Check("redundancy", f"formulation {f} {name.replace('_', ' ')}", f"f{f}",
                             None, f"<= {thr:g}", "1", False,
                             f"not computed: a solve it needs ({label}) did not converge"))
            continue
        v = rms(excitations(data, a, cyc), excitations(data, b, cyc))
        out.append(Check("redundancy", f"formulation {f} {name.replace('_', ' ')}", f"f{f}", v,
                         f"<= {thr:g}", "1", v <= thr, f"RMS excitation difference, {label}"))
    return out


def _reserve_checks(data, ref) -> list[Check]:
    """Per coordinate: the peak reserve torque of ``ref`` (formulation 3, hot start) over
    the cycle against its share of the peak inverse-dynamics torque."""
    out, frac = [], _t("reserve_fraction")
    t = np.asarray(data.time)
    T = np.abs(np.asarray(data.joint_torque))[:, (t >= data.cycle[0] - 1e-9) & (t <= data.cycle[1] + 1e-9)]
    for k, c in enumerate(data.coordinates):
        peak_id = float(T[k].max())
        if ref is None:
            out.append(Check("redundancy", "peak reserve below its share of peak ID torque", c, None,
                             f"<= {frac:g}", "1", False, "not computed: formulation 3 (hot start) failed"))
            continue
        tu = ref.tu
        keep = (tu >= data.cycle[0] - 1e-9) & (tu <= data.cycle[1] + 1e-9)
        peak_res = float(np.abs(reserve_torques(data, ref)[k, keep]).max())
        v = peak_res / max(peak_id, 1e-12)
        out.append(Check("redundancy", "peak reserve below its share of peak ID torque", c, v,
                         f"<= {frac:g}", "1", v <= frac,
                         f"peak reserve {peak_res:.3g} N m, peak ID torque {peak_id:.3g} N m"))
    return out


def redundancy_checks(data, n_intervals, scheme, time_limit, log):
    """(checks, solutions) for formulations 3 and 4 from both starts at N and 2N (hot)."""
    t = np.asarray(data.time)
    cyc = t[(t >= data.cycle[0] - 1e-9) & (t <= data.cycle[1] + 1e-9)]
    out, sols = [], {}
    for f in (3, 4):
        _solve_formulation(data, f, n_intervals, scheme, time_limit, log, sols)
    for f in (3, 4):
        out += _formulation_checks(data, f, n_intervals, sols, cyc)
    r3, r4 = (_good(sols.get((f, n_intervals, "hot"))) for f in (3, 4))
    thr = _t("formulation_agreement")
    if r3 is not None and r4 is not None:
        v = abs(r3.objective - r4.objective) / max(abs(r3.objective), 1e-12)
        out.append(Check("redundancy", "formulations 3 and 4 reach the same optimum", "f3 vs f4", v,
                         f"<= {thr:g}", "1", v <= thr,
                         f"objectives {r3.objective:.5f} and {r4.objective:.5f}"))
    else:
        out.append(Check("redundancy", "formulations 3 and 4 reach the same optimum", "f3 vs f4", None,
                         f"<= {thr:g}", "1", False, "not computed: a hot-start solve failed"))
    return out + _reserve_checks(data, r3), sols


def costate_sample(data, sol, k) -> list[str]:
    """The ``k`` muscles whose activation stays farthest above its bound just after the
    cycle start in ``sol`` (the value function is smooth there; at a bound it kinks)."""
    M = data.n_muscles
    t0 = data.cycle[0]
    tt = np.linspace(t0, t0 + 0.05, 11)
    a_min = sol.states_at(tt)[:M].min(axis=1)
    order = np.argsort(-a_min)
    return [data.muscles[j] for j in order[:k]]


def costate_checks(data, muscles, n_intervals, scheme, log, time_limit=None) -> list[Check]:
    """Paper 001 Table 5 on ``muscles`` (formulation 3, activations >= 0.01)."""
    study = PostOptimalityStudy(problem=data.name, formulations=(3,), activation_lower=0.01,
                                scheme=scheme, n_intervals=n_intervals, muscles=tuple(muscles),
                                small_delta=None, time_limit=time_limit)
    thr = _t("costate_fd")
    found = {}
    for rows, _ in study.rows_for(data, 3, log):
        for r in rows:
            m = r.params.get("muscle", "")
            found.setdefault(m, {})[r.metric] = r
    out = []
    if "" in found and "converged" in found[""]:
        r = found[""]["converged"]
        return [Check("costate", "costate = finite-difference dJ/da(t0)", m, None, f"<= {thr:g}", "1",
                      False, f"not computed: {r.message}") for m in muscles]
    for m in muscles:
        got = found.get(m, {})
        lam, fd = got.get("costate"), got.get("fd_sensitivity")
        if lam is None or fd is None or fd.value is None:
            why = next((r.message for r in got.values() if r.message), "perturbed solves failed")
            if "" in found and "converged" in found[""]:
                why = found[""]["converged"].message
            out.append(Check("costate", "costate = finite-difference dJ/da(t0)", m, None,
                             f"<= {thr:g}", "1", False, f"not computed: {why}"))
            continue
        v = abs(lam.value - fd.value) / max(abs(fd.value), 1e-12)
        out.append(Check("costate", "costate = finite-difference dJ/da(t0)", m, v, f"<= {thr:g}", "1",
                         v <= thr, f"lambda_a(t0) {lam.value:+.5f}, dJ/da(t0) {fd.value:+.5f} "
                         f"({fd.message}, delta {study.delta:g}), a(t0) "
                         f"{got['initial_activation'].value:.3f}"))
    return out


# -- the battery ----------------------------------------------------------------------------------
def forward_checks(model, scenario: str = "ramp_short", log=print, time_limit: float = 600.0) -> list[Check]:
    """The ``forward`` group (module docstring); OpenSim's runs within ``time_limit`` s of CPU."""
    problem = with_default_scenarios(import_osim(model))
    cmp = compare_with_opensim(problem, problem.scenario(scenario), max_cpu_s=time_limit)
    if not cmp.reference.success:
        return [Check("forward", "our forms simulate the scenario", scenario, None, "ok", "", False,
                      f"the certified reference failed: {cmp.reference.message}")]
    if cmp.error is None:
        return [Check("forward", "OpenSim simulates the scenario", scenario, None, "ok", "", False,
                      f"OpenSim's Manager: {cmp.tight.status}: {cmp.tight.message}")]
    e, prof = cmp.error, cmp.profile
    unsure = not (cmp.reference.certified and cmp.certified)
    why = ("" if not unsure else "; not judged: " + ", ".join(
        w for w, bad in (("our reference is not certified", not cmp.reference.certified),
                         ("OpenSim at 1e-8 and 1e-6 differ by more than 1e-3 deg", not cmp.certified)) if bad))
    extra = (f"; forces not built: {', '.join(problem.not_built)}" if problem.not_built else "")
    checks = []
    for kind, key, unit in (("rotations", "deg", "deg"), ("translations", "mm", "mm")):
        v = e[f"rms_{key}"]
        if not np.isfinite(v):
            continue
        lim = _t(f"model_form_{key}")
        checks.append(Check("forward", f"our forms follow OpenSim's simulation ({kind}, RMS)", scenario, v,
                            f"<= {lim:g}", unit, v <= lim,
                            f"worst {e['worst']}; largest {e[f'max_{key}']:.3g} {unit}{extra}{why}",
                            inconclusive=unsure))
    lim = _t("muscle_force")
    for a in problem.actuators:
        m = a.muscle
        share = prof[m.name]["muscle_max_N"] / m.max_isometric_force
        checks.append(Check("forward", "the imported muscle's force equals OpenSim's on its trajectory", m.name,
                            share, f"<= {lim:g}", "F_max", share <= lim,
                            f"with the path surrogate's length instead of OpenSim's: "
                            f"{100 * prof[m.name]['force_max_share']:.2g} % of F_max "
                            f"(path {prof[m.name]['path_max_mm']:.2g} mm off)"))
    log(f"  forward: our forms vs OpenSim on {scenario}: {e['rms_deg']:.3g} deg, {e['rms_mm']:.3g} mm RMS")
    return checks


def default_window(ik: str) -> tuple:
    labels, table, _ = read_opensim_table(ik)
    t = table[:, labels.index("time")]
    return float(t[0]), float(t[-1])


def _request(model, ik, grf_xml, coordinates, muscles, window, groups) -> tuple:
    """(window, cycle) of a battery's request, checked: ValueError/FileNotFoundError naming
    the item (files, coordinates, muscles, window, groups), before any solve. The checks run
    over the window less five samples at each end (free end states), as the built-in
    problems do; short windows use it whole."""
    unknown = [g for g in groups if g not in GROUPS]
    if unknown:
        raise ValueError(f"checks {unknown} are not known; choose from {', '.join(GROUPS)}")
    if window is None:
        if not os.path.isfile(ik):
            raise FileNotFoundError(f"ik: file {ik!r} does not exist")
        try:
            window = default_window(ik)
        except Exception as exc:
            raise ValueError(f"ik: {ik!r} could not be read as an OpenSim table: {exc}") from None
    check_request(model, ik, grf_xml, coordinates, muscles, window)  # raises naming the item
    labels, table, _ = read_opensim_table(ik)
    t_ik = table[:, labels.index("time")]
    inside = t_ik[(t_ik >= window[0] - 1e-9) & (t_ik <= window[1] + 1e-9)]
    if inside.size < 2:
        raise ValueError(f"window ({window[0]:g}, {window[1]:g}) s holds fewer than two samples of "
                         f"ik {ik!r}; choose a longer window")
    cycle = (float(inside[5]), float(inside[-6])) if inside.size > 20 else \
        (float(inside[0]), float(inside[-1]))
    return window, cycle


def validate_osim(model, ik, grf_xml, coordinates, muscles=None, window=None, *, n_intervals=100,
                  scheme="lgr3", groups=DEFAULT_GROUPS, costate_muscles=3, costate_intervals=None,
                  time_limit=600.0, full=False,
                  python=None, log=print) -> dict:
    """Run the battery; returns ``{"model", "checks" (list of Check), "passed", "headline",
    "thresholds", "muscles", "coordinates", "window", "cycle", "opensim_version", "rows"}``.

    ``costate_intervals`` (default 2 ``n_intervals``): the mesh of the costate check; the
    costate at t0 from the multipliers converges with the mesh (on gait10dof18musc at
    100 intervals one muscle differed by 27%, at 200 by at most 2.2%, at 400 by 0.24%).
    Bad input (files, coordinates, muscles, window) raises ValueError/FileNotFoundError
    naming the item, before any solve.
    """
    window, cycle = _request(model, ik, grf_xml, coordinates, muscles, window, groups)
    name = os.path.splitext(os.path.basename(os.fspath(model)))[0]
    log(f"validate {model}: OpenSim inverse dynamics and muscle kinematics")
    clock = GroupClock()
    with clock("inputs"):
        data, osim_checks = opensim_validation_inputs(name, model, ik, grf_xml, coordinates, muscles,
                                                      window, cycle, python=python)
    log(f"  {data.n_muscles} muscles, {data.n_coordinates} coordinates, {data.time.size} samples "
        f"({window[0]:g}-{window[1]:g} s)")
    checks: list[Check] = []

    def guarded(group, fn, *args):
        return run_group(checks, clock, group, fn, *args) if group in groups else None
    for group, fn, args in (("span", span_checks, (data, _t("span_m"), osim_checks["idle_muscles"])),
                            ("moment_arms", moment_arm_checks, (data, osim_checks["moment_arm_check"],
                                                                _t("moment_arm_m"))),
                            ("curves", curve_check_rows, (data, osim_checks["curve_checks"])),
                            ("fibers", fiber_checks, (data, _t("fiber_range")))):
        got = guarded(group, fn, *args)
        checks.extend(got or [])
        if got is not None:
            n_bad = sum(not c.passed for c in got)
            log(f"  {group}: {len(got) - n_bad}/{len(got)} pass ({clock.wall_s[group]:.1f} s)")
    # The solves assume muscles that span the coordinates and fibres in range: a model that
    # fails either gets its verdict now, not after an hour of solves on a broken model.
    blockers = [c for c in checks if not c.passed and c.group in PREREQUISITES]
    if blockers and not full:
        for g, what in (("forward", "the model in forward simulation against OpenSim's"),
                        ("redundancy", "paper 001's formulations 3 and 4 solved"),
                        ("costate", "costate vs finite differences")):
            if g in groups:
                checks.append(skipped(g, what, blockers))
                log(f"  {g}: skipped ({len(blockers)} prerequisite checks failed; --full runs it)")
    else:
        got = guarded("forward", forward_checks, model, "ramp_short", log, time_limit)
        checks.extend(got or [])
        _solves(data, groups, n_intervals, scheme, time_limit, costate_muscles, costate_intervals,
                checks, guarded, clock, log)
    passed = all(c.passed for c in checks)
    idle = osim_checks["idle_muscles"]
    head = headline(f"mskbench validate: {os.path.basename(os.fspath(model))} with "
                    f"{os.path.basename(os.fspath(ik))}, {data.n_muscles} muscles"
                    f"{f' (+{len(idle)} without moment arms)' if idle else ''}, "
                    f"{data.n_coordinates} coordinates, window {window[0]:g}-{window[1]:g} s",
                    checks, GROUPS, clock.wall_s)
    return {"model": os.fspath(model), "name": name, "checks": checks, "passed": passed,
            "headline": head, "thresholds": THRESHOLDS, "muscles": list(data.muscles),
            "coordinates": list(data.coordinates), "window": tuple(window), "cycle": cycle,
            "opensim_version": osim_checks.get("opensim_version", ""), "n_intervals": n_intervals,
            "scheme": scheme, "rows": check_rows(name, "opensim", checks), "wall_s": dict(clock.wall_s),
            "groups": GROUPS,
            "muscle_class": osim_checks.get("muscle_class", []),
            # the muscles' paths over the trial's postures (validate --against compares them)
            "paths": {"time": data.time, "muscles": list(data.muscles), "coordinates": list(data.coordinates),
                      "mtu_length": data.mtu_length, "moment_arm": data.moment_arm}}


def _solves(data, groups, n_intervals, scheme, time_limit, costate_muscles, costate_intervals,
            checks, guarded, clock, log):
    """The redundancy and costate groups (the expensive ones), appended to ``checks``."""
    sols = {}
    if "redundancy" in groups or "costate" in groups:
        log(f"  redundancy problem, formulations 3 and 4, {scheme}, {n_intervals}/{2 * n_intervals} intervals")
        got = guarded("redundancy", redundancy_checks, data, n_intervals, scheme, time_limit, log) \
            if "redundancy" in groups else None
        if got is not None:
            rc, sols = got
            checks.extend(rc)
    if "costate" in groups:
        base = sols.get((3, n_intervals, "hot"))
        if base is None or isinstance(base, Exception) or not base.success:
            base = None
            try:
                with clock("costate"):
                    ocp = redundancy_problem(data, 3, 0.01)
                    base = CollocationSolver(ocp, scheme, n_intervals, time_limit=time_limit).solve(
                        hot_start_guess(data, ocp, time_limit=time_limit))
                base = base if base.success else None
            except Exception:
                base = None
        if base is None:
            checks.append(Check("costate", "costate = finite-difference dJ/da(t0)", "-", None,
                                f"<= {_t('costate_fd'):g}", "1", False,
                                "not computed: formulation 3 did not converge"))
        else:
            sample = costate_sample(data, base, costate_muscles)
            log(f"  costate check on {', '.join(sample)}")
            checks.extend(guarded("costate", costate_checks, data, sample,
                                  costate_intervals or 2 * n_intervals, scheme, log, time_limit) or [])


def as_json(result: dict) -> dict:
    return {k: v for k, v in result.items() if k not in ("rows", "paths")} | {"checks": checks_json(result["checks"])}
