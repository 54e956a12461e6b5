"""Report sections: costate checks (LQ, paper 001 Table 5, static-dynamic limit) and the
time-optimal kick of paper 002 (Fig. 7 sizes and times, Figs. 8-9 trajectories)."""

from __future__ import annotations


import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from .format import number as _num  # noqa: E402
from .format import table as html_table  # noqa: E402
from .format import text as _e  # noqa: E402

#: Paper 001 Table 5 (simple model, activations bounded at 0): muscle -> (lambda_a(t0),
#: Delta J / Delta a) for formulations 3 and 4. (*: GM's f4 value is marked in the paper.)
PAPER_TABLE5 = {
    3: {"hamstrings_r": (-0.0059, -0.0058), "bifemsh_r": (-0.0014, -0.0013), "glut_max_r": (0.0021, 0.0021),
        "iliopsoas_r": (-0.0027, -0.0027), "rect_fem_r": (0.0026, 0.0030), "vasti_r": (0.0069, 0.0075),
        "gastroc_r": (-0.0030, -0.0030), "soleus_r": (0.0049, 0.0048), "tib_ant_r": (-0.0052, -0.0051)},
    4: {"hamstrings_r": (-0.0059, -0.0058), "bifemsh_r": (-0.0014, -0.0015), "glut_max_r": (0.0021, 0.0022),
        "iliopsoas_r": (-0.0027, -0.0025), "rect_fem_r": (0.0026, 0.0031), "vasti_r": (0.0069, 0.0076),
        "gastroc_r": (-0.0030, -0.0030), "soleus_r": (0.0049, 0.0050), "tib_ant_r": (-0.0052, -0.0051)},
}
#: Paper 001: RMS activation difference static vs dynamic (formulation 3, a >= 0, 100 intervals).
PAPER_LIMIT = {"original": 0.0223, "limit": 0.0027}
#: Paper 002 Fig. 7 (1.7 GHz Athlon XP). For 60 grid points the printed rows look swapped:
#: 9 defects x 59 intervals = 531 constraints and 14 x 60 - 12 + 1 = 829 variables.
PAPER_FIG7 = {10: {"constraints": 81, "variables": 129, "cpu_s": 1.2},
              60: {"constraints": 829, "variables": 531, "cpu_s": 6.3}}


def _get(df, metric):
    if df.empty or metric not in df:
        return None
    v = df[metric].iloc[0]
    return None if v is None or (isinstance(v, float) and np.isnan(v)) else v


def _lq_section(t: pd.DataFrame) -> str:
    sub = t[t["problem"] == "lq_costate"]
    if sub.empty:
        return ""
    rows = []
    for cid in sub["case_id"]:
        if not cid.endswith("/summary"):
            continue
        form, scheme = cid.split("/")[1:3]
        s = sub[sub["case_id"] == cid]
        meshes = sorted({p["n_intervals"] for p in sub["params"] if "n_intervals" in p
                         and p.get("scheme") == scheme and p.get("form_of_dynamics") == form})
        last = sub[sub["case_id"] == f"lq_costate/{form}/{scheme}/N={meshes[-1]}"] if meshes else sub.iloc[:0]
        rows.append([_e(scheme), _e(form), _num(_get(s, "costate_observed_order"), "{:.2f}"),
                     _num(_get(last, "costate_max_error"), "{:.2e}"),
                     _num(_get(last, "sensitivity_error"), "{:.2e}"), _e(meshes[-1] if meshes else "")])
    return ("<h3>Costates against the Riccati solution (LQ problem)</h3><p>min &int; x&sup2; + "
            "u&sup2;, x' = u, x(0) = 1 on [0, 1]: &lambda;(t) = 2 sinh(1 - t)/cosh 1. Costates from "
            "the defect multipliers (see formulations/collocation/costate.py); the observed order "
            "is the slope of log max error against log mesh size.</p>"
            + html_table(["transcription", "dynamics", "observed order", "max costate error (finest)",
                      "|dJ/dx0 - 2 tanh 1| (finest)", "finest N"], rows))


VERDICT_NAMES = {1: "pass", 0: "inconclusive", -1: "fail"}


