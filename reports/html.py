"""The HTML report of one run: one self-contained file, figures inline as PNG.

Sections, in order: summary (what ran, cases per status, the cases that are not ok with
their messages); references (certification of every reference used); step-size
stability (per problem: RMS error against step size, paper 000 Fig. 5b style, and a
work-precision diagram, CPU time per simulated second against error); the table of
max stable step, step for 0.1 deg RMS and real-time factor per method and form; the full
results table; machine and versions. Every string from the store is HTML-escaped.
"""

from __future__ import annotations

import base64
import html
import io
import json
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from bench.store import ResultsStore  # noqa: E402

_CSS = """
body{font-family:system-ui,sans-serif;margin:2em;max-width:90em;color:#222}
table{border-collapse:collapse;font-size:0.85em;margin:1em 0}
th,td{border:1px solid #ccc;padding:0.25em 0.5em;text-align:right}
tr.paper td,tr.paper th{background:#eee;color:#555}
.skipped{color:#8a5a00}
th{background:#f0f0f0} td.l,th.l{text-align:left}
.ok{color:#176b1b}.unstable,.failed,.timeout,.not_converged{color:#a40000;font-weight:bold}
figure{margin:1em 0} figcaption{font-size:0.85em;color:#555}
"""

_TABLE_METRICS = ("stable", "rms_error_deg", "max_abs_error_deg", "cpu_s", "cpu_s_per_step",
                  "realtime_factor", "kernel_s_per_step", "harness_overhead", "newton_iterations",
                  "n_steps")
KERNELS_METHOD = "compiled_kernels"
REFERENCE_METHOD = "certified_reference"
NATIVE_REFERENCE_METHOD = "native_reference"


def _e(x) -> str:
    return html.escape("" if x is None else str(x))


#: When a list, every report figure is also appended here (``mskbench export`` saves them).
FIGURE_SINK: list | None = None


