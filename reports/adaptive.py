"""Report section: one work-precision diagram per problem with the fixed-step methods (a
point per step) and the adaptive solvers (rows of kind ``study:adaptive``, a point per
tolerance) on the same axes, and the cheapest method for 1 deg and 0.1 deg RMS."""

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


def _figure(points: pd.DataFrame, problem: str, ctx) -> str:
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    fig.subplots_adjust(left=0.08, right=0.8, bottom=0.13, top=0.9, wspace=0.25)
    for (method, form, adaptive), g in points.groupby(["method", "form", "adaptive"], sort=False):
        g = g.sort_values("rms")
        style = dict(ctx.legend.series(method, form if not adaptive else "explicit"))
        if adaptive:
            style.update(marker="*", markersize=8, linestyle=":")
        label = f"{method} ({'adaptive' if adaptive else form})"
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
    axes[1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))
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
            kind = "adaptive" if best["adaptive"] else best["form"]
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
    ad, sims = ctx.of_kind("study:adaptive"), ctx.sims
    if ad.empty:
        return ""
    parts = ["<p>Every fixed-step method at every stable step (a point per step) and every adaptive solver "
             "over its tolerance sweep (stars, a point per tolerance; atol = rtol) against the same certified "
             "reference. Left: CPU per simulated second (fixed-step: the median per-step time of the "
             "step loop; adaptive: one solve's process time, the scipy solvers stepping in Python). Right: "
             "model evaluations (right-hand sides or residuals, plus Jacobians) per simulated second, which "
             "do not depend "
             "on how fast an implementation is (MuJoCo's integrators have no such count). Dashed lines: 1 and 0.1 deg.</p>"]
    for problem in dict.fromkeys(ad["problem"]):
        fixed = _fixed_points(sims, problem) if len(sims) else pd.DataFrame()
        points = pd.concat([fixed, _adaptive_points(ad, problem)], ignore_index=True)
        parts.append(f"<h3>{_e(problem)}</h3>")
        if len(points):
            parts.append(f"<img alt='work-precision {_e(problem)}' src='{_figure(points, problem, ctx)}'>")
            parts.append(_cheapest_table(points))
        parts.append(_adaptive_table(ad[ad["problem"] == problem]))
    return "".join(parts)
