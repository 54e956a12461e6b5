"""Report section: the NLP solver comparison (rows of kind ``study:solvers``), one table per NLP."""

from __future__ import annotations

import pandas as pd

from .format import number as _num
from .format import table as html_table
from .format import text as _e


def _nlp_table(sub: pd.DataFrame) -> str:
    ok = sub[(sub["status"] == "ok") & sub["cpu_s"].notna()] if "cpu_s" in sub else sub.iloc[0:0]
    fastest = ok.loc[ok["cpu_s"].idxmin()] if len(ok) else None
    rows, attrs = [], []
    for r in sub.itertuples(index=False):
        d = r._asdict()
        p = d["params"]
        best = fastest is not None and d["case_id"] == fastest["case_id"]
        cells = [_e(p.get("solver")), _e(p.get("compile")), _e(d["status"]),
                 _num(d.get("iterations"), "{:.0f}"), _num(d.get("cpu_s"), "{:.3f}"),
                 _num(None if d.get("cpu_s_per_iteration") is None else 1e3 * d["cpu_s_per_iteration"], "{:.2f}"),
                 _num(d.get("cpu_s_function_evals"), "{:.3f}"), _num(d.get("build_s"), "{:.2f}"),
                 _num(d.get("compile_s"), "{:.2f}"), _num(d.get("objective"), "{:.6g}"),
                 _num(d.get("objective_rel_diff"), "{:.1e}"),
                 _e(d["message"] if d["status"] != "ok" else "")]
        attrs.append(" style='font-weight:bold'" if best else "")
        rows.append(cells)
    head = ["solver", "evaluation", "status", "iterations", "CPU (s)", "CPU / iteration (ms)",
            "of which evaluations (s)", "build (s)", "compile (s)", "objective", "rel. diff vs IPOPT-MUMPS",
            "message"]
    nlp = sub["params"].iloc[0].get("nlp", sub["case_id"].iloc[0].rsplit("/", 2)[0])
    size = sub["params"].iloc[0].get("n_variables")
    return (f"<h3>{_e(nlp)}</h3><p class='m'>{_e(size)} variables; fastest converged solve in bold</p>"
            + html_table(head, rows, left=(0, 1, 2, -1), row_attrs=attrs))


def solver_section(ctx) -> str:
    """The same NLPs under every solver and evaluation mode; empty without such rows."""
    t = ctx.of_kind("study:solvers")
    if t.empty:
        return ""
    groups = {}
    for i, p in zip(t.index, t["params"]):
        groups.setdefault(p.get("nlp", t.at[i, "problem"]), []).append(i)
    parts = ["<p>The same NLPs solved by each NLP solver "
             "(IPOPT with MUMPS or SPRAL, FATROP, MadNLP where CasADi has it) with the NLP's functions "
             "evaluated in CasADi's virtual machine (<code>none</code>), expanded to scalar form "
             "(<code>expand</code>) or compiled to C (<code>jit</code>; compile time apart, 0 from the "
             "cache). CPU is the median over repeats of one solve's process time. <code>fatrop</code> is "
             "FATROP in its generic mode on the by-kind transcription (one dense stage: small NLPs only); "
             "<code>fatrop-stages</code> is FATROP on the stage-ordered transcription of the one-step "
             "schemes, its Riccati recursion exploiting the stages.</p>"]
    for _, idx in groups.items():
        parts.append(_nlp_table(t.loc[idx]))
    return "".join(parts)
