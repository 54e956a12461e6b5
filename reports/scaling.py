"""The report's scaling section: cost and stability against model size (rows of kind ``study:scaling``)."""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from .format import table as html_table  # noqa: E402
from .format import text as esc  # noqa: E402
from .format import value as fmt  # noqa: E402

#: Rate of growth the implicit methods aim at (cost per step ~ states^1.3).
TARGET_SLOPE = 1.3
#: MuJoCo's mj_step parts as the scaling study records them (mj_s_<part>), in step order.
MJ_PARTS = ("position", "velocity", "actuation", "acceleration", "constraint", "advance")
#: Linear solvers the scaling study times (bench.studies.scaling.SOLVERS).
SOLVER_NAMES = ("dense", "sparse", "schur")


def loglog_slope(n, cost) -> float:
    """Least-squares slope of log(cost) against log(n); nan with fewer than two sizes."""
    n, cost = np.asarray(n, float), np.asarray(cost, float)
    ok = np.isfinite(n) & np.isfinite(cost) & (n > 0) & (cost > 0)
    if len(np.unique(n[ok])) < 2:
        return math.nan
    return float(np.polyfit(np.log(n[ok]), np.log(cost[ok]), 1)[0])


def crossover(sizes: pd.DataFrame) -> tuple[float | None, str]:
    """Where sparse QR and dense LU (factor + solve) cost the same, interpolated log-log.

    ``sizes``: n_states, dense_s, sparse_s per problem. Returns (states or None, text).
    """
    d = sizes.dropna(subset=["dense_s", "sparse_s"]).sort_values("n_states")
    if not len(d):
        return None, "not measured"
    r = np.log(d["sparse_s"].to_numpy(float) / d["dense_s"].to_numpy(float))
    n = d["n_states"].to_numpy(float)
    for k in range(len(r) - 1):
        if np.sign(r[k]) != np.sign(r[k + 1]) and r[k] != 0:
            w = r[k] / (r[k] - r[k + 1])
            x = float(np.exp((1 - w) * np.log(n[k]) + w * np.log(n[k + 1])))
            first, then = ("sparse QR", "dense LU") if r[k] < 0 else ("dense LU", "sparse QR")
            return x, (f"{first} is faster below about {x:.0f} states, {then} above "
                       f"(between the measured {n[k]:.0f} and {n[k + 1]:.0f})")
    winner = "sparse QR" if r[0] < 0 else "dense LU"
    return None, (f"{winner} is faster at every measured size ({n.min():.0f} to {n.max():.0f} "
                  f"states): no crossover in range")


def _sizes(table: pd.DataFrame) -> pd.DataFrame:
    sc = table[(table["kind"] == "study:scaling") & (table["status"] == "ok")].copy()
    if not len(sc):
        return sc
    for s in SOLVER_NAMES:
        if f"kernel_s_factor_{s}" in sc:  # stores older than the schur solver lack its columns
            sc[f"{s}_s"] = sc[f"kernel_s_factor_{s}"].astype(float) + sc[f"kernel_s_solve_{s}"].astype(float)
        else:
            sc[f"{s}_s"] = math.nan
    return sc.sort_values("n_states")


def method_scaling(sims: pd.DataFrame, summaries: pd.DataFrame, sizes: pd.DataFrame) -> pd.DataFrame:
    """Per (form, method, problem): states, median CPU per step, max stable step, CPU per
    simulated second at 1 and 0.1 deg."""
    n_of = dict(zip(sizes["problem"], sizes["n_states"].astype(float)))
    rows = []
    sims = sims[sims["problem"].isin(n_of)]
    for (form, method, problem), g in sims.groupby(["form", "method", "problem"], sort=False):
        ok = g[(g["status"] == "ok") & g["cpu_s_per_step"].notna()]
        s = summaries[(summaries["problem"] == problem) & (summaries["form"] == form)
                      & (summaries["method"] == method)]
        s = s.iloc[0].to_dict() if len(s) else {}
        rows.append({"form": form, "method": method, "problem": problem, "n_states": n_of[problem],
                     "cpu_s_per_step": float(ok["cpu_s_per_step"].astype(float).median()) if len(ok) else math.nan,
                     "max_stable_step_s": s.get("max_stable_step_s", math.nan),
                     "cpu_per_sim_s_at_1deg": s.get("cpu_per_sim_s_at_1deg", math.nan),
                     "cpu_per_sim_s_at_0p1deg": s.get("cpu_per_sim_s_at_0p1deg", math.nan)})
    return pd.DataFrame(rows)


