"""Report section: paper 000's gait optimal control (rows of kind ``study:gait_tracking``): every
solve beside the paper's costs, and a Fig. 6 analogue (the ten tracked signals against
Winter's mean and SD) for the best able-bodied and prosthesis solutions."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .format import number as _num  # noqa: E402
from .format import table as html_table  # noqa: E402
from .format import text as _e  # noqa: E402

SIGNALS = ("hip_flexion_r", "knee_angle_r", "ankle_angle_r", "GRF_x_r", "GRF_y_r",
           "hip_flexion_l", "knee_angle_l", "ankle_angle_l", "GRF_x_l", "GRF_y_l")


def _best(t, scenario):
    """The converged solve of ``scenario`` with the lowest objective (None if there is none), at
    the data's duration where there is one (a free duration's cost is a relaxation's)."""
    ok = t[(t["status"] == "ok") & t["params"].map(lambda p: p.get("scenario") == scenario)]
    fixed = ok[ok["params"].map(lambda p: "free_duration_s" not in p)]
    ok = fixed if not fixed.empty else ok
    if "objective" not in ok or ok["objective"].isna().all():
        return None
    return ok.loc[ok["objective"].idxmin()]


def _figure(series, picks, png) -> str:
    fig, axes = plt.subplots(2, 5, figsize=(15, 5.2), layout="constrained", sharex=True)
    colours = {"able_bodied": "k", "prosthesis": "tab:blue"}
    shaded = False
    for scenario, r in picks:
        cid = r["case_id"]
        if (cid, "signals") not in series:
            continue
        t = np.asarray(series[(cid, "time")])
        frac = 100 * t / float(r["params"].get("duration_s", 1.0))
        s, m, sd = (np.asarray(series[(cid, k)]) for k in ("signals", "winter_mean", "winter_sd"))
        for i, ax in enumerate(axes.ravel()):
            scale = np.degrees(1.0) if "GRF" not in SIGNALS[i] else 1.0
            if not shaded:
                ax.fill_between(frac, scale * (m[i] - sd[i]), scale * (m[i] + sd[i]), color="0.85", lw=0)
            ax.plot(frac, scale * s[i], color=colours[scenario], label=scenario.replace("_", "-"))
            ax.set_title(SIGNALS[i].replace("_", " "), fontsize=9)
        shaded = True
    for i, ax in enumerate(axes.ravel()):
        ax.set_ylabel("BW" if "GRF" in SIGNALS[i] else "deg", fontsize=8)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("% of the gait cycle")
    axes[0, 0].legend(fontsize=7)
    return (f"<figure><img alt='gait tracking: signals against Winter' src='{png(fig)}'><figcaption>"
            "Paper 000 Fig. 6 analogue: the tracked angles (deg) and ground reaction forces (body "
            "weights) of the best converged solves, Winter's mean &plusmn; SD shaded.</figcaption></figure>")


REPLAY_COLUMNS = ("replay_local_max_deg", "replay_local_median_deg", "replay_local_max_mm",
                  "replay_local_certified", "replay_open_loop_departure_s", "replay_open_loop_max_deg",
                  "replay_open_loop_certified")


