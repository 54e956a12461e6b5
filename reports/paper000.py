"""The report's paper 000 section: its headline test beside the paper, at its own scale.

Paper 000 (van den Bogert et al. 2011, section 3.2) ran its test on the DAS3 shoulder-arm
model (thorax fixed, 11 DOF, scapulothoracic contact of 20 kN/m, 138 muscle elements with
polynomial paths, 298 states): from the passive equilibrium, all excitations ramp to
their maximum by 0.2 s, hold until 2.0 s, switch off, continue to 4.0 s. Its figures
(quoted in :data:`PAPER`) stand beside ours for every problem of the run with that
scenario: ``das3``, the paper's own model built from the DAS3 project's files (scenario
``paper000``; with :class:`~bench.studies.das3.Das3Study`'s checks against OpenSim, the
paper's own measure against ode23, and Fig. 5a's joint angles), ``stiff_arm``, built as
stiff as the paper's, and ``myoarm``, the closest other public model (scenario ``ramp``).
Where das3's numbers differ from the paper's, the reasons are written from the run's own
measurements (:func:`das3_why`).
"""

from __future__ import annotations


import numpy as np
import pandas as pd

from .format import table as html_table
from .format import text as esc
from .format import value as fmt

#: Paper 000's figures (section 3.2, Table 2 and the text around them).
PAPER = {"states": 298, "rosenbrock1_rms_3ms_deg": 0.11, "rosenbrock1_stable": "stable at 3 ms, unstable at 6 ms",
         "explicit_step_s": 2e-6, "cost_per_step_s": 2.7e-3, "cost_split": "1.2 ms residual and three Jacobians "
         "+ 1.5 ms linear solve (2011 hardware)"}
SCENARIO = "ramp"
#: das3 on each of its path sets (formulations.problems.das3.VARIANTS), then the others.
DAS3 = ("das3", "das3_2019", "das3_osim")
PROBLEMS = (*DAS3, "stiff_arm", "myoarm")
#: Each problem's scenario of paper 000's test.
SCENARIOS = {**{p: "paper000" for p in DAS3}, "stiff_arm": "ramp", "myoarm": "ramp"}
#: What each das3 path set is (the report's words for formulations.problems.das3.PATH_SETS).
PATH_SET = {"das3": "musclepoly.txt (2022), the paths paper 000's model ran on",
            "das3_2019": "musclepoly_2019.txt, fitted to das3.osim itself",
            "das3_osim": "mskbench's own fit to das3.osim's paths"}
#: Why our numbers differ from the paper's, per problem.
WHY = {
    "stiff_arm": "a planar chain built to be as stiff as paper 000's model (its stiffest elements), "
                 "not DAS3: fewer states, no contact, our own muscle set.",
    "myoarm": "MyoSuite's arm is the closest public model but not DAS3: its scapula moves by joint "
              "couplings (eliminated) instead of DAS3's scapulothoracic contact ellipsoid of "
              "20 kN/m, the stiffest element of the paper's model and the reason for its 2 us "
              "explicit steps; contact is off in every form here; it has a hand and fingers "
              "(27 independent coordinates after 11 couplings, 63 muscles, 180 states against "
              "11 DOF, 138 elements, 298 states); and no uniform excitation level keeps its "
              "fingers off their limits (flexors outweigh extensors), so its level is small and "
              "it moves less than the paper's arm at maximal excitation.",
}


def _one(table: pd.DataFrame, problem: str, form: str, method: str, which: str | float) -> dict:
    """The sweep summary (``which`` "summary") or the case at step ``which`` (s) of a
    (problem, form, method) on paper 000's scenario."""
    scenario = SCENARIOS.get(problem, SCENARIO)
    sel = table[(table["problem"] == problem) & (table["form"] == form) & (table["method"] == method)
                & (table["kind"] == ("summary" if which == "summary" else "case"))
                # summaries before the scenario was in their params: their case id names it
                & pd.Series([p.get("scenario", scenario if f"/{scenario}/" in c else None) == scenario
                             for p, c in zip(table["params"], table["case_id"])], index=table.index, dtype=bool)]
    if which != "summary":
        sel = sel[np.isclose(sel["step_s"].astype(float), float(which), rtol=1e-9)]
    return sel.iloc[0].to_dict() if len(sel) else {}


