"""The HTML report of one run: one self-contained file, figures inline as PNG.

The first screen is the verdict (regressions against the baseline, cases failed by an
error, uncertified references: PASS when none) and the headline numbers (per problem the
max stable step per form and the cheapest method at 1 and 0.1 deg RMS; the collocation
convergence matrix; the optimality verdicts), each linking to its section. Then one
section per kind of result the run holds, each built by its own function from the
store's row kinds (bench/store.py ``KINDS``): comparison, summary, references,
step-size stability (per problem and form: error against step, paper 000 Fig. 5b style,
and work-precision), max stable steps, MuJoCo, cost, scaling, paper 000, imported
models, micro-benchmarks, redundancy, optimality, collocation solvers, Moco, all results, history, machine.
The navigation lists the sections present. Figures share one encoding
(:mod:`reports.style`). Every string from the store is HTML-escaped.
"""

from __future__ import annotations

import base64
import io
import json
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from bench.store import ResultsStore  # noqa: E402

from .cells import text as _e  # noqa: E402

_CSS = """
body{font-family:system-ui,sans-serif;margin:2em;max-width:90em;color:#222}
table{border-collapse:collapse;font-size:0.85em;margin:1em 0}
th,td{border:1px solid #ccc;padding:0.25em 0.5em;text-align:right}
tr.paper td,tr.paper th{background:#eee;color:#555}
.skipped{color:#8a5a00}
th{background:#f0f0f0} td.l,th.l{text-align:left}
.ok{color:#176b1b}.unstable,.failed,.timeout,.not_converged{color:#a40000;font-weight:bold}
figure{margin:1em 0} figcaption{font-size:0.85em;color:#555}
.m{color:#555;font-size:0.9em} h1{margin-bottom:0.2em} nav p{margin-top:0;font-size:0.85em}
"""

_TABLE_METRICS = ("stable", "rms_error_deg", "max_abs_error_deg", "cpu_s", "cpu_s_per_step",
                  "realtime_factor", "kernel_s_per_step", "harness_overhead", "newton_iterations",
                  "n_steps")
KERNELS_METHOD = "compiled_kernels"
REFERENCE_METHOD = "certified_reference"
NATIVE_REFERENCE_METHOD = "native_reference"


#: When a list, every report figure is also appended here (``mskbench export`` saves them).
FIGURE_SINK: list | None = None


def _png(fig) -> str:
    if FIGURE_SINK is not None:  # collected for export (saved as vector files there)
        FIGURE_SINK.append(fig)
        return ""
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
                                        "status": r.status, "message": r.message,
                                        "kind": getattr(r, "kind", None) or ""}
        rec[r.metric] = r.value
        if r.metric == "verdict":  # a check's verdict: its reason is the row's message
            rec["verdict_reason"] = r.message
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
    kern = _of_kind(table, "kernels")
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


def _of_kind(table, *kinds):
    """The case table's rows of the given store kinds (bench/store.py KINDS)."""
    if not len(table) or "kind" not in table:
        return table.iloc[0:0] if len(table) else table
    return table[table["kind"].isin(kinds)].copy()


def _sweep_rows(table):
    return _of_kind(table, "case")