def _figure(ms: pd.DataFrame, sizes: pd.DataFrame, ctx) -> str:
    fig, ax = plt.subplots(2, 2, figsize=(12, 8.5), layout="constrained")
    for (form, method), g in (ms.groupby(["form", "method"], sort=False) if len(ms) else ()):
        g = g.sort_values("n_states")
        label = f"{method} ({form})"
        style = ctx.legend.series(method, form)  # the reports' one encoding (reports/style.py)
        ax[0, 0].loglog(g["n_states"], g["cpu_s_per_step"] * 1e6, label=label, **style)
        ax[0, 1].loglog(g["n_states"], g["max_stable_step_s"].astype(float), label=label, **style)
        ax[1, 1].loglog(g["n_states"], g["cpu_per_sim_s_at_1deg"].astype(float), label=label, **style)
    n = sizes["n_states"].astype(float)
    for col, label in (("kernel_s_rhs", "explicit rhs"), ("kernel_s_residual", "residual"),
                       ("kernel_s_jacobians", "residual Jacobians"), ("dense_s", "dense LU factor+solve"),
                       ("sparse_s", "sparse QR factor+solve"), ("schur_s", "block elimination factor+solve")):
        if col in sizes:
            ax[1, 0].loglog(n, sizes[col].astype(float) * 1e6, "s-", label=label)
    if len(n):
        ref = np.array([n.min(), n.max()])
        base = float(ms["cpu_s_per_step"].min() * 1e6) if len(ms) and ms["cpu_s_per_step"].notna().any() else 1.0
        ax[0, 0].loglog(ref, base * (ref / ref[0]) ** TARGET_SLOPE, "k:", lw=1, label=f"states^{TARGET_SLOPE}")
    ax[1, 1].axhline(1.0, color="0.6", lw=0.8)
    ax[1, 1].axhline(0.1, color="0.6", lw=0.8, ls="--")
    ax[0, 0].set(xlabel="states", ylabel="CPU us per step", title="cost per step (median over stable steps)")
    ax[0, 1].set(xlabel="states", ylabel="s", title="max stable step")
    ax[1, 0].set(xlabel="states", ylabel="us per call", title="kernels, each alone")
    ax[1, 1].set(xlabel="states", ylabel="CPU s per simulated s",
                 title="at 1 deg RMS (solid: real time, dashed: 10x faster)")
    for a in ax.flat:
        a.grid(True, which="both", alpha=0.3)
    ax[0, 0].legend(fontsize=6, ncol=2)
    ax[1, 0].legend(fontsize=7)
    return ctx.png(fig)


def _us(d: dict, key: str) -> str:
    v = d.get(key)
    return fmt(1e6 * float(v)) if v is not None and v == v else "–"


