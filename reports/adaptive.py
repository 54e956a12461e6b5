"""Report section: one work-precision diagram per problem with the fixed-step methods (a
point per step), the adaptive solvers (rows of kind ``study:adaptive``, a point per
tolerance) and, on an OpenSim model, OpenSim's own integrators (rows of kind
``study:opensim_native``, a point per accuracy) on the same axes, and the cheapest method for
1 deg and 0.1 deg RMS."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from .format import number as _num  # noqa: E402
from .format import table as html_table  # noqa: E402
from .format import text as _e  # noqa: E402

#: The accuracy targets of the cheapest-method table, deg RMS.
TARGETS_DEG = (1.0, 0.1)
#: Model evaluations per kernel-call kind (fixed-step ``kernel_calls_per_step``): right-hand
#: sides, residuals and Jacobians (a Jacobian call evaluates the residual with it).
_EVAL_KEYS = ("rhs", "residual", "jacobians")


def _fixed_points(sims: pd.DataFrame, problem: str) -> pd.DataFrame:
    """(method, form, rms, cpu per simulated s, evaluations per simulated s) of the stable
    fixed-step cases of ``problem`` (the native MuJoCo variant left out: its error is
    against a different model)."""
    sub = sims[(sims["problem"] == problem) & (sims["form"] != "mujoco-native")]
    out = []
    for r in sub.itertuples(index=False):
        d = r._asdict()
        step, rms, per_step = d.get("step_s"), d.get("rms_error_deg"), d.get("cpu_s_per_step")
        if d.get("stable") != 1 or not step or rms is None or not np.isfinite(rms) or rms <= 0:
            continue
        calls = d["params"].get("kernel_calls_per_step") or {}
        n = sum(calls.get(k, 0.0) for k in _EVAL_KEYS)
        evals = n / step if n > 0 else np.nan  # MuJoCo's steps count no model evaluations
        out.append({"method": d["method"], "form": d["form"], "rms": rms, "evals": evals,
                    "cost": per_step / step if per_step and np.isfinite(per_step) else np.nan,
                    "setting": f"h = {step:g} s", "adaptive": False})
    return pd.DataFrame(out)


def _adaptive_points(ad: pd.DataFrame, problem: str) -> pd.DataFrame:
    out = []
    for r in ad[ad["problem"] == problem].itertuples(index=False):
        d = r._asdict()
        rms = d.get("rms_error_deg")
        if d["status"] != "ok" or rms is None or not np.isfinite(rms) or rms <= 0:
            continue
        p = d["params"]
        duration = p.get("duration_s")
        n = [d.get("n_rhs"), d.get("n_jac")]
        evals = sum(v for v in n if v is not None and np.isfinite(v)) / duration if duration else np.nan
        out.append({"method": d["method"], "form": d["form"], "rms": rms, "evals": evals,
                    "cost": d.get("cpu_s_per_sim_s"), "setting": f"rtol = {p.get('rtol'):g}", "adaptive": True})
    return pd.DataFrame(out)


def _opensim_points(nat: pd.DataFrame, problem: str) -> pd.DataFrame:
    """OpenSim's integrators on ``problem`` (rows of ``study:opensim_native``, a point per
    accuracy): their error is the integration error of OpenSim's own model against its tight
    run, as the native MuJoCo variant's is; rotations only (the diagram's axis)."""
    out = []
    sub = nat[(nat["problem"] == problem) & nat["method"].str.startswith("opensim_")
              & (nat["method"] != "opensim_manager")] if len(nat) else nat
    for r in sub.itertuples(index=False):
        d = r._asdict()
        rms, cpu, steps, mean = (d.get(k) for k in ("rms_error_deg", "cpu_s", "n_steps", "mean_step_s"))
        if d["status"] != "ok" or rms is None or not np.isfinite(rms) or rms <= 0 or not (steps and mean and cpu):
            continue
        out.append({"method": d["method"], "form": "opensim", "rms": rms, "evals": np.nan,
                    "cost": cpu / (steps * mean), "setting": f"accuracy = {d['params'].get('accuracy'):g}",
                    "adaptive": True, "opensim": True})
    return pd.DataFrame(out)


def _figure(points: pd.DataFrame, problem: str, ctx) -> str:
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    fig.subplots_adjust(left=0.08, right=0.8, bottom=0.13, top=0.9, wspace=0.25)
    for (method, form, adaptive), g in points.groupby(["method", "form", "adaptive"], sort=False):
        g = g.sort_values("rms")
        opensim = form == "opensim"
        style = dict(ctx.legend.series(method, form if not adaptive or opensim else "explicit"))
        if adaptive:
            style.update(marker="D" if opensim else "*", markersize=6 if opensim else 8, linestyle=":")
        label = (f"{method} (OpenSim's model, its integration error)" if opensim
                 else f"{method} ({'adaptive' if adaptive else form})")
        axes[0].loglog(g["rms"], g["cost"], label=label, **style)
        if g["evals"].notna().any():
            axes[1].loglog(g["rms"], g["evals"], label=label, **style)
    for ax, ylabel in zip(axes, ("CPU s per simulated s", "model evaluations per simulated s")):
        for t in TARGETS_DEG:
            ax.axvline(t, color="0.5", lw=0.8, ls="--")
        ax.set(xlabel="RMS joint-angle error (deg)", ylabel=ylabel)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_title(f"{problem}: work-precision, CPU")
    axes[1].set_title(f"{problem}: work-precision, evaluations")
    # the evaluations' axes hold no series when nothing counts evaluations (OpenSim's integrators alone)
    if axes[1].get_legend_handles_labels()[0]:
        axes[1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    else:
        axes[0].legend(fontsize=7, loc="upper left")
    return ctx.png(fig)


def _cheapest_table(points: pd.DataFrame) -> str:
    rows = []
    for target in TARGETS_DEG:
        ok = points[points["rms"] <= target]
        cells = [f"<td class='l'>{target:g}</td>"]
        for col in ("cost", "evals"):
            c = ok[ok[col].notna()]
            if c.empty:
                cells += ["<td class='l'>— (none reaches it)</td>", "<td>—</td>"]
                continue
            best = c.loc[c[col].idxmin()]
            kind = "OpenSim" if best["form"] == "opensim" else ("adaptive" if best["adaptive"] else best["form"])
            cells += [f"<td class='l'>{_e(best['method'])} ({_e(kind)}, {_e(best['setting'])})</td>",
                      f"<td>{_num(best[col], '{:.3g}')}</td>"]
        rows.append(cells)
    head = ["RMS target (deg)", "cheapest in CPU", "CPU s / simulated s", "cheapest in evaluations",
            "evaluations / simulated s"]
    return html_table(head, rows, left=0)


def _adaptive_table(ad: pd.DataFrame) -> str:
    head = ["method", "rtol", "status", "RMS error (deg)", "CPU s / sim s", "steps", "rejected", "rhs/residual",
            "Jacobians", "LU", "linear solves", "min step (s)", "message"]
    rows = []
    for r in ad.itertuples(index=False):
        d = r._asdict()
        cells = [_e(d["method"]), _num(d["params"].get("rtol"), "{:g}"), _e(d["status"]),
                 _num(d.get("rms_error_deg"), "{:.2e}"), _num(d.get("cpu_s_per_sim_s"), "{:.3g}")]
        cells += [_num(d.get(k), "{:.0f}") for k in ("n_steps", "n_rejected", "n_rhs", "n_jac", "n_factorizations",
                                                   "n_linear_solves")]
        cells += [_num(d.get("min_step_s"), "{:.2e}"), _e(d["message"] if d["status"] != "ok" else "")]
        rows.append(cells)
    return f"<details><summary>every adaptive run</summary>{html_table(head, rows, left=(0, 2, -1))}</details>"


def work_precision_section(ctx) -> str:
    """Fixed-step and adaptive methods on one work-precision diagram per problem; empty
    without adaptive rows."""
    ad, sims, nat = ctx.of_kind("study:adaptive"), ctx.sims, ctx.of_kind("study:opensim_native")
    integrators = nat[nat["method"].str.startswith("opensim_") & (nat["method"] != "opensim_manager")] if len(nat) else nat
    if ad.empty and integrators.empty:
        return ""
    parts = ["<p>Every fixed-step method at every stable step (a point per step) and every adaptive solver "
             "over its tolerance sweep (stars, a point per tolerance; atol = rtol) against the same certified "
             "reference. Left: CPU per simulated second (fixed-step: the median per-step time of the "
             "step loop; adaptive: one solve's process time, the scipy solvers stepping in Python). Right: "
             "model evaluations (right-hand sides or residuals, plus Jacobians) per simulated second, which "
             "do not depend "
             "on how fast an implementation is (MuJoCo's integrators have no such count). Dashed lines: 1 and 0.1 deg. "
             "On an OpenSim model, OpenSim's own integrators (diamonds, a point per accuracy, at their own "
             "steps) join them: their error is the integration error of OpenSim's model against its own tight "
             "run, as the native MuJoCo variant's is, and they count no evaluations.</p>"]
    problems = dict.fromkeys([*(ad["problem"] if len(ad) else []), *(integrators["problem"] if len(integrators) else [])])
    for problem in problems:
        fixed = _fixed_points(sims, problem) if len(sims) else pd.DataFrame()
        adaptive = _adaptive_points(ad, problem) if len(ad) else pd.DataFrame()
        points = pd.concat([fixed, adaptive, _opensim_points(integrators, problem)], ignore_index=True)
        parts.append(f"<h3>{_e(problem)}</h3>")
        if len(points):
            parts.append(f"<img alt='work-precision {_e(problem)}' src='{_figure(points, problem, ctx)}'>")
            parts.append(_cheapest_table(points))
        if len(ad) and (ad["problem"] == problem).any():
            parts.append(_adaptive_table(ad[ad["problem"] == problem]))
    return "".join(parts)