def _stability_figure(sims: pd.DataFrame, problem: str) -> str | None:
    """Per form (one row of axes each, so no axes holds more than a form's methods): RMS
    error against step, and CPU per simulated second against error (reports/style.py)."""
    from .style import series_style

    sub = sims[sims["problem"] == problem]
    if sub.empty:
        return None
    sub = sub.astype({"step_s": float, "rms_error_deg": float, "cpu_s_per_step": float,
                      "stable": float})
    forms = list(dict.fromkeys(sub["form"]))
    height = 2.9 * len(forms) + 0.6
    # a fixed layout: matplotlib's constrained layout doubled the cost of these figures
    fig, axes = plt.subplots(len(forms), 2, figsize=(11, height), squeeze=False, sharex="col", sharey="col")
    fig.subplots_adjust(left=0.09, right=0.985, bottom=0.5 / height, top=1 - 0.35 / height, hspace=0.12,
                        wspace=0.2)
    top = np.nanmax(sub["rms_error_deg"]) if sub["rms_error_deg"].notna().any() else 1.0
    for row, form in zip(axes, forms):
        for method, g in sub[sub["form"] == form].groupby("method", sort=False):
            style = series_style(method, form)
            g = g.sort_values("step_s")
            err = g["rms_error_deg"]
            if form == "mujoco-native" and "rms_integration_error_deg" in g:  # the same integration error
                err = g["rms_integration_error_deg"].astype(float)
            ok = (g["stable"] == 1) & err.notna() & (err > 0)
            row[0].loglog(g["step_s"][ok], err[ok], label=method, **style)
            bad = g[g["stable"] != 1]
            if len(bad):  # an expected result of a stability sweep: drawn, not listed as a failure
                row[0].loglog(bad["step_s"], np.full(len(bad), top * 5), "x", color=style["color"],
                              markersize=8)
            cost = g["cpu_s_per_step"] / g["step_s"]  # CPU s per simulated s
            okw = (g["stable"] == 1) & err.notna() & (err > 0)
            row[1].loglog(err[okw], cost[okw], label=method, **style)
        row[0].axhline(0.1, color="0.5", lw=0.8, ls="--")
        row[1].axvline(0.1, color="0.5", lw=0.8, ls="--")
        row[1].axhline(1.0, color="0.7", lw=0.8)
        row[0].set(ylabel=f"{form}\nRMS angle error (deg)" + ("\n(integration error)" if form == "mujoco-native" else ""))
        row[1].set(ylabel="CPU s per simulated s")
        row[0].legend(fontsize=7, loc="lower right")
        for ax in row:
            ax.grid(True, which="both", alpha=0.3)
    axes[0][0].set_title(f"{problem}: error vs step (x: not stable)")
    axes[0][1].set_title(f"{problem}: work-precision (below 1: faster than real time)")
    axes[-1][0].set(xlabel="step h (s)")
    axes[-1][1].set(xlabel="RMS joint-angle error (deg; MuJoCo native: integration error)")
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
    order = {"regression": 0, "changed": 1, "missing": 2, "new": 3, "incomparable": 4, "improved": 5}
    for r in sorted(t.itertuples(index=False), key=lambda r: order.get(r.verdict, 9)):
        p = getattr(r, "p_value", None)
        rows.append([f"<td class='l {_e(r.verdict)}'>{_e(r.verdict)}</td>", f"<td class='l'>{_e(r.case_id)}</td>",
                     f"<td class='l'>{_e(r.metric)}</td>", f"<td>{_fmt(r.baseline)}</td>",
                     f"<td>{_fmt(r.candidate)}</td>", f"<td>{_fmt(p) if p is not None and p == p else ''}</td>",
                     f"<td class='l'>{_e(r.note)}</td>"])
    st = getattr(cmp, "settings", {}) or {}
    rules = (f" Timings: a regression when the ratio of medians exceeds {st.get('threshold', '?')} (raised to "
             f"the timing's noise floor from {st.get('history_runs', 0)} earlier runs) and a one-sided "
             f"Mann-Whitney test on the samples gives p &le; {st.get('alpha', '?')}; accuracy, stability and "
             f"status changes are exact." if st else "")
    head = head.replace(" Rules: bench/compare.py.</p>", f"{rules} Rules: bench/compare.py.</p>")
    return head + (_table_html(["verdict", "case", "metric", "baseline", "candidate", "p", "note"], rows)
                   if rows else "")