def verdict_cell(value, reason) -> str:
    """A check's verdict (1 pass, 0 inconclusive, -1 fail) with its reason."""
    if value is None or value != value:
        return ""
    name = VERDICT_NAMES.get(int(value), "?")
    cls = {"pass": "ok", "fail": "failed", "inconclusive": "skipped"}.get(name, "")
    return f"<span class='{cls}'><strong>{name}</strong></span>: {_e(reason or '')}"


def _table5_section(t: pd.DataFrame) -> str:
    sub = t[t["kind"] == "study:post_optimality"] if "kind" in t else t.iloc[0:0]
    if sub.empty:
        return ""
    parts = ["<h3>Post-optimality (paper 001 Table 5)</h3><p>Re-solve over the cycle with the "
             "initial state fixed to the optimal one; &lambda;<sub>a</sub>(t0) from the LGR "
             "multipliers at the first collocation point (t0 itself) against &Delta;J/&Delta;a "
             "for a perturbation of each muscle's initial activation (central differences where "
             "both perturbed initial activations lie inside the bounds). The discrete "
             "sensitivity is minus IPOPT's multiplier of the fixed initial activation: the exact "
             "dJ/da0 of the NLP, which small-delta differences reproduce.</p><p><strong>Verdict</strong> "
             "(bench/studies/optimality.py, <code>costate_verdict</code>): <em>inconclusive</em> where the "
             "comparison cannot mean anything — an activation bound active within 50 ms of t0 (the "
             "costate jumps, the value function kinks), central differences at the two deltas more "
             "than 10 % apart (finite differences not converged in delta), or a disagreement that "
             "vanishes on a mesh twice as fine (mesh too coarse); otherwise <em>pass</em> when "
             "&lambda;<sub>a</sub>(t0) and &Delta;J/&Delta;a agree within 10 %, <em>fail</em> when "
             "they do not, on this mesh and on the finer one.</p>"]
    skipped = sub[sub["status"] == "skipped"]
    if len(skipped):
        parts.append("<p class='skipped'>" + _e(skipped["message"].iloc[0]) + "</p>")
    for problem in dict.fromkeys(sub["problem"]):
        for f in (3, 4):
            rows = []
            s = sub[(sub["problem"] == problem) & sub["case_id"].str.contains(f"/table5/f{f}/")
                    & sub["params"].map(lambda p: "muscle" in p)]
            for r in s.itertuples(index=False):
                d = r._asdict()
                m = d["params"]["muscle"]
                paper = PAPER_TABLE5.get(f, {}).get(m) if problem.startswith("gait10dof18musc") else None
                rows.append([_e(m), _e(d["params"].get("difference", "")),
                             _num(d.get("costate"), "{:+.4f}"), _num(d.get("fd_sensitivity"), "{:+.4f}"),
                             _num(d.get("costate_fd_rel_diff"), "{:.2f}"),
                             _num(d.get("discrete_sensitivity"), "{:+.4f}"),
                             _num(d.get("fd_sensitivity_small_delta"), "{:+.4f}"),
                             _num(d.get("initial_activation"), "{:.4f}"),
                             _num(d.get("min_activation_first_50ms"), "{:.2e}"),
                             _num(paper[0], "{:+.4f}") if paper else "—",
                             _num(paper[1], "{:+.4f}") if paper else "—",
                             verdict_cell(d.get("verdict"), d.get("verdict_reason"))])
            if rows:
                parts.append(f"<h4>{_e(problem)}, formulation {f}</h4>" + html_table(
                    ["muscle", "difference", "λa(t0)", "ΔJ/Δa", "rel. diff", "discrete dJ/da0",
                     "ΔJ/Δa small δ", "a(t0)", "min a, first 50 ms", "paper λa(t0)",
                     "paper ΔJ/Δa", "verdict"], rows))
    return "".join(parts)


def _limit_section(t: pd.DataFrame) -> str:
    sub = t[t["kind"] == "study:limit"] if "kind" in t else t.iloc[0:0]
    if sub.empty:
        return ""
    rows = []
    for r in sub.itertuples(index=False):
        d = r._asdict()
        label = d["case_id"].rsplit("/", 1)[-1]
        p = d["params"]
        paper = PAPER_LIMIT.get(label) if d["problem"].startswith("gait10dof18musc") else None
        rows.append([_e(d["problem"]), _e(label),
                     _e(f"{p.get('tau_activation', '')}/{p.get('tau_deactivation', '')} s, kT {p.get('tendon_stiffness', '')}"),
                     _e(d["status"]), _num(d.get("rms_static_dynamic")), _num(paper)])
    return ("<h3>Static-dynamic limit (paper 001)</h3><p>RMS difference of the activations between "
            "the dynamic solution (formulation 3, activations bounded at 0) and static "
            "optimisation (rigid tendons, activations as variables), over the cycle.</p>"
            + html_table(["problem", "parameters", "tau_a/tau_d, kT", "status", "RMS static vs dynamic",
                      "paper"], rows))


