"""The HTML report of one run: one self-contained file, figures inline as PNG.

Sections: summary (what ran, how many cases per status, failures with their
messages), accuracy and cost per problem (a figure of RMS angle error against step
and a figure of CPU time per step), the full results table, machine and versions.
Every string that comes from the store is HTML-escaped.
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
body{font-family:system-ui,sans-serif;margin:2em;max-width:80em;color:#222}
table{border-collapse:collapse;font-size:0.85em;margin:1em 0}
th,td{border:1px solid #ccc;padding:0.25em 0.5em;text-align:right}
th{background:#f0f0f0} td.l,th.l{text-align:left}
.ok{color:#176b1b}.unstable,.failed,.timeout,.not_converged{color:#a40000;font-weight:bold}
figure{margin:1em 0} figcaption{font-size:0.85em;color:#555}
pre{background:#f7f7f7;padding:0.5em;white-space:pre-wrap}
"""

_TABLE_METRICS = ("stable", "rms_error_deg", "max_abs_error_deg", "cpu_s", "cpu_s_per_step",
                  "realtime_factor", "newton_iterations", "n_steps")


def _e(x) -> str:
    return html.escape("" if x is None else str(x))


def _png(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def _fmt(v) -> str:
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return ""
    if isinstance(v, (int, np.integer)) or float(v).is_integer() and abs(v) < 1e6:
        return f"{int(v)}"
    return f"{v:.4g}"


def case_table(df: pd.DataFrame) -> pd.DataFrame:
    """One row per case (in run order) with its status, message, step and metrics."""
    records = {}
    for r in df.itertuples(index=False):
        rec = records.get(r.case_id)
        if rec is None:
            params = json.loads(r.params) if r.params else {}
            rec = records[r.case_id] = {"case_id": r.case_id, "problem": r.problem, "form": r.form,
                                        "method": r.method, "step_s": params.get("step_s"),
                                        "status": r.status, "message": r.message}
        rec[r.metric] = r.value
    table = pd.DataFrame(list(records.values()))
    for c in _TABLE_METRICS:
        if c not in table and len(table):
            table[c] = np.nan
    return table


def _error_figure(table: pd.DataFrame, problem: str) -> str | None:
    sub = table[(table["problem"] == problem) & table["step_s"].notna()]
    sub = sub.astype({"step_s": float, "rms_error_deg": float, "cpu_s_per_step": float})
    if sub.empty or "rms_error_deg" not in sub:
        return None
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6), layout="constrained")
    for (form, method), g in sub.groupby(["form", "method"]):
        g = g.sort_values("step_s")
        label = f"{method} ({form})"
        ok = g["rms_error_deg"].notna() & (g["rms_error_deg"] > 0)
        line = axes[0].loglog(g["step_s"][ok], g["rms_error_deg"][ok], "o-", label=label)
        bad = g[g["status"] != "ok"]
        if len(bad):
            axes[0].loglog(bad["step_s"], np.full(len(bad), np.nanmax(sub["rms_error_deg"]) * 3
                                                  if sub["rms_error_deg"].notna().any() else 1.0),
                           "x", color=line[0].get_color(), markersize=9)
        if "cpu_s_per_step" in g:
            axes[1].loglog(g["step_s"], g["cpu_s_per_step"] * 1e6, "o-", label=label)
    axes[0].set(xlabel="step h (s)", ylabel="RMS joint-angle error (deg)",
                title=f"{problem}: accuracy (x = not ok)")
    axes[1].set(xlabel="step h (s)", ylabel="CPU per step (µs)", title=f"{problem}: cost")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=7)
    return _png(fig)


def render_report(store: ResultsStore, run_id: str) -> str:
    """The report of ``run_id`` as an HTML string."""
    info = store.run_info(run_id)
    df = store.results(run_id)
    table = case_table(df)
    parts = [f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
             f"<title>mskbench report {_e(run_id)}</title><style>{_CSS}</style></head><body>",
             f"<h1>mskbench report</h1>"]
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
                 + "</td></tr></table>")
    bad = table[table["status"] != "ok"] if len(table) else table
    if len(bad):
        parts.append("<h3>Cases not ok</h3><ul>" + "".join(
            f"<li><a href='#results'>{_e(r.case_id)}</a>: <span class='{_e(r.status)}'>"
            f"{_e(r.status)}</span> — {_e(str(r.message).splitlines()[0] if r.message else '')}</li>"
            for r in bad.itertuples()) + "</ul>")
    parts.append("<p>How to read this: each case integrates one problem's scenario in one form "
                 "with one fixed-step method. Errors are joint-angle errors against a stiff "
                 "reference (scipy Radau with the exact Jacobian, rtol = atol = 1e-10) on the "
                 "method's own output grid; CPU times are process time of the stepping loop "
                 "in this run (single measurements, noisy).</p>")
    # -- per problem figures ---------------------------------------------------------
    parts.append("<h2 id='accuracy'>Accuracy and cost</h2>")
    for problem in dict.fromkeys(table["problem"]) if len(table) else []:
        src = _error_figure(table, problem)
        if src:
            parts.append(f"<figure><img alt='accuracy and cost for {_e(problem)}' src='{src}'>"
                         f"<figcaption>{_e(problem)}: RMS joint-angle error and CPU time per step "
                         f"against step size.</figcaption></figure>")
    # -- table -----------------------------------------------------------------------
    parts.append("<h2 id='results'>Results</h2>")
    if len(table):
        cols = [c for c in _TABLE_METRICS if c in table.columns]
        head = "".join(f"<th class='l'>{h}</th>" for h in ("case", "problem", "form", "method")) + \
            "<th>step (s)</th><th class='l'>status</th>" + "".join(f"<th>{_e(c)}</th>" for c in cols)
        rows = []
        for r in table.itertuples(index=False):
            d = r._asdict()
            rows.append("<tr>" + "".join(f"<td class='l'>{_e(d[k])}</td>" for k in
                                         ("case_id", "problem", "form", "method"))
                        + f"<td>{_fmt(d['step_s'])}</td><td class='l {_e(d['status'])}' "
                          f"title='{_e(d['message'])}'>{_e(d['status'])}</td>"
                        + "".join(f"<td>{_fmt(d[c])}</td>" for c in cols) + "</tr>")
        parts.append(f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(rows)}</tbody></table>")
    else:
        parts.append("<p>No results recorded.</p>")
    # -- environment -----------------------------------------------------------------
    parts.append("<h2 id='environment'>Machine and versions</h2><table>" + "".join(
        f"<tr><th class='l'>{_e(k)}</th><td class='l'>{_e(v)}</td></tr>"
        for k, v in {**info["machine"], **info["versions"]}.items()) + "</table>")
    parts.append("</body></html>")
    return "\n".join(parts)


def write_report(store: ResultsStore, run_id: str, path: str | os.PathLike) -> str:
    """Write the report of ``run_id`` to ``path``; returns the path."""
    text = render_report(store, run_id)
    tmp = os.fspath(path) + ".tmp"
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write(text)
    os.replace(tmp, path)
    return os.fspath(path)
