"""Report section for the muscle redundancy studies (paper 001 Tables 1-4 and Fig. 4)."""

from __future__ import annotations


import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from .format import magnitude as _num  # noqa: E402
from .format import text as _e  # noqa: E402

#: Published values, De Groote et al. 2016 (paper 001) Tables 1-4:
#: (formulation, start) -> (converged, optimal value, accuracy, CPU s, robustness).
PAPER_TABLES = {
    ("gait10dof18musc_redundancy", 0.01): ("Table 1", {
        (1, "hot"): ("Yes", 0.3339, 0.0024, 15, 3.59e-6), (2, "hot"): ("No*", 0.3378, 0.0044, 193, None),
        (3, "hot"): ("Yes", 0.3336, 0.0024, 13, 1.17e-4), (4, "hot"): ("Yes", 0.3385, 0.0026, 22, 1.75e-7),
        (1, "arbitrary"): ("Yes", 0.3339, 0.0024, 27, 3.59e-6), (2, "arbitrary"): ("No", None, None, None, None),
        (3, "arbitrary"): ("Yes", 0.3339, 0.0024, 7, 1.17e-4), (4, "arbitrary"): ("Yes", 0.3385, 0.0026, 45, 1.75e-7)}),
    ("gait2392_redundancy", 0.01): ("Table 2", {
        (1, "hot"): ("Yes", 0.9600, 0.0021, 1727, None), (2, "hot"): ("No", None, None, None, None),
        (3, "hot"): ("Yes", 0.9590, 0.020, 1937, 8.90e-5), (4, "hot"): ("Yes", 0.957, 0.0020, 1389, 1.89e-4),
        (1, "arbitrary"): ("No", None, None, None, None), (2, "arbitrary"): ("No", None, None, None, None),
        (3, "arbitrary"): ("Yes", 0.9591, 0.0020, 988, 8.90e-5), (4, "arbitrary"): ("Yes", 0.9589, 0.0020, 2723, 1.89e-4)}),
    ("gait10dof18musc_redundancy", 0.0): ("Table 3", {
        (3, "hot"): ("Yes", 0.2970, 0.0023, 11, 1.15e-4), (4, "hot"): ("Yes", 0.3013, 0.0024, 11, 1.61e-7),
        (3, "arbitrary"): ("Yes", 0.2969, 0.0023, 6, 1.15e-4), (4, "arbitrary"): ("Yes", 0.3013, 0.0024, 36, 1.61e-7)}),
    ("gait2392_redundancy", 0.0): ("Table 4", {
        (3, "hot"): ("Yes", 0.8647, 0.0019, 1520, 9.46e-5), (4, "hot"): ("Yes", 0.8643, 0.0019, 1037, 8.91e-6),
        (3, "arbitrary"): ("Yes", 0.8646, 0.0019, 1170, 9.46e-5), (4, "arbitrary"): ("Yes", 0.8643, 0.0019, 2025, 8.91e-6)}),
}

#: Why our numbers can differ from the paper's (also in the README).
DIFFERENCES = (
    "Curves: the published De Groote 2016 set (paper 001's supplement), not OpenSim's "
    "adjusted DeGrooteFregly2016Muscle; parameters from the model file as the paper did.",
    "Inputs: OpenSim 4.6's InverseDynamicsTool and muscle path evaluation (paper: OpenSim 3.2) "
    "on the same trial, 6 Hz low-pass; window = the cycle between right heel strikes "
    "(20 N threshold) on the IK sample grid plus five samples at each end.",
    "Formulations 2 and 4 bound the tendon force computed from fiber length to [0, 3] as 1 and "
    "3 bound their state; without it the published passive curve (negative below optimal "
    "length) lets muscles push and the four formulations solve different problems.",
    "Solver: CasADi + IPOPT 3.14 with MUMPS and exact Hessians on a fixed uniform mesh (paper: "
    "GPOPS-II + ADiGator, IPOPT, 2016 laptop); CPU time is the IPOPT solve only.",
    "The objective is eq. 8 integrated over the solve window (the paper does not say whether "
    "its optimal values include the padding samples).",
    "gait2392 (complex model): in this scaled subject01.osim the gluteus maximus fibers work at "
    "0.42-0.82 optimal length during the trial, where the published passive curve is negative. "
    "With the tendon force bounded at 0 the optimiser must excite them (about 0.6) only to hold "
    "a non-negative tendon force; the sensitivity table (nightly suite) shows how much of the "
    "gap to the paper's optimal value that explains.",
)


