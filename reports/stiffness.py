"""Report section: each problem's Jacobian spectrum along its reference
(rows of kind ``study:stiffness``) beside the measured max stable steps it explains."""

from __future__ import annotations

import pandas as pd

from .format import number as _num
from .format import table as html_table
from .format import text as _e

#: The explicit methods whose measured max stable steps are set beside the spectrum.
EXPLICIT = ("explicit_euler", "rk4")


def _max_stable(table: pd.DataFrame, problem: str, scenario: str, method: str):
    if "max_stable_step_s" not in table:
        return None
    sub = table[(table["problem"] == problem) & (table["method"] == method) & (table["form"] == "explicit")
                & table["max_stable_step_s"].notna()]
    sub = sub[sub["params"].map(lambda p: p.get("scenario") in (None, scenario))]
    return None if sub.empty else float(sub["max_stable_step_s"].iloc[0])


def stiffness_section(ctx) -> str:
    """The Jacobian spectrum along each reference beside the measured stable steps; empty
    without stiffness rows."""
    table = ctx.table
    st = ctx.of_kind("study:stiffness")
    if st.empty:
        return ""
    head = ["problem", "scenario", "max |λ| (1/s)", "min Re λ (1/s)", "max Re λ (1/s)", "stiffness ratio",
            "explicit Euler linear bound (s)", "measured max stable: explicit_euler (s)", "rk4 (s)", "status"]
    rows = []
    for r in st.itertuples(index=False):
        d = r._asdict()
        sc = d["params"].get("scenario")
        cells = [_e(d["problem"]), _e(sc), _num(d.get("eig_max_abs"), "{:.3g}"), _num(d.get("eig_min_real"), "{:.3g}"),
                 _num(d.get("eig_max_real"), "{:.3g}"), _num(d.get("stiffness_ratio"), "{:.3g}"),
                 _num(d.get("euler_step_bound_s"), "{:.3g}")]
        cells += [_num(_max_stable(table, d["problem"], sc, m), "{:.3g}") for m in EXPLICIT]
        cells.append(_e(d["status"] if d["status"] == "ok" else f"{d['status']}: {d['message']}"))
        rows.append(cells)
    return ("<p>Eigenvalues λ of the exact Jacobian dF/dx at "
            f"{_e(st['params'].iloc[0].get('n_points'))} points of each certified reference. The explicit Euler "
            "bound is the largest step with |1 + hλ| ≤ 1 for every decaying mode at every point; measured max "
            "stable steps (largest swept step whose error stays under the ceiling) may exceed it where the stiff "
            "modes are brief.</p>" + html_table(head, rows, left=(0, 1, -1)))