def cost_table(sizes: pd.DataFrame, ms: pd.DataFrame) -> str:
    """Per model: a Rosenbrock-1 step's kernels (residual Jacobians, structured and by AD of
    the whole residual where measured; factor and solve by block elimination), the step the
    sweeps measured and the harness share (the rest), beside MuJoCo's mj_step and its parts
    by MuJoCo's own timers, all from one run; and the Jacobian kernel's rate and bound."""
    if "mj_s_step" not in sizes and "flops_jacobians" not in sizes:
        return ""
    measured = {}
    if len(ms):
        ros = ms[(ms["method"] == "rosenbrock1") & (ms["form"] == "implicit")]
        measured = dict(zip(ros["problem"], ros["cpu_s_per_step"]))
    rows = []
    for r in sizes.itertuples(index=False):
        d = r._asdict()
        kernels = sum(float(d.get(k, math.nan)) for k in ("kernel_s_jacobians", "schur_s"))
        step = measured.get(d["problem"], math.nan)
        harness = step - kernels if step == step else math.nan
        mj = d.get("mj_s_untimed", math.nan)
        ratio = kernels / float(mj) if mj == mj and mj else math.nan
        bound = d.get("gflops_jacobians_message")
        bound = bound if isinstance(bound, str) else ""  # NaN for a case without it
        rows.append([f"<td class='l'>{esc(d['problem'])}</td>", f"<td>{fmt(d.get('n_states'))}</td>",
                     f"<td>{_us(d, 'kernel_s_jacobians')}</td>", f"<td>{_us(d, 'kernel_s_jacobians_code')}</td>",
                     f"<td>{_us(d, 'kernel_s_jacobians_ad')}</td>",
                     f"<td>{_us(d, 'kernel_s_residual')}</td>", f"<td>{_us(d, 'schur_s')}</td>",
                     f"<td>{fmt(1e6 * kernels)}</td>", f"<td>{fmt(1e6 * step)}</td>", f"<td>{fmt(1e6 * harness)}</td>",
                     f"<td>{_us(d, 'mj_s_untimed')}</td>",
                     f"<td class='l'>{esc(' / '.join(_us(d, f'mj_s_{k}') for k in MJ_PARTS))}</td>",
                     f"<td class='{'ok' if ratio <= 1 else 'failed'}'>{fmt(ratio)}</td>",
                     f"<td class='l'>{esc(bound)}</td>"])
    peak = sizes.iloc[0].to_dict()
    return ("<h3>Step cost beside MuJoCo's own step</h3><p>One Rosenbrock-1 step calls the "
            "residual-and-Jacobians kernel once and factors and solves the iteration matrix once "
            "(block elimination); <em>sweep step</em> is the median CPU per step its sweep measured, "
            "<em>harness</em> the rest of it. MuJoCo's native step is timed alone (no timers set) and "
            "split by its own timers (<code>mjcb_time</code> on the monotonic clock: "
            f"{' / '.join(MJ_PARTS)}; acceleration is mj_fwdAcceleration, forward less its timed parts). "
            "<em>Paths as code</em>: the same kernel with the polynomial paths written as straight-line "
            "code instead of tables (<code>formulations/kernels/path_tables.py</code>); <em>AD</em>: from "
            "CasADi's AD of the whole residual; both compiled and timed in the same run (nightly). "
            "This machine measured "
            f"{fmt(peak.get('peak_scalar_gflops'))} GFLOP/s scalar without FMA (the most straight-line "
            f"scalar code can reach), {fmt(peak.get('peak_vector_gflops'))} vectorised, "
            f"{fmt(peak.get('memory_read_gbs'))} GB/s from memory (<code>bench/methods/roofline.py</code>).</p>"
            + html_table(["problem", "states", "Jacobians (us)", "Jacobians, paths as code (us)",
                          "Jacobians, AD (us)", "residual (us)",
                          "factor+solve (us)", "kernels per step (us)", "sweep step (us)", "harness (us)",
                          "MuJoCo mj_step (us)", f"its parts (us): {' / '.join(MJ_PARTS)}",
                          "kernels / mj_step", "Jacobian kernel: bound, rate, code"], rows, left=1))