def _consistency_table(t) -> str:
    """The solves' dynamic consistency: their excitations replayed by a certified simulation."""
    if not any(c in t for c in REPLAY_COLUMNS):
        return ""
    rows = []
    for r in t.itertuples(index=False):
        d = r._asdict()
        if all(d.get(c) is None or d.get(c) != d.get(c) for c in REPLAY_COLUMNS):
            continue
        p = d["params"]
        cert = [{1.0: "yes", 0.0: "no"}.get(d.get(c), "—") for c in ("replay_local_certified",
                                                                        "replay_open_loop_certified")]
        rows.append([_e(p.get("scenario")), _e(p.get("scheme")), _e(p.get("form_of_dynamics")),
                     _e(p.get("n_intervals")), _e(p.get("start")), _num(d.get("replay_local_median_deg"), "{:.2f}"),
                     _num(d.get("replay_local_max_deg"), "{:.2f}"), _num(d.get("replay_local_max_mm"), "{:.2f}"),
                     _e(cert[0]), _num(d.get("replay_open_loop_departure_s"), "{:.3f}"),
                     _num(d.get("replay_open_loop_max_deg"), "{:.1f}"), _e(cert[1]),
                     _e("; ".join(d.get(f"replay_{m}_message") or "" for m in ("local", "open_loop")
                                  if d.get(f"replay_{m}_status") not in (None, "ok")))])
    if not rows:
        return ""
    return ("<p>Dynamic consistency: each converged solve's excitations replayed through the model by "
            "a certified simulation (two stiff solvers agreeing). Local: every mesh interval from the "
            "solution's state, the error at its end (the transcription's local error). Open loop: the "
            "whole window from the first state; gait is unstable without feedback, so it departs "
            "(the time the coordinates first differ by 5 deg) whatever the mesh.</p>"
            + html_table(["scenario", "transcription", "form", "N", "start", "local median (deg)",
                          "local max (deg)", "local max (mm)", "certified", "open loop departs (s)",
                          "open loop max (deg)", "certified", "message"], rows, left=(0, 1, 2, 4, -1)))


def _mesh_table(t) -> str:
    """Each coarser mesh's converged solve against the finest's."""
    if t.empty:
        return ""
    rows = []
    for r in t.itertuples(index=False):
        d = r._asdict()
        p = d["params"]
        rows.append([_e(p.get("scenario")), _e(p.get("scheme")), _e(p.get("form_of_dynamics")), _e(p.get("start")),
                     _e(p.get("n_intervals")), _e(p.get("finest_n_intervals")), _num(d.get("objective"), "{:.4f}"),
                     _num(d.get("finest_objective"), "{:.4f}"), _num(100 * d.get("objective_difference"), "{:+.1f}")
                     if d.get("objective_difference") is not None else "—",
                     _num(d.get("trajectory_difference_deg"), "{:.2f}"), _num(d.get("trajectory_rms_deg"), "{:.2f}"),
                     _num(d.get("trajectory_difference_mm"), "{:.1f}")])
    return ("<p>Mesh convergence: each coarser mesh's converged solve against the finest's (same "
            "transcription, form, scenario and start); the coordinates compared at the coarse nodes, the "
            "finest interpolated onto them.</p>"
            + html_table(["scenario", "transcription", "form", "start", "N", "finest N", "objective",
                          "finest objective", "difference (%)", "max coordinate difference (deg)",
                          "RMS (deg)", "max translation difference (mm)"], rows, left=(0, 1, 2, 3)))


def _sensitivity_table(t) -> str:
    """Each solve's dJ*/dv from its multipliers against central differences of re-solves."""
    if t.empty:
        return ""
    rows = []
    for r in t.itertuples(index=False):
        d = r._asdict()
        p = d["params"]
        diff = d.get("dJdv_relative_difference")
        rows.append([_e(p.get("scenario")), _e(p.get("scheme")), _e(p.get("form_of_dynamics")),
                     _e(p.get("n_intervals")), _num(p.get("speed_delta"), "{:g}"), _e(d["status"]),
                     _num(d.get("dJdv_multiplier"), "{:.4f}"), _num(d.get("dJdv_fd"), "{:.4f}"),
                     _num(100 * diff, "{:+.1f}") if diff is not None and diff == diff else "—",
                     _num(d.get("iterations_plus"), "{:.0f}"), _num(d.get("iterations_minus"), "{:.0f}"),
                     _num(d.get("cpu_s"), "{:.0f}"), _e(d["message"] if d["status"] != "ok" else "")])
    return ("<p>Sensitivity of the optimal cost to the walking speed (the costate check of paper 001's "
            "Table 5 on a constraint): dJ*/dv from the multipliers of the periodicity against central "
            "differences of the cost re-solved at v &plusmn; &delta; from the solution.</p>"
            + html_table(["scenario", "transcription", "form", "N", "δ (m/s)", "status",
                          "dJ/dv multipliers", "dJ/dv differences", "difference (%)", "iterations +",
                          "iterations −", "CPU (s)", "message"], rows, left=(0, 1, 2, 5, -1)))