def _kick_section(t: pd.DataFrame, series: dict, png) -> str:
    sub = t[t["problem"] == "kick_time_optimal"]
    if "kind" in sub:  # the solver study solves the same problem: its own section
        sub = sub[sub["kind"] != "study:solvers"]
    if sub.empty:
        return ""
    rows = []
    for r in sub.itertuples(index=False):
        d = r._asdict()
        p = d["params"]
        g = p.get("grid_points")
        paper = PAPER_FIG7.get(g) if p.get("form_of_dynamics") == "explicit" else None
        rows.append([_e(p.get("form_of_dynamics")), _e(p.get("scheme")), _e(g), _e(d["status"]),
                     _num(d.get("tf_s"), "{:.4f}"), _num(d.get("n_free_variables"), "{:.0f}"),
                     _num(d.get("n_constraints"), "{:.0f}"), _num(d.get("nnz_jacobian"), "{:.0f}"),
                     _num(d.get("iterations"), "{:.0f}"), _num(d.get("cpu_s"), "{:.3f}"),
                     _e(f"{paper['variables']} / {paper['constraints']} / {paper['cpu_s']} s") if paper else "—"])
    parts = ["<h3>Time-optimal kick (paper 002)</h3><p>J = t<sub>f</sub>, boundary conditions "
             "eqs. 18-19, box constraints eq. 20, from a plain linear-interpolation start. "
             "Variables exclude those fixed by the boundary conditions (as paper 002 counts "
             "them). Paper's Fig. 7 column: variables / constraints / CPU on a 1.7 GHz Athlon XP "
             "(its 60-point rows appear swapped: 9 x 59 defects = 531 constraints).</p>",
             html_table(["dynamics", "transcription", "grid points", "status", "t_f (s)", "variables",
                     "constraints", "Jacobian nnz", "iterations", "CPU (s)", "paper Fig. 7"], rows)]
    # Figs. 8-9: the finest converged explicit lgr3 (or any) solution.
    best = None
    for r in sub.itertuples(index=False):
        d = r._asdict()
        if d["status"] != "ok" or (d["case_id"], "states") not in series:
            continue
        key = (d["params"].get("scheme") == "lgr3", d["params"].get("grid_points", 0))
        if best is None or key > best[0]:
            best = (key, d["case_id"])
    if best is not None and png is not None:
        cid = best[1]
        tx = np.asarray(series[(cid, "time")])
        X = np.asarray(series[(cid, "states")])
        tu = np.asarray(series[(cid, "control_time")])
        U = np.asarray(series[(cid, "excitation")])
        fig, ax = plt.subplots(1, 3, figsize=(13, 3.4), layout="constrained")
        ax[0].plot(tx, np.degrees(X[0]), "k-")
        ax[0].set(xlabel="t (s)", ylabel="hip angle (deg)", title="hip (paper 002 Fig. 8 left)")
        ax[1].plot(tx, np.degrees(X[1]), "k-")
        ax[1].set(xlabel="t (s)", ylabel="knee angle (deg)", title="knee (Fig. 8 right)")
        for i in range(U.shape[0]):
            ax[2].plot(tu, U[i], label=f"muscle {i + 1}")
        ax[2].set(xlabel="t (s)", ylabel="excitation", title="controls (Fig. 9)")
        ax[2].legend(fontsize=7)
        for a in ax:
            a.grid(alpha=0.3)
        parts.append(f"<figure><img alt='time-optimal kick' src='{png(fig)}'><figcaption>"
                     f"{_e(cid)}</figcaption></figure>")
    return "".join(parts)


def optimality_section(ctx) -> str:
    """Costates against known answers and finite differences, and the static-dynamic limit."""
    if not len(ctx.table) or "case_id" not in ctx.table:
        return ""
    t = ctx.table.copy()
    return _lq_section(t) + _table5_section(t) + _limit_section(t)


