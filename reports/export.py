"""Paper exports: a run's tables as CSV, LaTeX (booktabs) or JSON, its figures as PDF and
SVG, and ``versions.txt`` (machine, package versions, commit) — what a methods section needs.

Tables (each written only when the run has rows for it):

- ``step_size_stability`` — every fixed-step case: error, stability, cost;
- ``max_stable_step`` — per (problem, form, method): max stable step, step for 0.1 deg, real-time factor;
- ``collocation`` — the Tables 1-4 analogues: per (problem, formulation, start, bound,
  transcription, mesh) convergence, objective, iterations, CPU, reserves, mesh accuracy, robustness;
- ``table5`` — costate vs finite-difference sensitivity per muscle;
- ``kick_nlp`` — the time-optimal kick: t_f, NLP size, iterations, CPU.
"""

from __future__ import annotations

import os
import re

import pandas as pd

from .context import case_table
from .format import latex_number, latex_text
from .html import render_report
from .redundancy import redundancy_table

FORMATS = ("csv", "latex", "json")

#: Column -> (header, unit) for the LaTeX headers.
UNITS = {"step_s": ("step", "s"), "rms_error_deg": ("RMS error", "deg"),
         "max_abs_error_deg": ("max error", "deg"), "cpu_s_per_step": ("CPU per step", "s"),
         "rms_translation_error_mm": ("RMS error (slides)", "mm"),
         "max_translation_error_mm": ("max error (slides)", "mm"),
         "realtime_factor": ("real-time factor", "1"), "max_stable_step_s": ("max stable step", "s"),
         "step_for_0p1deg_s": ("step for 0.1 deg", "s"), "step_for_1deg_s": ("step for 1 deg", "s"),
         "cpu_per_sim_s_at_1deg": ("CPU per simulated s at 1 deg", "s/s"),
         "cpu_per_sim_s_at_0p1deg": ("CPU per simulated s at 0.1 deg", "s/s"),
         "realtime_factor_at_max_stable": ("real-time factor at max stable", "1"),
         "objective": ("objective", "1"), "cpu_s": ("CPU", "s"), "max_reserve_Nm": ("max reserve", "N m"),
         "mesh_accuracy": ("mesh accuracy", "1"), "robustness": ("robustness", "1"),
         "costate": ("costate", "1"), "fd_sensitivity": ("dJ/da", "1"), "tf_s": ("t_f", "s"),
         "costate_fd_rel_diff": ("rel. diff", "1"), "n_free_variables": ("variables", "1"),
         "n_constraints": ("constraints", "1"), "nnz_jacobian": ("Jacobian nnz", "1")}


def run_tables(store, run_id: str) -> dict[str, pd.DataFrame]:
    """The run's tables by name (see the module docstring); only those it has rows for."""
    t = case_table(store.results(run_id))
    out = {}
    if not len(t):
        return out
    sims = t[t["step_s"].notna() & (t["kind"] == "case")]
    if len(sims):
        table = sims[[c for c in ("problem", "scenario", "form", "method", "step_s", "status", "stable",
                                  "rms_error_deg", "max_abs_error_deg", "rms_translation_error_mm",
                                  "max_translation_error_mm", "cpu_s_per_step", "realtime_factor") if c in sims]]
        # rotations in deg, translations (slide joints) in mm: a column a run has no value of
        # (a model without slides, or without hinges) is left out rather than shown empty
        errors = [c for c in table if c.endswith(("_deg", "_mm"))]
        out["step_size_stability"] = table.drop(columns=[c for c in errors if table[c].isna().all()])
    summ = t[(t["kind"] == "summary") & ("max_stable_step_s" in t)]
    if len(summ) and "max_stable_step_s" in summ:
        summ = summ[summ["max_stable_step_s"].notna() | summ["status"].eq("unstable")]
        out["max_stable_step"] = summ[[c for c in ("problem", "form", "method", "max_stable_step_s",
                                                   "step_for_0p1deg_s", "step_for_1deg_s",
                                                   "cpu_per_sim_s_at_1deg", "cpu_per_sim_s_at_0p1deg",
                                                   "realtime_factor_at_max_stable")
                                       if c in summ]]
    red = redundancy_table(t)
    if len(red):
        solves = red[red["role"] == "solve"].copy()
        summaries = red[red["role"] == "summary"]
        key = ["problem", "formulation", "activation_lower", "tendon_force_lower", "scheme", "start"]
        for m in ("mesh_accuracy", "robustness"):
            if m in summaries:
                solves = solves.merge(summaries[key + [m]].rename(columns={m: m + "_s"}), on=key, how="left")
                solves[m] = solves[m + "_s"]
        cols = key + ["n_intervals", "status", "converged", "objective", "iterations", "cpu_s",
                      "max_reserve_Nm", "mesh_accuracy", "robustness"]
        out["collocation"] = solves[[c for c in cols if c in solves]]
    t5 = t[(t["kind"] == "study:post_optimality") & t["params"].map(lambda p: "muscle" in p)]
    if len(t5):
        t5 = t5.assign(muscle=[p["muscle"] for p in t5["params"]],
                       formulation=[p["formulation"] for p in t5["params"]])
        out["table5"] = t5[[c for c in ("problem", "formulation", "muscle", "costate", "fd_sensitivity",
                                        "costate_fd_rel_diff", "discrete_sensitivity") if c in t5]]
    kick = t[t["problem"] == "kick_time_optimal"]
    if len(kick):
        kick = kick.assign(dynamics=[p.get("form_of_dynamics") for p in kick["params"]],
                           transcription=[p.get("scheme") for p in kick["params"]],
                           grid_points=[p.get("grid_points") for p in kick["params"]])
        out["kick_nlp"] = kick[[c for c in ("dynamics", "transcription", "grid_points", "status", "tf_s",
                                            "n_free_variables", "n_constraints", "nnz_jacobian", "iterations",
                                            "cpu_s") if c in kick]]
    return {k: v.reset_index(drop=True) for k, v in out.items()}