def redundancy_table(table: pd.DataFrame) -> pd.DataFrame:
    """The collocation rows of a case table with their parameters as columns."""
    if not len(table) or "form" not in table:
        return pd.DataFrame()
    # The redundancy studies' solves and summaries (their inputs row has no formulation);
    # other collocation rows (Table 5 re-solves, the Moco side-by-side solve) are of other kinds.
    sub = table[(table["kind"] == "study:redundancy") & (table["form"] == "collocation")
                & table["params"].map(lambda p: "formulation" in p)].copy()
    if sub.empty:
        return sub
    for key in ("formulation", "activation_lower", "scheme", "n_intervals", "start"):
        sub[key] = [p.get(key) for p in sub["params"]]
    sub["tendon_force_lower"] = [p.get("tendon_force_lower", 0.0) for p in sub["params"]]
    sub["role"] = ["summary" if "/summary/" in c else "solve" for c in sub["case_id"]]
    return sub


def _value(df, metric):
    if df.empty or metric not in df:
        return None
    v = df[metric].iloc[0]
    return None if v is None or (isinstance(v, float) and np.isnan(v)) else v


def _paper_table(sub: pd.DataFrame, problem: str, amin: float, scheme: str, n: int) -> str:
    """Our rows beside the paper's for one (problem, activation bound)."""
    forms = (1, 2, 3, 4) if amin > 0 else (3, 4)
    paper = PAPER_TABLES.get((problem, amin))
    head = ["", *[f"{s} f{f}" for s in ("hot", "arbitrary") for f in forms]]
    rows = []
    lines = [("Convergence", "converged", 0), ("Optimal value", "objective", 1),
             ("Accuracy", "mesh_accuracy", 2), ("CPU time (s)", "cpu_s", 3),
             ("Robustness", "robustness", 4), ("Iterations", "iterations", None),
             ("Max reserve (N m)", "max_reserve_Nm", None)]
    for label, metric, pi in lines:
        ours, theirs = [], []
        for start in ("hot", "arbitrary"):
            for f in forms:
                sel = sub[(sub["formulation"] == f) & (sub["activation_lower"] == amin)
                          & (sub["scheme"] == scheme) & (sub["start"] == start)]
                kind = "summary" if metric in ("mesh_accuracy", "robustness") else "solve"
                cell = sel[(sel["role"] == kind) & (sel["n_intervals"] == n)]
                v = _value(cell, metric)
                if metric == "converged":
                    v = "—" if cell.empty else ("skipped" if cell["status"].iloc[0] == "skipped"
                                                else ("Yes" if v == 1 else "No"))
                elif metric == "objective" and _value(cell, "converged") != 1:
                    v = None
                ours.append(_num(v, 2 if metric == "cpu_s" else 4))
                if paper is not None and pi is not None:
                    pv = paper[1].get((f, start))
                    theirs.append(_num(pv[pi], 4) if pv else "—")
        rows.append(f"<tr><th class='l'>{_e(label)}</th>" + "".join(f"<td>{c}</td>" for c in ours) + "</tr>")
        if theirs:
            rows.append(f"<tr class='paper'><th class='l'>{_e(label)} — paper</th>"
                        + "".join(f"<td>{c}</td>" for c in theirs) + "</tr>")
    title = f"{problem}, activation >= {amin:g}, {scheme}, {n} intervals"
    if paper is not None:
        title += f" (paper 001 {paper[0]} in the grey rows)"
    return (f"<h3>{_e(title)}</h3><table><thead><tr>"
            + "".join(f"<th>{_e(h)}</th>" for h in head) + "</tr></thead><tbody>"
            + "".join(rows) + "</tbody></table>")


