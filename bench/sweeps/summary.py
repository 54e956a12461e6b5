"""A finished sweep's summary: its max stable step and the steps (and CPU per simulated
second) at which RMS error reaches the targets (the definitions are in :mod:`bench.sweeps`)."""

from __future__ import annotations

import json
import math

from mskbench.formulations.catalog import default_scenario

from ..results.store import ResultRow
from .case import ERROR_CEILING_DEG, TARGET_RMS_DEG, TARGETS, Sweep


def outcome_from_rows(rows) -> dict:
    """A stored case's outcome for its sweep summary (when resuming a run)."""
    get = {r["metric"]: r["value"] for r in rows}
    status = rows[0]["status"] if rows else "failed"
    return {"step": json.loads(rows[0]["params"]).get("step_s") if rows else None, "status": status,
            "stable": bool(get.get("stable")), "rms": get.get("rms_error_deg"),
            "per_step": get.get("cpu_s_per_step")}


def _interp(h, h0, v0, h1, v1):
    """log-log interpolation at h between (h0, v0) and (h1, v1)."""
    if not (v0 and v1 and v0 > 0 and v1 > 0) or h1 == h0:
        return v0
    w = (math.log(h) - math.log(h0)) / (math.log(h1) - math.log(h0))
    return math.exp((1 - w) * math.log(v0) + w * math.log(v1))


def _target_rows(stable_prefix, target, metric, base) -> list[ResultRow]:
    """The step at RMS error ``target`` (deg) and the CPU per simulated second there.

    The error is followed up from the smallest step: the step reaching ``target`` lies
    between the last step below it and the first above it. A larger step that comes back
    below ``target`` (errors cancelling at one step size) does not count: every step up
    to the one reported must be as accurate (the message names such steps)."""
    pts = [(o["step"], o["rms"], o.get("per_step")) for o in stable_prefix
           if o["rms"] is not None and o["rms"] > 0]
    value = cost = None
    first_above = next((k for k, p in enumerate(pts) if p[1] > target), None)
    again = [p[0] for p in pts[first_above + 1:] if p[1] <= target] if first_above is not None else []
    note = (f"; below {target:g} deg again at {', '.join(f'{h:g}' for h in again)} s (error not "
            f"monotonic in the step; not counted)" if again else "")
    if not pts:
        msg = "no stable step with an error"
    elif first_above == 0:
        msg = f"RMS error above {target:g} deg at the smallest stable step ({pts[0][0]:g} s){note}"
    elif first_above is None:
        value, cost = pts[-1][0], pts[-1][2]
        msg = f"RMS error below {target:g} deg at every stable step: at least this step"
    else:
        (h0, e0, c0), (h1, e1, c1) = pts[first_above - 1], pts[first_above]
        if h1 > h0:  # e1 > target >= e0: the slope is positive
            slope = (math.log(e1) - math.log(e0)) / (math.log(h1) - math.log(h0))
            value = math.exp(math.log(h0) + (math.log(target) - math.log(e0)) / slope)
        else:  # the same step swept twice
            value = h0
        cost = _interp(value, h0, c0, h1, c1)
        msg = f"interpolated between {h0:g} s and {h1:g} s{note}"
    rows = [ResultRow(metric=f"step_for_{metric}_s", value=value, unit="s",
                      status="ok" if value is not None else "not_converged", message=msg, **base)]
    if value is not None and cost is not None and math.isfinite(cost):
        # CPU seconds per simulated second at that accuracy (< 1: faster than real time)
        rows.append(ResultRow(metric=f"cpu_per_sim_s_at_{metric}", value=cost / value, unit="s/s",
                              status="ok", message=msg, **base))
    return rows


def sweep_summary(sweep: Sweep, outcomes: list[dict]) -> list[ResultRow]:
    """``max_stable_step_s``, and for each of :data:`TARGETS` the step reaching it and the
    CPU time per simulated second there, of a finished sweep."""
    outcomes = sorted(outcomes, key=lambda o: o["step"])
    params = {"steps_s": [o["step"] for o in outcomes], "scenario": sweep.scenario or default_scenario(sweep.problem),
              "error_ceiling_deg": ERROR_CEILING_DEG,
              "target_rms_deg": TARGET_RMS_DEG}
    if sweep.variant is not None:
        params["variant"] = sweep.variant
    base = dict(case_id=sweep.summary_id, problem=sweep.problem, form=sweep.form,
                method=sweep.method, params=params, kind="summary")
    rows = []
    stable_prefix = []
    # a step that timed out says nothing about stability: judged on the others, saying so
    timed_out = [o["step"] for o in outcomes if o.get("status") == "timeout"]
    judged = [o for o in outcomes if o.get("status") != "timeout"]
    for o in judged:
        if not o["stable"]:
            break
        stable_prefix.append(o)
    note = (f"; {len(timed_out)} step(s) timed out and were not judged "
            f"({', '.join(f'{h:g}' for h in timed_out)} s)" if timed_out else "")
    if stable_prefix:
        h = stable_prefix[-1]["step"]
        more = " (largest swept step)" if len(stable_prefix) == len(judged) else ""
        rows.append(ResultRow(metric="max_stable_step_s", value=h, unit="s", status="ok",
                              message=f"largest stable swept step{more}{note}", **base))
        pst = stable_prefix[-1].get("per_step")
        if pst and math.isfinite(pst):
            rows.append(ResultRow(metric="realtime_factor_at_max_stable", value=h / pst, unit="1",
                                  status="ok", message="", **base))
    else:
        rows.append(ResultRow(metric="max_stable_step_s", value=None,
                              unit="s", status="unstable" if judged else "timeout",
                              message=("no swept step was stable" if judged else "every swept step timed out") + note,
                              **base))
    for target, metric in TARGETS:
        rows += _target_rows(stable_prefix, target, metric, base)
    return rows