def _png(fig) -> str:
    if FIGURE_SINK is not None:
        FIGURE_SINK.append(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def _fmt(v) -> str:
    if v is None or isinstance(v, str):
        return _e(v)
    try:
        f = float(v)
    except (TypeError, ValueError):
        return _e(v)
    if not np.isfinite(f):
        return ""
    if f.is_integer() and abs(f) < 1e6:
        return f"{int(f)}"
    return f"{f:.4g}"


def case_table(df: pd.DataFrame) -> pd.DataFrame:
    """One row per case (in run order) with its status, message, parameters and metrics."""
    records = {}
    for r in df.itertuples(index=False):
        rec = records.get(r.case_id)
        if rec is None:
            params = json.loads(r.params) if r.params else {}
            form = r.form if "variant" not in params else f"{r.form}-{params['variant']}"
            rec = records[r.case_id] = {"case_id": r.case_id, "problem": r.problem, "form": form,
                                        "method": r.method, "step_s": params.get("step_s"),
                                        "scenario": params.get("scenario"), "params": params,
                                        "status": r.status, "message": r.message}
        rec[r.metric] = r.value
    table = pd.DataFrame(list(records.values()))
    for c in _TABLE_METRICS:
        if len(table) and c not in table:
            table[c] = np.nan
    return table


def _backend_summary(sims: pd.DataFrame) -> str:
    """Which backend the sweep cases ran on; a warning when a run mixes them."""
    if not len(sims):
        return ""
    backends = sims["params"].map(lambda p: p.get("backend", "unrecorded"))
    counts = backends.value_counts().to_dict()
    text = ", ".join(f"{k} {v}" for k, v in sorted(counts.items()))
    notes = sorted({p["backend_note"] for p in sims["params"] if p.get("backend_note")})
    out = f"<tr><th class='l'>backend</th><td class='l'>{_e(text)}</td></tr>"
    if len(counts) > 1 or notes:
        out += ("<tr><th class='l'>note</th><td class='l'><strong>This run mixes backends</strong>: "
                "timings of cases on different backends are not comparable (the vm backend "
                "measures CasADi's virtual machine and Python loops)."
                + "".join(f"<br>{_e(n)}" for n in notes) + "</td></tr>")
    return out


def _at_max_stable(sims: pd.DataFrame, d: dict) -> dict:
    """The sweep case at a summary's max stable step (its cost and overhead)."""
    h = d.get("max_stable_step_s")
    if h is None or h != h or not len(sims):
        return {}
    g = sims[(sims["problem"] == d["problem"]) & (sims["form"] == d["form"])
             & (sims["method"] == d["method"])]
    g = g[np.isclose(g["step_s"].astype(float), float(h), rtol=1e-9)]
    return g.iloc[0].to_dict() if len(g) else {}


def _cost_section(table: pd.DataFrame, sims: pd.DataFrame) -> str:
    """Compiled kernels (compile time, cost per call) and what each method's timing measures."""
    parts = ["<h2 id='cost'>Cost: kernels and harness overhead</h2><p>Each method's step calls "
             "kernels — model evaluations (CasADi-generated C on the compiled backend), LU "
             "factorisations and solves (LAPACK), or <code>mj_step</code>. "
             "<em>kernel us/step</em> costs those calls, each measured alone; "
             "<em>harness overhead</em> = CPU per step / kernel cost per step - 1: the share "
             "of a step spent outside its kernels as measured alone (0.5: the step costs 1.5x "
             "its kernels). Medians over the swept steps that ran to the end.</p>"]
    if len(sims) and "harness_overhead" in sims:
        rows = []
        for (problem, form, method), g in sims.groupby(["problem", "form", "method"], sort=False):
            g = g[g["harness_overhead"].notna() & (g["status"] == "ok")]
            if not len(g):
                continue
            backend = ", ".join(sorted({p.get("backend", "?") for p in g["params"]}))
            rows.append([f"<td class='l'>{_e(problem)}</td>", f"<td class='l'>{_e(form)}</td>",
                         f"<td class='l'>{_e(method)}</td>", f"<td class='l'>{_e(backend)}</td>",
                         f"<td>{_fmt(1e6 * g['cpu_s_per_step'].astype(float).median())}</td>",
                         f"<td>{_fmt(1e6 * g['kernel_s_per_step'].astype(float).median())}</td>",
                         f"<td>{_fmt(g['harness_overhead'].astype(float).median())}</td>"])
        if rows:
            parts.append(_table_html(["problem", "form", "method", "backend", "CPU us/step",
                                      "kernel us/step", "harness overhead"], rows))
    kern = table[table["method"] == KERNELS_METHOD] if len(table) else table
    if len(kern):
        kinds = [c for c in kern.columns if str(c).startswith("kernel_s_")]
        rows = []
        for r in kern.itertuples(index=False):
            d = r._asdict()
            rows.append([f"<td class='l'>{_e(d['problem'])}</td>", f"<td class='l'>{_e(d['form'])}</td>",
                         f"<td class='l {_e(d['status'])}' title='{_e(d['message'])}'>{_e(d['message'])}</td>",
                         f"<td>{_fmt(d.get('compile_s'))}</td>"]
                        + [f"<td>{_fmt(1e6 * d[k]) if d.get(k) == d.get(k) and d.get(k) is not None else ''}</td>"
                           for k in kinds])
        parts.append("<h3>Compiled kernels</h3><p>Generated by CasADi, compiled once with the "
                     "system C compiler and cached on disk (keyed by the generated code, compiler, "
                     "flags and versions): a second run compiles nothing. Compile time (wall, s) "
                     "is not part of any case's run time.</p>" + _table_html(
                         ["problem", "form", "source", "compile (s)",
                          *[f"{k.removeprefix('kernel_s_')} (us)" for k in kinds]], rows))
    return "".join(parts) if len(parts) > 1 else ""


def _sweep_rows(table):
    if not len(table):
        return table
    return table[table["step_s"].notna() & (table["method"] != REFERENCE_METHOD)].copy()


def _stability_figure(sims: pd.DataFrame, problem: str) -> str | None:
    sub = sims[sims["problem"] == problem]
    if sub.empty:
        return None
    sub = sub.astype({"step_s": float, "rms_error_deg": float, "cpu_s_per_step": float,
                      "stable": float})
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), layout="constrained")
    top = np.nanmax(sub["rms_error_deg"]) if sub["rms_error_deg"].notna().any() else 1.0
    for (form, method), g in sub.groupby(["form", "method"], sort=False):
        g = g.sort_values("step_s")
        label = f"{method} ({form})"
        ok = (g["stable"] == 1) & g["rms_error_deg"].notna() & (g["rms_error_deg"] > 0)
        line = axes[0].loglog(g["step_s"][ok], g["rms_error_deg"][ok], "o-", label=label)[0]
        bad = g[g["stable"] != 1]
        if len(bad):
            axes[0].loglog(bad["step_s"], np.full(len(bad), top * 5), "x", color=line.get_color(),
                           markersize=8)
        cost = g["cpu_s_per_step"] / g["step_s"]  # CPU s per simulated s
        err = g["rms_error_deg"]
        if form == "mujoco-native" and "rms_integration_error_deg" in g:  # at the same integration error
            err = g["rms_integration_error_deg"].astype(float)
        okw = (g["stable"] == 1) & err.notna() & (err > 0)
        axes[1].loglog(err[okw], cost[okw], "o-", color=line.get_color(), label=label)
    axes[0].axhline(0.1, color="0.5", lw=0.8, ls="--")
    axes[0].set(xlabel="step h (s)", ylabel="RMS joint-angle error (deg)",
                title=f"{problem}: error vs step (x: not stable)")
    axes[1].axvline(0.1, color="0.5", lw=0.8, ls="--")
    axes[1].axhline(1.0, color="0.7", lw=0.8)
    axes[1].set(xlabel="RMS joint-angle error (deg; MuJoCo native: integration error)",
                ylabel="CPU s per simulated s",
                title=f"{problem}: work-precision (below 1: faster than real time)")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=7, loc="lower right")
    return _png(fig)