def paper000_rows(table: pd.DataFrame, problem: str) -> dict | None:
    """Our figures of paper 000's test on ``problem`` (None if the run does not hold it)."""
    ros = _one(table, problem, "implicit", "rosenbrock1", "summary")
    if not ros:
        return None
    at3 = _one(table, problem, "implicit", "rosenbrock1", 0.003)
    at6 = _one(table, problem, "implicit", "rosenbrock1", 0.006)
    summaries = {m: _one(table, problem, "explicit", m, "summary") for m in ("explicit_euler", "rk4")}
    explicit = {m: d.get("max_stable_step_s") for m, d in summaries.items()}
    scal = table[(table["kind"] == "study:scaling") & (table["problem"] == problem) & (table["status"] == "ok")]
    out = {"states": None, "rms_3ms": at3.get("rms_error_deg"), "stable_3ms": at3.get("stable"),
           "stable_6ms": at6.get("stable"), "max_stable": ros.get("max_stable_step_s"),
           "explicit": explicit, "explicit_ran": {(m, bool(d)) for m, d in summaries.items()},
           "cost_3ms": at3.get("cpu_s_per_step"), "realtime_3ms": at3.get("realtime_factor"),
           "cpu_per_sim_1deg": ros.get("cpu_per_sim_s_at_1deg"), "step_1deg": ros.get("step_for_1deg_s"),
           "split": None}
    best_explicit = max((v for v in explicit.values() if v is not None and v == v), default=None)
    out["ratio"] = (out["max_stable"] / best_explicit if out["max_stable"] and best_explicit else None)
    kern = table[(table["problem"] == problem) & (table["case_id"] == f"{problem}/implicit/kernels")]
    calls = at3.get("params", {}).get("kernel_calls_per_step", {}) if at3 else {}
    if not len(scal) and len(kern) and calls:  # no scaling study: the run's own kernel timings
        k = kern.iloc[0].to_dict()
        model = (calls.get("jacobians", 0) * k.get("kernel_s_jacobians", np.nan)
                 + calls.get("residual", 0) * k.get("kernel_s_residual", np.nan))
        lin = (calls.get("factorizations", 0) * k.get("kernel_s_factorizations", np.nan)
               + calls.get("linear_solves", 0) * k.get("kernel_s_linear_solves", np.nan))
        out["split"] = (model, lin, at3.get("params", {}).get("linear_solver", ""))
    if problem in DAS3:
        out["states"] = 298 if at3 else None
        out.update(_das3_study(table, problem))
    if len(scal):
        s = scal.iloc[0].to_dict()
        out["states"] = s.get("n_states")
        solver = at3.get("params", {}).get("linear_solver", "dense") if at3 else "dense"
        if calls:
            model = (calls.get("jacobians", 0) * s["kernel_s_jacobians"]
                     + calls.get("residual", 0) * s["kernel_s_residual"])
            lin = (calls.get("factorizations", 0) * s[f"kernel_s_factor_{solver}"]
                   + calls.get("linear_solves", 0) * s[f"kernel_s_solve_{solver}"])
            out["split"] = (model, lin, solver)
    return out


def _das3_study(table: pd.DataFrame, problem: str = "das3") -> dict:
    """What :class:`~bench.studies.das3.Das3Study` measured on ``problem`` (empty where it did
    not run)."""
    study = table[(table["kind"] == "study:das3") & (table["problem"] == problem)]
    out = {}
    if not len(study):
        return out
    by_case = {r["case_id"]: r for r in study.to_dict("records")}
    checks = by_case.get(f"{problem}/checks", {})
    out["checks"] = {k: checks.get(k) for k in ("mass_matrix_rel", "inverse_dynamics_rel", "body_origin_m",
                                                "station_m")}
    paths = [r.get("path_rms_mm") for c, r in by_case.items() if c.startswith(f"{problem}/checks/paths/")]
    paths = np.array([v for v in paths if v is not None and v == v], float)
    if paths.size:
        worst = max((c for c in by_case if c.startswith(f"{problem}/checks/paths/")),
                    key=lambda c: by_case[c].get("path_rms_mm") or 0)
        out["paths"] = {"median_mm": float(np.median(paths)), "within_5mm": int(np.sum(paths <= 5)),
                        "beyond_20mm": int(np.sum(paths > 20)), "n": int(paths.size),
                        "worst": (worst.rsplit("/", 1)[1], float(by_case[worst]["path_rms_mm"]))}
    exp = next((r for c, r in by_case.items() if c.endswith("/experiment")), {})
    out["rk23"] = {k: exp.get(k) for k in ("rk23_mean_step_s", "rk23_rms_error_deg", "rk23_cpu_s")}
    out["rk23_status"] = (exp.get("status"), exp.get("message"))
    for c, r in by_case.items():
        if "/experiment/h=" in c and abs(float(c.rsplit("=", 1)[1]) - 0.003) < 1e-12:
            out["vs_rk23_3ms"] = r.get("rosenbrock1_rms_vs_rk23_deg")
            out["vs_ref_3ms"] = r.get("rosenbrock1_rms_vs_reference_deg")
            out["phases_3ms"] = {p: r.get(f"rosenbrock1_rms_{p}_deg") for p in ("ramp", "hold", "release", "settle")
                                 if r.get(f"rosenbrock1_rms_{p}_deg") is not None}
    out["ranges"] = {k[len("reference_range_"):-len("_deg")]: v for k, v in exp.items()
                     if k.startswith("reference_range_") and v is not None}
    out["experiment_case"] = next((c for c in by_case if c.endswith("/experiment")), None)
    return out