def gait_section(ctx) -> str:
    """Every gait tracking solve beside paper 000's costs; the Fig. 6 analogue."""
    t = ctx.of_kind("study:gait_tracking")
    if t.empty:
        return ""
    measurement = t["params"].map(lambda p: p.get("measurement", "solve"))
    t, meshes, speed = (t[measurement == m] for m in ("solve", "mesh_convergence", "speed_sensitivity"))
    rows = []
    for r in t.itertuples(index=False):
        d = r._asdict()
        p = d["params"]
        paper = (f"{d.get('paper_objective'):.2f} = {d.get('paper_tracking'):.2f} + {d.get('paper_effort'):.2f}"
                 if d.get("paper_objective") is not None and d.get("paper_objective") == d.get("paper_objective")
                 else "—")
        rows.append([_e(p.get("scenario")), _e(p.get("scheme")), _e(p.get("form_of_dynamics")),
                     _e(p.get("n_intervals")), _e(p.get("start")),
                     (_num(d.get("cycle_duration_s"), "{:.3f}") + " (free)") if "free_duration_s" in p
                     else _num(p.get("duration_s"), "{:.4f}"), _e(d["status"]),
                     _num(d.get("iterations"), "{:.0f}"), _num(d.get("cpu_s"), "{:.1f}"),
                     _num(d.get("objective"), "{:.3f}"), _num(d.get("tracking"), "{:.3f}"),
                     _num(d.get("effort"), "{:.3f}"), _e(paper), _num(d.get("mean_abs_z"), "{:.2f}"),
                     _num(d.get("within_half_sd"), "{:.2f}"), _num(d.get("hip_rom_r_deg"), "{:.1f}"),
                     _num(d.get("ankle_rom_r_deg"), "{:.1f}"), _e(d["message"] if d["status"] != "ok" else "")])
    parts = ["<p>gait2d (paper 000's model as gait2dc: 9 DOF, 16 muscles, heel and toe contact with "
             "four states per point) tracking Winter's normal gait at 1.325 m/s over 1.1396 s: the "
             "able-bodied model over a half cycle with left-right symmetry, the prosthesis (right ankle "
             "muscles removed, a 5 kN m/rad ankle spring) over the full cycle. Cost: paper 000 eq. 20 "
             "(tracking in SDs, effort W/16 &Sigma; u<sup>2</sup>, W = 100). The paper ran 1.1 m/s and "
             "1.28 s on gait2d with a different contact model, so its costs are a pattern to compare "
             "with (tracking up and effort down with the prosthesis, the ankle locked, the hip moving "
             "more), not a number to equal. A cycle marked free is a solve whose duration was a "
             "variable at the same speed (the data tracked in phase); the figure shows solves at the "
             "data's duration.</p>",
             html_table(["scenario", "transcription", "form", "N", "start", "cycle (s)", "status", "iterations",
                         "CPU (s)",
                         "objective", "tracking", "effort", "paper", "mean |z|", "within SD/2", "R hip ROM (deg)",
                         "R ankle ROM (deg)", "message"], rows, left=(0, 1, 2, 4, 6, -1))]
    parts.append(_consistency_table(t))
    parts.append(_mesh_table(meshes))
    parts.append(_sensitivity_table(speed))
    picks = [(s, r) for s in ("able_bodied", "prosthesis") if (r := _best(t, s)) is not None]
    if picks and ctx.png is not None:
        parts.append(_figure(ctx.series(), picks, ctx.png))
    return "".join(parts)