def _table_html(headers, rows) -> str:
    head = "".join(f"<th class='l'>{_e(h)}</th>" if i < 3 else f"<th>{_e(h)}</th>"
                   for i, h in enumerate(headers))
    body = "".join("<tr>" + "".join(c for c in r) + "</tr>" for r in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _history_section(store, run_id: str, n_runs: int = 10) -> str:
    """Headline metrics of the last ``n_runs`` runs of this run's suite (this machine)."""
    info = store.run_info(run_id)
    runs = store.runs()
    runs = runs[(runs["suite"] == info["suite"]) & (runs["started_at"] <= info["started_at"])]
    runs = [r for r in runs["run_id"]
            if store.run_info(r)["machine"].get("hostname") == info["machine"].get("hostname")][-n_runs:]
    if len(runs) < 2:
        return ""
    ok, bad, per_step, rtf = [], [], [], []
    for r in runs:
        df = store.results(r)
        st = df.groupby("case_id")["status"].first()
        ok.append(int((st == "ok").sum()))
        bad.append(int(st.isin(["unstable", "not_converged", "failed", "timeout"]).sum()))
        ps = df.loc[df["metric"] == "cpu_s_per_step", "value"].dropna()
        per_step.append(float(ps.median()) if len(ps) else np.nan)
        rt = df.loc[df["metric"] == "realtime_factor_at_max_stable", "value"].dropna()
        rtf.append(float(rt.median()) if len(rt) else np.nan)
    x = np.arange(len(runs))
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.2), layout="constrained")
    ax[0].plot(x, ok, "o-", label="ok")
    ax[0].plot(x, bad, "s-", label="not ok")
    ax[0].set(title="cases per run", xlabel="run (oldest to this)")
    ax[0].legend(fontsize=7)
    ax[1].semilogy(x, np.array(per_step) * 1e6, "o-")
    ax[1].set(title="median CPU per step (us)", xlabel="run")
    ax[2].semilogy(x, rtf, "o-")
    ax[2].set(title="median real-time factor at max stable step", xlabel="run")
    for a in ax:
        a.grid(alpha=0.3)
        a.set_xticks(x)
    labels = "".join(f"<li>{i}: {_e(r)}</li>" for i, r in enumerate(runs))
    return (f"<h2 id='history'>History (last {len(runs)} runs of suite {_e(info['suite'])} on this "
            f"machine)</h2><figure><img alt='history of headline metrics' src='{_png(fig)}'></figure>"
            f"<ul>{labels}</ul>")


def _comparison_section(cmp) -> str:
    if cmp is None:
        return ""
    t = cmp.table[cmp.table["verdict"].isin(["regression", "improved", "changed", "incomparable",
                                              "new", "missing"])]
    counts = ", ".join(f"{k}: {v}" for k, v in cmp.counts().items())
    head = (f"<h2 id='comparison'>Comparison with run {_e(cmp.baseline)}</h2><p>"
            f"{'<strong class=failed>REGRESSION</strong>' if cmp.has_regression else 'No regression'}"
            f" — {_e(counts)}. Rules: bench/compare.py.</p>")
    rows = []
    for r in t.itertuples(index=False):
        rows.append([f"<td class='l {_e(r.verdict)}'>{_e(r.verdict)}</td>", f"<td class='l'>{_e(r.case_id)}</td>",
                     f"<td class='l'>{_e(r.metric)}</td>", f"<td>{_fmt(r.baseline)}</td>",
                     f"<td>{_fmt(r.candidate)}</td>", f"<td class='l'>{_e(r.note)}</td>"])
    return head + (_table_html(["verdict", "case", "metric", "baseline", "candidate", "note"], rows)
                   if rows else "")


