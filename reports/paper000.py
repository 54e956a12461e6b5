"""The report's paper 000 section: its headline test beside the paper, at its own scale.

Paper 000 (van den Bogert et al. 2011, section 3.2) ran its test on the DAS3 shoulder-arm
model (thorax fixed, 11 DOF, scapulothoracic contact of 20 kN/m, 138 muscle elements with
polynomial paths, 298 states): from the passive equilibrium, all excitations ramp to
their maximum by 0.2 s, hold until 2.0 s, switch off, continue to 4.0 s. Its figures
(quoted in :data:`PAPER`) stand beside ours for every problem of the run with that
scenario (``stiff_arm``, built as stiff as the paper's, and ``myoarm``, the closest public
model, imported from MyoSuite).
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
PROBLEMS = ("stiff_arm", "myoarm")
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
    sel = table[(table["problem"] == problem) & (table["form"] == form) & (table["method"] == method)
                & (table["kind"] == ("summary" if which == "summary" else "case"))
                # summaries before the scenario was in their params: their case id names it
                & pd.Series([p.get("scenario", SCENARIO if f"/{SCENARIO}/" in c else None) == SCENARIO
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
           "cost_3ms": at3.get("cpu_s_per_step"),
           "cpu_per_sim_1deg": ros.get("cpu_per_sim_s_at_1deg"), "step_1deg": ros.get("step_for_1deg_s"),
           "split": None}
    best_explicit = max((v for v in explicit.values() if v is not None and v == v), default=None)
    out["ratio"] = (out["max_stable"] / best_explicit if out["max_stable"] and best_explicit else None)
    if len(scal):
        s = scal.iloc[0].to_dict()
        out["states"] = s.get("n_states")
        calls = at3.get("params", {}).get("kernel_calls_per_step", {}) if at3 else {}
        solver = at3.get("params", {}).get("linear_solver", "dense") if at3 else "dense"
        if calls:
            model = (calls.get("jacobians", 0) * s["kernel_s_jacobians"]
                     + calls.get("residual", 0) * s["kernel_s_residual"])
            lin = (calls.get("factorizations", 0) * s[f"kernel_s_factor_{solver}"]
                   + calls.get("linear_solves", 0) * s[f"kernel_s_solve_{solver}"])
            out["split"] = (model, lin, solver)
    return out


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
             ("Rosenbrock-1 CPU per simulated s at its 1 deg step (aim <= 1: real time)", "",
              lambda d: f"{fmt(d['cpu_per_sim_1deg'])} (step {fmt(d['step_1deg'])} s)")]
    rows = [[f"<td class='l'>{esc(name)}</td>", f"<td class='l'>{esc(paper)}</td>"]
            + [f"<td class='l'>{esc(get(d))}</td>" for d in ours.values()] for name, paper, get in lines]
    return ("<p>From the passive "
            "equilibrium, excitations ramp to their level by 0.2 s, hold until 2.0 s, switch off and "
            "the run continues to 4.0 s (scenario <code>ramp</code>; the level of each model is in its "
            "scenario description). The paper's figures are for DAS3 on 2011 hardware.</p>"
            + html_table(["", "paper 000 (DAS3)", *[f"ours: {p}" for p in ours]], rows, left=3)
            + "<p>Where ours differ:</p><ul>" + "".join(f"<li><strong>{esc(p)}</strong>: {esc(WHY[p])}</li>"
                                                       for p in ours) + "</ul>")