def _verdict_section(table, comparison) -> str:
    """The run's verdict: regressions against the baseline, cases failed by an error,
    uncertified references; PASS when there are none."""
    from bench.compare import failed_by_error

    parts, bad = [], False
    if comparison is not None:
        reg = comparison.regressions
        if len(reg):
            bad = True
            worst = reg.head(5)
            parts.append(f"<li><a href='#comparison'><strong class='failed'>{len(reg)} regression(s)</strong></a> "
                         f"against run {_e(comparison.baseline)}: " + "; ".join(
                             f"{_e(r.case_id)} {_e(r.metric)} ({_e(r.note)})" for r in worst.itertuples())
                         + (" ..." if len(reg) > 5 else "") + "</li>")
        else:
            parts.append(f"<li class='ok'>no regression against run {_e(comparison.baseline)} "
                         f"(<a href='#comparison'>comparison</a>)</li>")
    else:
        parts.append("<li>not compared with a baseline (<code>mskbench run --compare-to latest</code>)</li>")
    failed = failed_by_error(table)
    if len(failed):
        bad = True
        parts.append(f"<li><strong class='failed'>{len(failed)} case(s) failed by an error</strong>: " + "; ".join(
            f"{_e(r.case_id)}: {_e(str(r.message).splitlines()[0] if r.message else '')}"
            for r in failed.head(10).itertuples()) + (" ..." if len(failed) > 10 else "") + "</li>")
    else:
        parts.append("<li class='ok'>no case failed by an error</li>")
    refs = _of_kind(table, "reference", "native_reference")
    if len(refs):
        unc = refs[refs.get("certified", pd.Series(np.nan, index=refs.index)) != 1]
        if len(unc):
            bad = True
            parts.append(f"<li><a href='#references'><strong class='failed'>{len(unc)} reference(s) not "
                         f"certified</strong></a>: " + "; ".join(
                             f"{_e(r.case_id)} ({_e(str(r.message).splitlines()[0] if r.message else '')})"
                             for r in unc.itertuples()) + " — errors against them are not certified</li>")
        else:
            parts.append(f"<li class='ok'>all {len(refs)} references certified "
                         f"(<a href='#references'>references</a>)</li>")
    sims = _sweep_rows(table)
    if len(sims):
        st = sims["status"].value_counts().to_dict()
        expected = {k: v for k, v in st.items() if k in ("unstable", "not_converged")}
        if expected:
            parts.append("<li>" + ", ".join(f"{v} {k}" for k, v in expected.items())
                         + " fixed-step cases: expected results of the stability sweeps, shown in the "
                         "<a href='#stability'>figures</a> and <a href='#max-stable'>tables</a></li>")
        if st.get("timeout"):
            parts.append(f"<li>{st['timeout']} fixed-step case(s) timed out (see the "
                         f"<a href='#results'>results</a>)</li>")
    head = ("<strong class='failed'>FAIL</strong>" if bad else "<strong class='ok'>PASS</strong>")
    return f"<h2 id='verdict'>Verdict: {head}</h2><ul>" + "".join(parts) + "</ul>"