def render_report(store: ResultsStore, run_id: str, comparison=None) -> str:
    """The report of ``run_id`` as an HTML string."""
    info = store.run_info(run_id)
    table = case_table(store.results(run_id))
    parts = [f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
             f"<title>mskbench report {_e(run_id)}</title><style>{_CSS}</style></head><body>",
             "<h1>mskbench report</h1>"]
    # -- summary ---------------------------------------------------------------------
    counts = table["status"].value_counts().to_dict() if len(table) else {}
    finished = info["finished_at"] or "not finished (interrupted run: every finished case is shown)"
    parts.append("<h2 id='summary'>Summary</h2><table>"
                 f"<tr><th class='l'>run</th><td class='l'>{_e(run_id)}</td></tr>"
                 f"<tr><th class='l'>suite</th><td class='l'>{_e(info['suite'])}</td></tr>"
                 f"<tr><th class='l'>started</th><td class='l'>{_e(info['started_at'])}</td></tr>"
                 f"<tr><th class='l'>finished</th><td class='l'>{_e(finished)}</td></tr>"
                 f"<tr><th class='l'>commit</th><td class='l'>{_e(info['git_commit'])}</td></tr>"
                 f"<tr><th class='l'>cases</th><td class='l'>{len(table)}: "
                 + ", ".join(f"<span class='{_e(k)}'>{_e(k)} {v}</span>" for k, v in sorted(counts.items()))
                 + "</td></tr>" + _backend_summary(_sweep_rows(table)) + "</table>"
                 "<p>Sections: <a href='#references'>references</a>, "
                 "<a href='#stability'>step-size stability</a>, "
                 "<a href='#max-stable'>max stable step</a>, <a href='#mujoco'>MuJoCo</a>, "
                 "<a href='#results'>all results</a>, "
                 "<a href='#environment'>machine</a>.</p>")
    bad = table[table["status"] != "ok"] if len(table) else table
    if len(bad):
        parts.append(f"<h3>Cases not ok ({len(bad)})</h3><ul>" + "".join(
            f"<li>{_e(r.case_id)}: <span class='{_e(r.status)}'>{_e(r.status)}</span> — "
            f"{_e(str(r.message).splitlines()[0] if r.message else '')}</li>"
            for r in bad.itertuples()) + "</ul>")
    parts.append(_comparison_section(comparison))
    parts.append("<p>How to read this: each case integrates one problem's scenario in one form "
                 "with one fixed-step method. Errors are joint-angle errors over the whole "
                 "scenario against a certified reference (two stiff solvers agreeing). A step "
                 "is <em>stable</em> when the run stays bounded and its largest angle error "
                 "stays below the error ceiling; the max stable step is the largest swept step "
                 "with it and every smaller one stable. CPU times are process times of the "
                 "stepping loop measured in this run (medians of the repeats the suite asks for), "
                 "on the backend the summary names; the cost section says how much of them is "
                 "the kernels' own time.</p>")
    # -- references ------------------------------------------------------------------
    refs = table[table["method"].isin((REFERENCE_METHOD, NATIVE_REFERENCE_METHOD))] if len(table) else table
    if len(refs):
        rows = []
        for r in refs.itertuples(index=False):
            d = r._asdict()
            p = d["params"]
            rows.append([f"<td class='l'>{_e(d['problem'])}" + (" (MuJoCo native model)" if d["method"] ==
                                                                NATIVE_REFERENCE_METHOD else "") + "</td>",
                         f"<td class='l'>{_e(p.get('scenario'))}</td>",
                         f"<td class='l'>{_e(p.get('primary'))} / {_e(p.get('secondary'))}</td>",
                         f"<td class='{'ok' if d.get('certified') == 1 else 'failed'}'>"
                         f"{'yes' if d.get('certified') == 1 else 'NO'}</td>",
                         f"<td>{_fmt(d.get('ref_agreement_deg'))}</td>",
                         f"<td>{_fmt(p.get('tolerance_deg'))}</td>",
                         f"<td>{'cached' if p.get('from_cache') else 'computed'}</td>"])
        parts.append("<h2 id='references'>References</h2><p>Our forms' certified references "
                     "(two stiff solvers agreeing), and for the native MuJoCo variant its own "
                     "converged solution (RK4 at a small step agreeing with twice that step), "
                     "against which its integration error is measured.</p>" + _table_html(
            ["problem", "scenario", "solvers", "certified", "agreement (deg)", "tolerance (deg)",
             "source"], rows))
    # -- stability figures -----------------------------------------------------------
    sims = _sweep_rows(table)
    parts.append("<h2 id='stability'>Step-size stability and work-precision</h2>")
    for problem in dict.fromkeys(sims["problem"]) if len(sims) else []:
        src = _stability_figure(sims, problem)
        if src:
            parts.append(f"<figure><img alt='step-size stability of {_e(problem)}' src='{src}'>"
                         f"<figcaption>{_e(problem)}: left, RMS joint-angle error against step "
                         f"(dashed: 0.1 deg); right, CPU time per simulated second against error."
                         f"</figcaption></figure>")
    # -- max stable step -------------------------------------------------------------
    summ = table[table["case_id"].str.endswith("/summary")] if len(table) else table
    if len(summ):
        rows = []
        for r in summ.itertuples(index=False):
            d = r._asdict()
            at = _at_max_stable(sims, d)
            per = at.get("cpu_s_per_step")
            rows.append([f"<td class='l'>{_e(d['problem'])}</td>", f"<td class='l'>{_e(d['form'])}</td>",
                         f"<td class='l'>{_e(d['method'])}</td>",
                         f"<td>{_fmt(d.get('max_stable_step_s'))}</td>",
                         f"<td>{_fmt(d.get('step_for_0p1deg_s'))}</td>",
                         f"<td>{_fmt(d.get('step_for_1deg_s'))}</td>",
                         f"<td>{_fmt(d.get('cpu_per_sim_s_at_1deg'))}</td>",
                         f"<td>{_fmt(d.get('realtime_factor_at_max_stable'))}</td>",
                         f"<td>{_fmt(1e6 * per) if per is not None and per == per else ''}</td>",
                         f"<td>{_fmt(at.get('harness_overhead'))}</td>",
                         f"<td class='l'>{_e(at.get('params', {}).get('backend', ''))}</td>"])
        parts.append("<h2 id='max-stable'>Max stable step per method and form</h2><p>Steps for "
                     "0.1 and 1 deg RMS error interpolated log-log between swept steps; CPU s per "
                     "simulated s there (below 1: faster than real time). For the native MuJoCo "
                     "variant both use its integration error (against its own converged "
                     "solution), the others their error against the certified reference.</p>" + _table_html(
            ["problem", "form", "method", "max stable step (s)", "step for 0.1 deg RMS (s)",
             "step for 1 deg RMS (s)", "CPU s per simulated s at 1 deg",
             "real-time factor at max stable step", "CPU us/step there", "harness overhead there",
             "backend"], rows))
    # -- MuJoCo model-form gap -------------------------------------------------------
    mj = sims[sims["form"].astype(str).str.startswith("mujoco")] if len(sims) else sims
    if len(mj):
        rows = []
        for (problem, method), g in mj.groupby(["problem", "method"], sort=False):
            cells = [f"<td class='l'>{_e(problem)}</td>", f"<td class='l'>{_e(method)}</td>"]
            for variant in ("mujoco-matched", "mujoco-native"):
                v = g[(g["form"] == variant) & (g["stable"] == 1)].sort_values("step_s")
                if len(v):
                    r0 = v.iloc[0]
                    cells += [f"<td>{_fmt(r0['step_s'])}</td>", f"<td>{_fmt(r0['rms_error_deg'])}</td>",
                              f"<td>{_fmt(r0['cpu_s_per_step'] * 1e6 if r0['cpu_s_per_step'] == r0['cpu_s_per_step'] else None)}</td>"]
                else:
                    cells += ["<td>none stable</td>", "<td></td>", "<td></td>"]
            rows.append(cells)
        parts.append("<h2 id='mujoco'>MuJoCo: integrator error (matched) and model-form error "
                     "(native)</h2><p>At each variant's smallest stable step: the matched variant "
                     "(our muscles through MuJoCo callbacks) measures MuJoCo's integrator alone; "
                     "the native variant (MuJoCo's rigid-tendon muscles) adds the model-form error "
                     "of a MuJoCo muscle.</p>" + _table_html(
                         ["problem", "integrator", "matched: step (s)", "matched: RMS (deg)",
                          "matched: us/step", "native: step (s)", "native: RMS (deg)",
                          "native: us/step"], rows))
    parts.append(_cost_section(table, sims))
    from .scaling import scaling_section

    parts.append(scaling_section(table, sims, _png, _fmt, _e, _table_html))
    from .paper000 import paper000_section

    parts.append(paper000_section(table, _fmt, _e, _table_html))
    from .imported import imported_section

    parts.append(imported_section(table, _fmt, _e, _table_html))
    # -- micro-benchmarks (pytest-benchmark, ingested) ---------------------------------
    if len(table) and "form" in table and (table["form"] == "micro").any():
        micro = table[table["form"] == "micro"].sort_values("case_id")
        rows = [[f"<td class='l'>{_e(r.case_id)}</td>", f"<td class='l'>{_e(r.problem)}</td>",
                 f"<td class='l'>{_e(r.method)}</td>", f"<td>{_fmt(1e6 * r.cpu_s)}</td>",
                 f"<td>{_fmt(1e6 * r.cpu_s_iqr) if r.cpu_s_iqr == r.cpu_s_iqr else ''}</td>",
                 f"<td>{_fmt(r.rounds)}</td>"] for r in micro.itertuples(index=False)]
        parts.append("<h2 id='micro'>Micro-benchmarks (pytest-benchmark)</h2>" + _table_html(
            ["benchmark", "problem", "function", "median (us)", "IQR (us)", "rounds"], rows))
    # -- muscle redundancy (paper 001) -------------------------------------------------
    from .redundancy import redundancy_section

    parts.append(redundancy_section(store, run_id, table, _png))
    from .optimality import optimality_section

    parts.append(optimality_section(store, run_id, table, _png))
    from .optimality import moco_section

    parts.append(moco_section(store, run_id, table, _png))
    # -- all results -----------------------------------------------------------------
    parts.append("<h2 id='results'>All results</h2>")
    if len(sims):
        cols = [c for c in _TABLE_METRICS if c in sims.columns]
        rows = []
        for r in sims.itertuples(index=False):
            d = r._asdict()
            rows.append([f"<td class='l'>{_e(d['problem'])}</td>", f"<td class='l'>{_e(d['form'])}</td>",
                         f"<td class='l'>{_e(d['method'])}</td>", f"<td>{_fmt(d['step_s'])}</td>",
                         f"<td class='l {_e(d['status'])}' title='{_e(d['message'])}'>"
                         f"{_e(d['status'])}</td>"] + [f"<td>{_fmt(d[c])}</td>" for c in cols])
        parts.append(_table_html(["problem", "form", "method", "step (s)", "status", *cols], rows))
    else:
        parts.append("<p>No results recorded.</p>")
    parts.append(_history_section(store, run_id))
    # -- environment -----------------------------------------------------------------
    parts.append("<h2 id='environment'>Machine and versions</h2><table>" + "".join(
        f"<tr><th class='l'>{_e(k)}</th><td class='l'>{_e(v)}</td></tr>"
        for k, v in {**info["machine"], **info["versions"]}.items()) + "</table>")
    parts.append("</body></html>")
    text = "\n".join(parts)
    # Links down to every section, right after the title.
    import re

    toc = re.findall(r"<h2 id='([^']+)'>(.*?)</h2>", text)
    if toc and "</h1>" in text:
        nav = "<nav><p>" + " · ".join(f"<a href='#{i}'>{re.sub('<[^>]+>', '', t)}</a>" for i, t in toc) + "</p></nav>"
        text = text.replace("</h1>", "</h1>" + nav, 1)
    return text


def write_report(store: ResultsStore, run_id: str, path: str | os.PathLike, comparison=None) -> str:
    """Write the report of ``run_id`` to ``path`` (atomically); returns the path. With a
    :class:`~bench.compare.Comparison` the report includes it after the summary."""
    text = render_report(store, run_id, comparison)
    tmp = os.fspath(path) + ".tmp"
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write(text)
    os.replace(tmp, path)
    return os.fspath(path)