def kick_section(ctx) -> str:
    """Paper 002's time-optimal kick: sizes and times beside Fig. 7, the best solve's trajectories."""
    t = ctx.table
    if not len(t) or "case_id" not in t or not (t["problem"] == "kick_time_optimal").any():
        return ""
    return _kick_section(t.copy(), ctx.series(), ctx.png)


def moco_section(ctx) -> str:
    """OpenSim activation cross-check and Moco side by side."""
    table = ctx.table
    if not len(table) or "case_id" not in table:
        return ""
    parts = []
    act = table[table["problem"] == "opensim_activation_check"]
    if len(act):
        rows = []
        for r in act.itertuples(index=False):
            d = r._asdict()
            if d["case_id"].endswith("/summary"):
                continue
            rows.append([_e(d["params"].get("tau_activation")), _e(d["params"].get("tau_deactivation")),
                         _num(d.get("opensim_activation_derivative")), _num(d.get("expected_activation_derivative")),
                         _num(d.get("rel_diff"), "{:.2e}")])
        summ = act[act["case_id"].str.endswith("/summary")]
        msg = summ["message"].iloc[0] if len(summ) else ""
        parts.append("<h3>OpenSim activation dynamics cross-check</h3><p>Two DeGrooteFregly2016Muscles "
                     "with different time constants evaluated in one OpenSim process (a = 0.2, e = 1) "
                     "against eqs. 1-2.</p>" + (html_table(["tau_a (s)", "tau_d (s)", "OpenSim da/dt (1/s)",
                                                         "eqs. 1-2 (1/s)", "rel. diff"], rows) if rows else "")
                     + f"<p class='finding'>{_e(msg)}</p>")
    moco = table[table["kind"].isin(["study:moco", "study:moco_peer_test"])]
    if len(moco):
        rows = []
        for r in moco.itertuples(index=False):
            d = r._asdict()
            p = d["params"] if isinstance(d["params"], dict) else {}
            rms_diff = next((d.get(k) for k in ("rms_excitation_diff_vs_ours", "rms_excitation_diff_vs_stored",
                                                "rms_controls_vs_stored") if d.get(k) is not None), None)
            rel = next((d.get(k) for k in ("objective_rel_diff_vs_ours", "objective_rel_diff_vs_stored")
                        if d.get(k) is not None), None)
            side = d["case_id"].rsplit("/", 1)[-1]
            ratio = d.get("speedup_ours_vs_moco")
            if side != "MocoInverse":
                speed = ""
            elif ratio is not None and np.isfinite(ratio):
                speed = _num(ratio, "{:.1f}") + "x"
            else:
                speed = "— (no ratio: a side did not converge)"
            runs = d.get("runs_converged")
            rows.append([_e(d["problem"]), _e(side), _e(p.get("tolerance", "")), _e(d["status"]),
                         _num(runs, "{:.0f}") if runs is not None else "—",
                         _num(d.get("objective")), _num(d.get("iterations"), "{:.0f}"),
                         _num(d.get("wall_s"), "{:.2f}"), _num(rms_diff), _num(rel, "{:.2e}"), _e(speed),
                         _e(p.get("differences", ""))])
        parts.append("<h3>OpenSim Moco side by side</h3><p>MocoInverse (OpenSim 4.6, MocoCasADiSolver, "
                     "Hermite-Simpson, finite-difference derivatives, its parallel evaluation on every "
                     "core) and our solver (one thread) on the same problems, both at the same IPOPT "
                     "convergence and constraint tolerance, each side run several times (medians; "
                     "runs converged counted). A speed ratio (median wall time of Moco over ours) is "
                     "given only where every run of both sides converged. Problems: gait10dof18musc over "
                     "the window in the parameters (OpenSim's DeGrooteFregly2016 curves on both sides) "
                     "and Moco's own testMocoInverse reproduced here (Moco accepts an RMS below 1e-2 "
                     "against its stored solution). RMS column: excitations vs ours (Moco rows) or vs "
                     "Moco's stored solution (testMocoInverse rows).</p>" + html_table(
                         ["problem", "side", "tolerance", "status", "runs converged", "objective", "iterations",
                          "wall (s)", "RMS diff", "objective rel. diff", "speed-up (ours)", "remaining differences"],
                         rows))
    return "".join(parts)