def to_latex(df: pd.DataFrame, caption: str) -> str:
    """A booktabs ``tabular`` with units in the headers and 4 significant digits."""
    cols = list(df.columns)
    align = "".join("r" if pd.api.types.is_numeric_dtype(df[c]) else "l" for c in cols)
    heads = []
    for c in cols:
        name, unit = UNITS.get(c, (c.replace("_", " "), None))
        heads.append(latex_text(name) + (f" ({latex_text(unit)})" if unit and unit != "1" else ""))
    lines = [f"% {caption}", f"\\begin{{tabular}}{{{align}}}", "\\toprule", " & ".join(heads) + " \\\\",
             "\\midrule"]
    for row in df.itertuples(index=False):
        lines.append(" & ".join(latex_number(v) for v in row) + " \\\\")
    lines += ["\\bottomrule", "\\end{tabular}", ""]
    return "\n".join(lines)


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "_", text).strip("_").lower()[:60] or "figure"


def export_run(store, run_id: str, dest, fmt: str, legend=()) -> list[str]:
    """Write the run's tables in ``fmt``, its figures (PDF, SVG) and versions.txt under ``dest``
    (``legend``: series names in colour order, as for the report). Everything is read from
    the store first: a store that cannot be read creates nothing. ``dest`` may be a callable
    that makes the directory and returns its path (called only once all is read)."""
    if fmt not in FORMATS:
        raise ValueError(f"--format {fmt!r} is not supported; valid formats: {', '.join(FORMATS)}")
    tables = run_tables(store, run_id)
    info = store.run_info(run_id)
    sink = []  # every figure the report draws, collected and saved as vector files

    def collect(fig) -> str:
        sink.append(fig)
        return ""

    render_report(store, run_id, png=collect, legend=legend)
    dest = dest() if callable(dest) else dest
    os.makedirs(dest, exist_ok=True)
    written = []
    for name, df in tables.items():
        path = os.path.join(dest, f"{name}.{ {'csv': 'csv', 'latex': 'tex', 'json': 'json'}[fmt] }")
        if fmt == "csv":
            df.to_csv(path, index=False)
        elif fmt == "json":
            df.to_json(path, orient="records", indent=1)
        else:
            with open(path, "w") as fh:
                fh.write(to_latex(df, f"{name} of run {run_id}"))
        written.append(path)
    for i, fig in enumerate(sink, 1):
        titles = [a.get_title() for a in fig.axes if a.get_title()]
        sup = fig._suptitle.get_text() if getattr(fig, "_suptitle", None) else ""
        stem = f"figure{i:02d}_{_slug(sup or (titles[0] if titles else 'figure'))}"
        for ext in ("pdf", "svg"):
            path = os.path.join(dest, f"{stem}.{ext}")
            fig.savefig(path, format=ext)
            written.append(path)
    path = os.path.join(dest, "versions.txt")
    with open(path, "w") as fh:
        fh.write(f"run {run_id}\nsuite {info['suite']}\nstarted {info['started_at']}\n"
                 f"finished {info['finished_at']}\ngit commit {info['git_commit']}\n")
        for k, v in info["machine"].items():
            fh.write(f"machine.{k} {v}\n")
        for k, v in info["versions"].items():
            fh.write(f"version.{k} {v}\n")
    written.append(path)
    return written