def _transcription_table(sub: pd.DataFrame, problem: str, n: int) -> str:
    sel = sub[(sub["formulation"] == 3) & (sub["activation_lower"] == 0.01)]
    schemes = list(dict.fromkeys(sel["scheme"]))
    if len(schemes) < 2:
        return ""
    rows = []
    for scheme in schemes:
        for start in ("hot", "arbitrary"):
            s = sel[(sel["scheme"] == scheme) & (sel["start"] == start)]
            solve = s[(s["role"] == "solve") & (s["n_intervals"] == n)]
            summ = s[(s["role"] == "summary")]
            rows.append("<tr>" + "".join(f"<td class='l'>{_e(c)}</td>" for c in (scheme, start)) + "".join(
                f"<td>{_num(v)}</td>" for v in (
                    _value(solve, "converged"), _value(solve, "objective"), _value(solve, "iterations"),
                    _value(solve, "cpu_s"), _value(summ, "mesh_accuracy"), _value(summ, "robustness"),
                    _value(solve, "n_variables"), _value(solve, "n_constraints"))) + "</tr>")
    head = ["transcription", "start", "converged", "objective", "iterations", "CPU (s)",
            "mesh accuracy", "robustness", "variables", "constraints"]
    return (f"<h3>{_e(problem)}: formulation 3 across transcriptions ({n} intervals)</h3><table><thead><tr>"
            + "".join(f"<th>{_e(h)}</th>" for h in head) + "</tr></thead><tbody>" + "".join(rows)
            + "</tbody></table>")


def _sensitivity_table(sub: pd.DataFrame, problem: str, n: int) -> str:
    """Objective with the tendon force bounded at 0 (paper) and at a negative value."""
    bounds = sorted(set(sub["tendon_force_lower"]), reverse=True)
    if len(bounds) < 2:
        return ""
    rows = []
    for f in (3, 4):
        for start in ("hot", "arbitrary"):
            cells = []
            for b in bounds:
                s = sub[(sub["formulation"] == f) & (sub["activation_lower"] == 0.01)
                        & (sub["scheme"] == "lgr3") & (sub["start"] == start) & (sub["role"] == "solve")
                        & (sub["n_intervals"] == n) & (sub["tendon_force_lower"] == b)]
                ok = _value(s, "converged") == 1
                cells.append(_num(_value(s, "objective")) if ok else "—")
            rows.append(f"<tr><td class='l'>f{f}</td><td class='l'>{start}</td>"
                        + "".join(f"<td>{c}</td>" for c in cells) + "</tr>")
    head = ["formulation", "start", *[f"objective, F_T >= {b:g}" for b in bounds]]
    return (f"<h3>{_e(problem)}: sensitivity to the tendon-force lower bound (activation >= 0.01)</h3>"
            "<p>The published passive force-length curve is negative below optimal fiber length. "
            "With the normalised tendon force bounded at 0 (paper 001's bounds), a muscle whose "
            "fiber works far below optimal length must be excited just to keep its tendon force "
            "non-negative; with a small negative bound it may go slack instead.</p><table><thead><tr>"
            + "".join(f"<th>{_e(h)}</th>" for h in head) + "</tr></thead><tbody>" + "".join(rows)
            + "</tbody></table>")