def das3_why(d: dict, problem: str = "das3") -> str:
    """Why das3's figures (on ``problem``'s path set) differ from the paper's, from this run's
    own measurements."""
    parts = [f"paths: {PATH_SET[problem]}"] if problem != "das3" else []
    if d.get("vs_rk23_3ms") is not None and d.get("rk23", {}).get("rk23_rms_error_deg") is not None:
        parts.append(f"the paper measured Rosenbrock-1 against ode23 at MATLAB's defaults; against our "
                     f"ode23-equivalent (scipy RK23, the same pair and tolerances) its RMS error at 3 ms is "
                     f"{fmt(d['vs_rk23_3ms'])} deg, against the certified reference {fmt(d['vs_ref_3ms'])} deg: "
                     f"ode23's own error against the reference is {fmt(d['rk23']['rk23_rms_error_deg'])} deg")
    ph = d.get("phases_3ms")
    if ph:
        widest = max(d.get("ranges", {"": 0}).items(), key=lambda kv: kv[1])
        parts.append("Rosenbrock-1's error at 3 ms is made " + ", ".join(f"{fmt(v)} deg RMS in the {k}"
                                                                         for k, v in ph.items())
                     + " (the release: the 0.3 s after the switch-off, when the arm swings down like a "
                     "pendulum" + (f"; {widest[0]} moves through {fmt(widest[1])} deg over the test" if widest[0]
                                   else "") + ")")
    p = d.get("paths")
    if p and problem != "das3":
        parts.append(f"its paths against das3.osim's own (OpenSim): median RMS difference {fmt(p['median_mm'])} mm, "
                     f"{p['within_5mm']} of {p['n']} elements within 5 mm, {p['beyond_20mm']} beyond 20 mm "
                     f"(worst {p['worst'][0]}, {fmt(p['worst'][1])} mm)")
    elif p:
        parts.append(f"musclepoly.txt (the paths paper 000's model ran on) is not a fit of das3.osim's own paths "
                     f"(this OpenSim 4 port): median RMS difference {fmt(p['median_mm'])} mm, "
                     f"{p['within_5mm']} of {p['n']} elements within 5 mm, {p['beyond_20mm']} beyond 20 mm "
                     f"(worst {p['worst'][0]}, {fmt(p['worst'][1])} mm); the dynamics use the file, as the paper did, "
                     f"so our model is the paper's paths on this port's skeleton and muscle parameters")
    step = d.get("rk23", {}).get("rk23_mean_step_s")
    if step:
        parts.append(f"ode23's mean step here is {fmt(1e6 * step)} us against the paper's ~2 us: the stiffest "
                     f"element sets it (the conoid on the clavicle's low axial inertia, passive muscles whose "
                     f"fibre velocity is held only by the 0.001 Fmax damping), and this port's parameters "
                     f"(inertias, slack lengths, contact points) are not those of the 2011 model")
    if d.get("cost_3ms"):
        parts.append(f"the cost per step ({fmt(1e6 * d['cost_3ms'])} us against 2.7 ms) is today's compiled "
                     f"kernels and block-eliminated solve on this machine against a 2011 laptop's MEX call")
    return "; ".join(parts) + "." if parts else ""