def scaling_section(ctx) -> str:
    """HTML of the scaling section ('' when the run has no scaling study)."""
    table, sims = ctx.table, ctx.sims
    if not len(table) or not (table["kind"] == "study:scaling").any():
        return ""
    parts = []
    skipped = table[(table["kind"] == "study:scaling") & (table["status"] != "ok")]
    sizes = _sizes(table)
    if len(skipped):
        parts.append("<p>Not measured: " + "; ".join(f"{esc(r.problem)} ({esc(r.status)}: "
                                                      f"{esc(str(r.message).splitlines()[0])})"
                                                      for r in skipped.itertuples()) + ".</p>")
    if not len(sizes):
        return "".join(parts)
    x, text = crossover(sizes)
    parts.append("<p>Structure and kernel costs of each model, every kernel timed alone on the "
                 "compiled backend at the scenario's initial state. <em>G</em> is the Newton "
                 "iteration matrix c df/dx + df/dxdot of the implicit methods; <em>QR fill</em> "
                 "the non-zeros of its sparse QR factors; <em>block elimination</em> the "
                 "<code>schur</code> solver (muscle states and coordinates eliminated, a dense LU "
                 "in the velocities: <code>bench/methods/schur.py</code>). <strong>Dense vs sparse "
                 f"linear solver: {esc(text)}.</strong> The fastest of the three is what "
                 "<code>auto</code> measures and uses.</p>")
    rows = []
    for r in sizes.itertuples(index=False):
        d = r._asdict()
        costs = {k: float(d[f"{k}_s"]) for k in SOLVER_NAMES if d.get(f"{k}_s") == d.get(f"{k}_s")}
        faster = min(costs, key=costs.get) if costs else ""
        rows.append([f"<td class='l'>{esc(d['problem'])}</td>"]
                    + [f"<td>{fmt(d.get(k))}</td>" for k in ("n_states", "n_dof", "n_muscles", "nnz_dfdx",
                                                             "nnz_dfdxdot", "nnz_iteration_matrix",
                                                             "nnz_qr_factors")]
                    + [f"<td>{fmt(1e6 * float(d[k]))}</td>" for k in ("kernel_s_rhs", "kernel_s_residual",
                                                                       "kernel_s_jacobians", "dense_s",
                                                                       "sparse_s", "schur_s")]
                    + [f"<td class='l'>{faster}</td>"])
    parts.append(html_table(["problem", "states", "dof", "muscles", "nnz df/dx", "nnz df/dxdot",
                             "nnz G", "QR fill", "rhs (us)", "residual (us)", "Jacobians (us)",
                             "dense LU f+s (us)", "sparse QR f+s (us)", "block elim. f+s (us)", "fastest"],
                            rows, left=3))
    summaries = table[table["kind"] == "summary"]
    ms = method_scaling(sims, summaries, sizes)
    if len(ms):
        rows = []
        for (form, method), g in ms.groupby(["form", "method"], sort=False):
            g = g.sort_values("n_states")
            slope = loglog_slope(g["n_states"], g["cpu_s_per_step"])
            cells = " ".join(f"{p}: {fmt(1e6 * c)}" for p, c in zip(g["problem"], g["cpu_s_per_step"]))
            rt = " ".join(f"{p}: {fmt(v)}" for p, v in zip(g["problem"], g["cpu_per_sim_s_at_1deg"]))
            hs = " ".join(f"{p}: {fmt(v)}" for p, v in zip(g["problem"], g["max_stable_step_s"]))
            mark = ""
            if form == "implicit" and slope == slope:
                mark = " ok" if slope <= TARGET_SLOPE else " failed"
            rows.append([f"<td class='l'>{esc(form)}</td>", f"<td class='l'>{esc(method)}</td>",
                         f"<td class='{mark.strip()}'>{fmt(slope)}</td>", f"<td class='l'>{esc(cells)}</td>",
                         f"<td class='l'>{esc(hs)}</td>", f"<td class='l'>{esc(rt)}</td>"])
        parts.append("<p>Per method: the log-log slope of CPU per step against states (least "
                     f"squares over the sizes; aim for the implicit methods: at most {TARGET_SLOPE}), "
                     "the max stable step, and CPU seconds per simulated second at 1 deg RMS error "
                     "(below 0.1: ten times faster than real time; for MuJoCo's native model its "
                     "integration error against its own converged solution).</p>"
                     + html_table(["form", "method", "slope", "CPU us/step", "max stable step (s)",
                                   "CPU s per simulated s at 1 deg"], rows, left=3))
    parts.append(cost_table(sizes, ms))
    parts.append(f"<figure><img alt='scaling with model size' src='{_figure(ms, sizes, ctx)}'>"
                 "<figcaption>Cost per step, max stable step, kernel costs and CPU per simulated "
                 "second at 1 deg against the number of states.</figcaption></figure>")
    return "".join(parts)