def _headline_section(table) -> str:
    """Per problem: max stable step per form, the cheapest method at 1 and 0.1 deg RMS; the
    collocation convergence matrix; the optimality verdicts. Each links to its section."""
    summ = _of_kind(table, "summary")
    parts = []
    if len(summ):
        rows = []
        for problem, g in summ.groupby("problem", sort=False):
            def best(metric, lowest):
                if metric not in g:
                    return "—"
                v = g[g[metric].notna()]
                if not len(v):
                    return "—"
                r = v.loc[v[metric].astype(float).idxmin() if lowest else v[metric].astype(float).idxmax()]
                return f"{_fmt(r[metric])} <span class='m'>{_e(r['method'])} ({_e(r['form'])})</span>"

            stable = []
            for form, f in g.groupby("form", sort=False):
                v = f[f["max_stable_step_s"].notna()] if "max_stable_step_s" in f else f.iloc[0:0]
                if len(v):
                    h = v["max_stable_step_s"].astype(float).max()
                    tied = v[np.isclose(v["max_stable_step_s"].astype(float), h, rtol=1e-9)]
                    # the sweep's largest step: stable there says "at least", not "at most"
                    edge = any(np.isclose(h, max(p.get("steps_s") or [np.nan]), rtol=1e-9) for p in tied["params"])
                    stable.append(f"{_e(form)}: {'&ge; ' if edge else ''}{_fmt(h)} "
                                  f"<span class='m'>{_e(', '.join(tied['method']))}</span>")
                else:
                    stable.append(f"{_e(form)}: none stable")
            rows.append([f"<td class='l'><a href='#stab-{_e(problem)}'>{_e(problem)}</a></td>",
                         f"<td class='l'>{'<br>'.join(stable)}</td>",
                         f"<td class='l'>{best('cpu_per_sim_s_at_1deg', True)}</td>",
                         f"<td class='l'>{best('cpu_per_sim_s_at_0p1deg', True)}</td>"])
        parts.append("<p>Max stable step (s) per form (&ge;: stable at the largest step swept) and the "
                     "cheapest method for 1 and 0.1 deg RMS joint-angle error, in CPU seconds per simulated "
                     "second (below 1: faster than real time; MuJoCo native: at its integration error).</p>"
                     + _table_html(["problem", "max stable step per form", "cheapest at 1 deg",
                                    "cheapest at 0.1 deg"], rows))
    red = table[table["kind"] == "study:redundancy"] if len(table) and "kind" in table else table.iloc[0:0]
    if len(red) and "converged" in red:
        solves = red[red["converged"].notna()]
        rows = []
        for problem, g in solves.groupby("problem", sort=False):
            keys = [(p.get("formulation"), p.get("start")) for p in g["params"]]
            cells = {}
            for (f, start), conv in zip(keys, g["converged"]):
                n, k = cells.get((f, start), (0, 0))
                cells[(f, start)] = (n + 1, k + int(conv == 1))
            forms = sorted({f for f, _ in cells if f is not None})
            for start in ("hot", "arbitrary"):
                rows.append([f"<td class='l'><a href='#redundancy'>{_e(problem)}</a></td>",
                             f"<td class='l'>{start}</td>"]
                            + [f"<td class='{'ok' if cells.get((f, start), (0, 0))[0] == cells.get((f, start), (0, 0))[1] else 'failed'}'>"
                               f"{cells.get((f, start), (0, 0))[1]}/{cells.get((f, start), (0, 0))[0]}</td>"
                               for f in forms])
        if rows:
            parts.append("<p>Direct collocation (paper 001): solves converged per formulation and start "
                         "(over bounds, transcriptions and meshes).</p>"
                         + _table_html(["problem", "start", *[f"formulation {f}" for f in forms]], rows))
    ver = table[table["verdict"].notna()] if len(table) and "verdict" in table else table.iloc[0:0]
    if len(ver):
        from .optimality import VERDICT_NAMES

        rows = []
        for (problem, kind), g in ver.groupby(["problem", "kind"], sort=False):
            counts = g["verdict"].astype(int).map(VERDICT_NAMES).value_counts().to_dict()
            rows.append([f"<td class='l'><a href='#optimality'>{_e(problem)}</a></td>",
                         f"<td class='l'>{_e(kind.removeprefix('study:'))}</td>"]
                        + [f"<td class='{c}'>{counts.get(name, 0)}</td>" for name, c in
                           (("pass", "ok"), ("inconclusive", ""), ("fail", "failed"))])
        parts.append("<p>Optimality checks: verdicts per check (reasons in the section).</p>"
                     + _table_html(["problem", "check", "pass", "inconclusive", "fail"], rows))
    return ("<h2 id='headline'>Headline numbers</h2>" + "".join(parts)) if parts else ""