def excitation_figure(series: dict, sub: pd.DataFrame, problem: str, amin: float, scheme: str,
                      n: int, png) -> str | None:
    """Paper 001 Fig. 4: optimal excitations of every muscle for all formulations (hot start)."""
    curves = []
    for f in (1, 2, 3, 4):
        sel = sub[(sub["formulation"] == f) & (sub["activation_lower"] == amin) & (sub["scheme"] == scheme)
                  & (sub["start"] == "hot") & (sub["n_intervals"] == n) & (sub["role"] == "solve")]
        if sel.empty or _value(sel, "converged") != 1:
            continue
        cid = sel["case_id"].iloc[0]
        if (cid, "excitation") in series:
            curves.append((f, np.asarray(series[(cid, "time")]), np.asarray(series[(cid, "excitation")]),
                           series[(cid, "muscles")]))
    if not curves:
        return None
    muscles = curves[0][3]
    M = len(muscles)
    cols = 3 if M <= 9 else 6
    nrows = int(np.ceil(M / cols))
    fig, axes = plt.subplots(nrows, cols, figsize=(3.2 * cols, 2.1 * nrows), layout="constrained",
                             squeeze=False)
    colors = {1: "black", 2: "tab:orange", 3: "0.55", 4: "tab:red"}
    for f, t, E, _ in curves:
        pct = 100 * (t - t[0]) / (t[-1] - t[0])
        for m in range(M):
            axes.flat[m].plot(pct, E[m], color=colors[f], lw=1.2 if f != 3 else 2.2,
                              label=f"formulation {f}", zorder=5 - f if f == 3 else 5)
    for m in range(M):
        axes.flat[m].set_title(muscles[m], fontsize=8)
        axes.flat[m].set_ylim(-0.02, None)
        axes.flat[m].tick_params(labelsize=7)
    for ax in axes.flat[M:]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=6)
    fig.suptitle(f"{problem}: optimal excitations over the gait cycle (% of cycle), hot start, "
                 f"activation >= {amin:g}", fontsize=9)
    return png(fig)


def redundancy_section(ctx) -> str:
    """Paper 001 Tables 1-4 and Fig. 4 beside ours: the formulations, starts and transcriptions."""
    sub = redundancy_table(ctx.table)
    if sub.empty:
        return ""
    series, png = ctx.series(), ctx.png
    parts = ["<p>Four formulations of the dynamic muscle redundancy problem solved by direct "
             "collocation (CasADi + IPOPT, exact derivatives): 1 explicit with tendon force, 2 "
             "explicit with fiber length, 3 implicit with tendon force (u<sub>F</sub>), 4 implicit "
             "with fiber length (u<sub>v</sub>). Accuracy = RMS difference of the excitations "
             "between n and 2n intervals; robustness = RMS difference between the hot and the "
             "arbitrary start; both over the cycle samples.</p>"]
    skipped = sub[sub["status"] == "skipped"]
    if len(skipped):
        reasons = sorted(set(skipped["message"]))
        parts.append("<p class='skipped'>Skipped: " + "; ".join(_e(r) for r in reasons) + "</p>")
    for problem in dict.fromkeys(sub["problem"]):
        p_all = sub[sub["problem"] == problem]
        p = p_all[p_all["tendon_force_lower"] == 0.0]
        n = int(min(p["n_intervals"].dropna())) if p["n_intervals"].notna().any() else 100
        for amin in (0.01, 0.0):
            if ((p["activation_lower"] == amin) & (p["scheme"] == "lgr3")).any():
                parts.append(_paper_table(p, problem, amin, "lgr3", n))
        parts.append(_transcription_table(p, problem, n))
        parts.append(_sensitivity_table(p_all, problem, n))
        src = excitation_figure(series, p, problem, 0.01, "lgr3", n, png)
        if src:
            parts.append(f"<figure><img alt='optimal excitations of {_e(problem)}' src='{src}'>"
                         f"<figcaption>{_e(problem)}: excitations of all muscles for each formulation "
                         f"that converged (paper 001 Fig. 4).</figcaption></figure>")
    parts.append("<h3>Where we differ from the paper, and why</h3><ul>"
                 + "".join(f"<li>{_e(d)}</li>" for d in DIFFERENCES) + "</ul>")
    return "\n".join(parts)