def fig5a(ctx, case: str | None) -> str:
    """Fig. 5a: the eleven joint angles over time (the certified reference, with
    Rosenbrock-1 at 3 ms dashed), or "" without the series."""
    if not case:
        return ""
    series = ctx.series()  # {(case, name): data}
    ref = {n: np.asarray(v) for (c, n), v in series.items() if c == case}
    if "t" not in ref:
        return ""
    ros = {n: np.asarray(v) for (c, n), v in series.items() if c == f"{case}/h=0.003"}
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 4.5))
    names = [k[len("reference_"):-len("_deg")] for k in ref if k.startswith("reference_")]
    for i, n in enumerate(names):
        line, = ax.plot(ref["t"], ref[f"reference_{n}_deg"], lw=1.2, label=n, color=f"C{i % 10}",
                        ls="-" if i < 10 else "-.")
        if f"rosenbrock1_{n}_deg" in ros:
            ax.plot(ros["t"], ros[f"rosenbrock1_{n}_deg"], lw=0.8, ls="--", color=line.get_color())
    ax.set(xlabel="time (s)", ylabel="joint angle (deg)",
           title="das3, paper 000's test: joint angles (solid: certified reference; dashed: Rosenbrock-1, 3 ms)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.subplots_adjust(right=0.8)
    return (f"<figure><img alt='das3 joint angles' src='{ctx.png(fig)}'><figcaption>Fig. 5a of paper 000 "
            f"on das3: the eleven joint angles over the test.</figcaption></figure>")


def paper000_section(ctx) -> str:
    """Paper 000's headline test beside ours on every problem of the run that ran it."""
    table = ctx.table
    if not len(table):
        return ""
    ours = {p: paper000_rows(table, p) for p in PROBLEMS}
    ours = {p: v for p, v in ours.items() if v is not None}
    if not ours:
        return ""

    def us(v):
        return "" if v is None or v != v else f"{fmt(1e6 * float(v))} us"

    def stab(d):
        yes = lambda v: "stable" if v == 1 else ("unstable" if v == 0 else "not run")  # noqa: E731
        return f"3 ms {yes(d['stable_3ms'])}, 6 ms {yes(d['stable_6ms'])}; max stable {fmt(d['max_stable'])} s"

    lines = [("states", str(PAPER["states"]), lambda d: fmt(d["states"])),
             ("Rosenbrock-1 RMS joint-angle error at 3 ms", f"{PAPER['rosenbrock1_rms_3ms_deg']} deg",
              lambda d: f"{fmt(d['rms_3ms'])} deg"),
             ("Rosenbrock-1 stability", PAPER["rosenbrock1_stable"], stab),
             ("Rosenbrock-1 RMS error at 3 ms against ode23 (the paper's measure)", "0.11 deg",
              lambda d: f"{fmt(d['vs_rk23_3ms'])} deg" if d.get("vs_rk23_3ms") is not None else "not run"),
             ("ode23's mean step (MATLAB's defaults; ours: scipy RK23)", "~2 us",
              lambda d: us(d.get("rk23", {}).get("rk23_mean_step_s")) or "not run"),
             ("skeleton and paths against OpenSim", "",
              lambda d: (f"mass matrix {fmt(d['checks']['mass_matrix_rel'])}, inverse dynamics "
                         f"{fmt(d['checks']['inverse_dynamics_rel'])} relative; paths median "
                         f"{fmt(d['paths']['median_mm'])} mm RMS" if d.get("checks") and d.get("paths")
                         else "")),
             ("explicit method's stable step", "ODE23 (variable step) averaged ~2 us",
              lambda d: "; ".join(f"{m}: {fmt(v)} s" if v else f"{m}: none stable"
                                  for m, v in d["explicit"].items() if (m, True) in d["explicit_ran"])
              or "not run"),
             ("implicit / explicit max stable step (aim >= 1000)", f"3 ms / 2 us = {3e-3 / 2e-6:.0f}",
              lambda d: fmt(d["ratio"])),
             ("Rosenbrock-1 cost per step", f"2.7 ms: {PAPER['cost_split']}",
              lambda d: us(d["cost_3ms"]) + (f": {us(d['split'][0])} residual and Jacobians + "
                                             f"{us(d['split'][1])} {d['split'][2]} linear solve (kernels alone)"
                                             if d["split"] else "")),
             ("Rosenbrock-1 at 3 ms: simulated s per CPU s (aim >= 10 on das3; the paper: real time)", "1",
              lambda d: fmt(d.get("realtime_3ms"))),
             ("Rosenbrock-1 CPU per simulated s at its 1 deg step (aim <= 1: real time)", "",
              lambda d: f"{fmt(d['cpu_per_sim_1deg'])} (step {fmt(d['step_1deg'])} s)")]
    rows = [[f"<td class='l'>{esc(name)}</td>", f"<td class='l'>{esc(paper)}</td>"]
            + [f"<td class='l'>{esc(get(d))}</td>" for d in ours.values()] for name, paper, get in lines]
    why = {p: (das3_why(d, p) if p in DAS3 else WHY[p]) for p, d in ours.items()}
    return ("<p>From the passive "
            "equilibrium, excitations ramp to their level by 0.2 s, hold until 2.0 s, switch off and "
            "the run continues to 4.0 s (scenario <code>paper000</code> on das3, every element to full "
            "excitation; <code>ramp</code> on the others, the level of each model in its scenario "
            "description). The paper's figures are for DAS3 on 2011 hardware.</p>"
            + html_table(["", "paper 000 (DAS3)", *[f"ours: {p}" for p in ours]], rows, left=3)
            + "<p>Where ours differ:</p><ul>" + "".join(f"<li><strong>{esc(p)}</strong>: {esc(w)}</li>"
                                                       for p, w in why.items() if w) + "</ul>"
            + (fig5a(ctx, ours["das3"].get("experiment_case")) if "das3" in ours else ""))