def _summary_section(info, table) -> str:
    counts = table["status"].value_counts().to_dict() if len(table) else {}
    finished = info["finished_at"] or "not finished (interrupted run: every finished case is shown)"
    return ("<h2 id='summary'>Summary</h2><table>"
            f"<tr><th class='l'>run</th><td class='l'>{_e(info['run_id'])}</td></tr>"
            f"<tr><th class='l'>suite</th><td class='l'>{_e(info['suite'])}</td></tr>"
            f"<tr><th class='l'>started</th><td class='l'>{_e(info['started_at'])}</td></tr>"
            f"<tr><th class='l'>finished</th><td class='l'>{_e(finished)}</td></tr>"
            f"<tr><th class='l'>commit</th><td class='l'>{_e(info['git_commit'])}</td></tr>"
            f"<tr><th class='l'>cases</th><td class='l'>{len(table)}: "
            + ", ".join(f"<span class='{_e(k)}'>{_e(k)} {v}</span>" for k, v in sorted(counts.items()))
            + "</td></tr>" + _backend_summary(_sweep_rows(table)) + "</table>"
            "<p>How to read this: each case integrates one problem's scenario in one form "
            "with one fixed-step method. Errors are joint-angle errors over the whole "
            "scenario against a certified reference (two stiff solvers agreeing). A step "
            "is <em>stable</em> when the run stays bounded and its largest angle error "
            "stays below the error ceiling; the max stable step is the largest swept step "
            "with it and every smaller one stable; an unstable step is a result of the sweep, "
            "not a failure. CPU times are process times of the "
            "stepping loop measured in this run (medians of at least 3 samples of at least 20 ms), "
            "on the backend the summary names; the cost section says how much of them is "
            "the kernels' own time. Figures: a colour per method, a marker per form, a line "
            "style per MuJoCo variant (solid matched, dashed native).</p>")


def _references_section(table) -> str:
    refs = _of_kind(table, "reference", "native_reference")
    if not len(refs):
        return ""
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
    return ("<h2 id='references'>References</h2><p>Our forms' certified references "
            "(two stiff solvers agreeing), and for the native MuJoCo variant its own "
            "converged solution (RK4 at a small step agreeing with twice that step), "
            "against which its integration error is measured.</p>" + _table_html(
                ["problem", "scenario", "solvers", "certified", "agreement (deg)", "tolerance (deg)",
                 "source"], rows))


def _stability_section(sims) -> str:
    if not len(sims):
        return ""
    parts = ["<h2 id='stability'>Step-size stability and work-precision</h2>"]
    for problem in dict.fromkeys(sims["problem"]):
        src = _stability_figure(sims, problem)
        if src:
            parts.append(f"<figure id='stab-{_e(problem)}'><img alt='step-size stability of {_e(problem)}' "
                         f"src='{src}'><figcaption>{_e(problem)}, one row per form: left, RMS joint-angle "
                         f"error against step (dashed: 0.1 deg; x: steps that were not stable; MuJoCo native: its "
                         f"integration error, against its own converged solution); right, CPU "
                         f"time per simulated second against error.</figcaption></figure>")
    return "".join(parts)


def _max_stable_section(table, sims) -> str:
    summ = _of_kind(table, "summary")
    if not len(summ):
        return ""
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
    return ("<h2 id='max-stable'>Max stable step per method and form</h2><p>Steps for "
            "0.1 and 1 deg RMS error interpolated log-log between swept steps; CPU s per "
            "simulated s there (below 1: faster than real time). For the native MuJoCo "
            "variant both use its integration error (against its own converged "
            "solution), the others their error against the certified reference.</p>" + _table_html(
                ["problem", "form", "method", "max stable step (s)", "step for 0.1 deg RMS (s)",
                 "step for 1 deg RMS (s)", "CPU s per simulated s at 1 deg",
                 "real-time factor at max stable step", "CPU us/step there", "harness overhead there",
                 "backend"], rows))


def _mujoco_section(sims) -> str:
    mj = sims[sims["form"].astype(str).str.startswith("mujoco")] if len(sims) else sims
    if not len(mj):
        return ""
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
    return ("<h2 id='mujoco'>MuJoCo: integrator error (matched) and model-form error "
            "(native)</h2><p>At each variant's smallest stable step: the matched variant "
            "(our muscles through MuJoCo callbacks) measures MuJoCo's integrator alone; "
            "the native variant (MuJoCo's rigid-tendon muscles) adds the model-form error "
            "of a MuJoCo muscle.</p>" + _table_html(
                ["problem", "integrator", "matched: step (s)", "matched: RMS (deg)",
                 "matched: us/step", "native: step (s)", "native: RMS (deg)",
                 "native: us/step"], rows))


def _micro_section(table) -> str:
    micro = _of_kind(table, "micro")
    if not len(micro):
        return ""
    micro = micro.sort_values("case_id")
    for c in ("cpu_s", "cpu_s_iqr", "rounds"):
        if c not in micro:
            micro[c] = np.nan
    rows = [[f"<td class='l'>{_e(r.case_id)}</td>", f"<td class='l'>{_e(r.problem)}</td>",
             f"<td class='l'>{_e(r.method)}</td>", f"<td>{_fmt(1e6 * r.cpu_s)}</td>",
             f"<td>{_fmt(1e6 * r.cpu_s_iqr) if r.cpu_s_iqr == r.cpu_s_iqr else ''}</td>",
             f"<td>{_fmt(r.rounds)}</td>"] for r in micro.itertuples(index=False)]
    return "<h2 id='micro'>Micro-benchmarks (pytest-benchmark)</h2>" + _table_html(
        ["benchmark", "problem", "function", "median (us)", "IQR (us)", "rounds"], rows)


def _results_section(sims) -> str:
    parts = ["<h2 id='results'>All results</h2>"]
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
        parts.append("<p>No fixed-step results recorded.</p>")
    return "".join(parts)


def _environment_section(info) -> str:
    return ("<h2 id='environment'>Machine and versions</h2><table>" + "".join(
        f"<tr><th class='l'>{_e(k)}</th><td class='l'>{_e(v)}</td></tr>"
        for k, v in {**info["machine"], **info["versions"]}.items()) + "</table>")


def render_report(store: ResultsStore, run_id: str, comparison=None) -> str:
    """The report of ``run_id`` as an HTML string: the verdict and the headline numbers
    first, then one section per kind of result present (each built by its own function),
    and navigation to the sections present."""
    from .adaptive import work_precision_section
    from .imported import imported_section
    from .optimality import moco_section, optimality_section
    from .paper000 import paper000_section
    from .redundancy import redundancy_section
    from .scaling import scaling_section
    from .solvers import solver_section
    from .stiffness import stiffness_section

    info = store.run_info(run_id)
    table = case_table(store.results(run_id))
    sims = _sweep_rows(table)
    sections = [
        _verdict_section(table, comparison),
        _headline_section(table),
        _comparison_section(comparison),
        _summary_section(info, table),
        _references_section(table),
        _stability_section(sims),
        work_precision_section(table, sims, _png),
        _max_stable_section(table, sims),
        stiffness_section(table),
        _mujoco_section(sims),
        _cost_section(table, sims),
        scaling_section(table, sims, _png, _fmt, _e, _table_html),
        paper000_section(table, _fmt, _e, _table_html),
        imported_section(table, _fmt, _e, _table_html),
        _micro_section(table),
        redundancy_section(store, run_id, table, _png),
        optimality_section(store, run_id, table, _png),
        solver_section(table),
        moco_section(store, run_id, table, _png),
        _results_section(sims),
        _history_section(store, run_id),
        _environment_section(info),
    ]
    import re

    body = "\n".join(x for x in sections if x)
    toc = re.findall(r"<h2 id='([^']+)'>(.*?)</h2>", body)
    nav = "<nav><p>" + " · ".join(f"<a href='#{i}'>{re.sub('<[^>]+>', '', t)}</a>" for i, t in toc) + "</p></nav>"
    return (f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
            f"<title>mskbench report {_e(run_id)}</title><style>{_CSS}</style></head><body>"
            f"<h1>mskbench report <span class='m'>{_e(info['suite'])} · {_e(run_id)}</span></h1>"
            f"{nav}\n{body}\n</body></html>")


def write_report(store: ResultsStore, run_id: str, path: str | os.PathLike, comparison=None) -> str:
    """Write the report of ``run_id`` to ``path`` (atomically); returns the path. With a
    :class:`~bench.compare.Comparison` the report includes it after the summary."""
    text = render_report(store, run_id, comparison)
    tmp = os.fspath(path) + ".tmp"
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write(text)
    os.replace(tmp, path)
    return os.fspath(path)
