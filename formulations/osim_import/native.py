"""The native OpenSim variant: OpenSim's own forward simulation of an imported model's file on
a scenario of the forms (issue 41, part 5), and the model-form error of the forms against it.

:func:`opensim_forward` runs ``formulations/opensim/forward_worker.py`` (OpenSim's Manager,
its integrator and accuracy as asked) from the scenario's initial state, with the
scenario's excitations as piecewise-linear controls. Each excitation is clamped to the muscle's
``min_control``..``max_control`` as the forms clamp it, with the crossing points added so that
OpenSim's piecewise-linear functions equal the forms' clamped schedule. The coordinates the
import held (a welded base) are locked at their defaults. :func:`model_form_error` compares a
native run with a trajectory of the forms (a certified reference) on the common grid:
rotations in deg, translations in mm, RMS over time and the largest, per coordinate.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np
from scipy.interpolate import CubicSpline

from ..model.problem import COORDINATE_UNITS
from ..opensim.process import run_worker

WORKER = Path(__file__).parent.parent / "opensim" / "forward_worker.py"


@dataclass(frozen=True)
class NativeRun:
    """One OpenSim forward simulation: ``t`` (n_t,), ``q`` (n_t, n_dof) in the problem's
    coordinate order, ``activation`` and ``fiber_length`` (n_t, n_muscles; fibre lengths in
    m, NaN for a rigid tendon's), ``cpu_s``, ``status``, ``message``, and the settings."""

    t: np.ndarray
    q: np.ndarray
    activation: np.ndarray
    fiber_length: np.ndarray
    cpu_s: float
    status: str
    message: str
    integrator: str
    accuracy: float
    length: np.ndarray | None = None
    tendon_force: np.ndarray | None = None


def clamped_schedule(times, values, lo: float, hi: float) -> tuple[list, list]:
    """A piecewise-linear schedule clamped to [lo, hi], with a knot wherever a segment crosses
    a bound (so that linear interpolation of the result is the clamp of the original)."""
    t_out, v_out = [], []
    for k, (t, v) in enumerate(zip(times, values)):
        if k:
            t0, v0 = times[k - 1], values[k - 1]
            for b in (lo, hi):
                if (v0 - b) * (v - b) < 0:
                    t_out.append(t0 + (b - v0) / (v - v0) * (t - t0))
                    v_out.append(b)
        t_out.append(float(t))
        v_out.append(float(min(max(v, lo), hi)))
    return t_out, v_out


def _request(problem, scenario, integrator, accuracy, grid, max_cpu_s, own_steps=False) -> dict:
    x0 = np.asarray(scenario.initial_state, float)
    n = problem.n_dof
    names = list(problem.coordinate_names)
    muscles, slices = {}, problem.muscle_state_slices()
    ex = scenario.excitation
    times = [float(t) for t in ex.times]
    values = {}
    for i, (a, sl) in enumerate(zip(problem.actuators, slices)):
        m = a.muscle
        s = x0[sl]
        muscles[m.name] = {"activation": float(s[0]),
                           "fiber_length": float(s[1] * m.optimal_fiber_length) if len(s) > 1 else None}
        col = [float(v[i]) for v in ex.values]
        # each muscle its own knots: the clamp adds its crossings
        values[m.name] = clamped_schedule(times, col, getattr(m, "min_control", 0.0), getattr(m, "max_control", 1.0))
    return {"model": problem.source, "hold": list(problem.held),
            "coordinates": {c: float(x0[k]) for k, c in enumerate(names)},
            "speeds": {c: float(x0[n + k]) for k, c in enumerate(names)},
            "muscles": muscles, "excitation": values, "grid": [float(t) for t in grid], "integrator": integrator,
            "accuracy": float(accuracy), "max_cpu_s": float(max_cpu_s), "own_steps": bool(own_steps)}


def opensim_forward(problem, scenario, *, integrator: str = "RungeKuttaMerson", accuracy: float = 1e-8,
                    grid_step: float = 1e-3, max_cpu_s: float = 600.0, own_steps: bool = False,
                    python: str | None = None) -> NativeRun:
    """OpenSim's forward simulation of ``problem``'s file on ``scenario`` (module docstring): the
    states every ``grid_step`` s, or (``own_steps``) at the integrator's own steps of one
    integration to the end (an output grid caps the step sizes: RungeKuttaMerson at accuracy
    1e-3 took as long on gait10dof18musc's 1 ms grid as at 1e-8)."""
    grid = np.round(np.arange(0.0, scenario.duration + 0.5 * grid_step, grid_step), 12)
    req = _request(problem, scenario, integrator, accuracy, grid, max_cpu_s, own_steps)
    reply = json.loads(run_worker(WORKER, req, "the OpenSim forward simulation", python=python,
                                  timeout=max_cpu_s * 2 + 120).stdout)
    t = np.asarray(reply["t"], float)
    q = np.column_stack([reply["coordinates"][c] for c in problem.coordinate_names]) if t.size else np.zeros((0, 0))
    names = [a.muscle.name for a in problem.actuators]
    act = np.column_stack([reply["activation"][m] for m in names])
    fib = np.column_stack([reply["fiber_length"][m] if len(a.muscle.state_names) > 1 else
                           [math.nan] * t.size for m, a in zip(names, problem.actuators)])
    on_grid = not own_steps and all(len(reply.get("length", {}).get(m, [])) == t.size for m in names)
    length = np.column_stack([reply["length"][m] for m in names]) if on_grid else None
    force = np.column_stack([reply["tendon_force"][m] for m in names]) if on_grid else None
    return NativeRun(t, q, act, fib, float(reply["cpu_s"]), reply["status"], reply["message"], integrator, accuracy,
                     length, force)


def muscle_profile(problem, native: NativeRun) -> dict:
    """Where the model-form error comes from, per muscle along OpenSim's own trajectory: the
    path surrogate's length against OpenSim's (``path_rms_mm``, ``path_max_mm``), and the
    tendon force of our muscle at OpenSim's state against OpenSim's, with OpenSim's exact path
    length (``muscle_max_N``: the muscle model alone) and with the surrogate's
    (``force_max_N``, ``force_max_share``: of F_max)."""
    if native.length is None:
        raise ValueError("muscle_profile needs a run on the grid (own_steps=False)")
    n, out = problem.n_dof, {}
    q = ca.SX.sym("q", n)
    for i, a in enumerate(problem.actuators):
        m = a.muscle
        L = ca.Function("L", [q], [a.path.length(q)])
        Ls = np.array([float(L(native.q[k])) for k in range(native.t.size)])
        Lo = native.length[:, i]
        x, Lsym = ca.SX.sym("x", len(m.state_names)), ca.SX.sym("L")
        F = ca.Function("F", [x, Lsym], [m.force([x[j] for j in range(x.numel())], Lsym, 0.0)])
        states = [native.activation[:, i]] + ([native.fiber_length[:, i] / m.optimal_fiber_length]
                                               if len(m.state_names) > 1 else [])
        S = np.column_stack(states)
        exact = np.array([float(F(S[k], Lo[k])) for k in range(native.t.size)])
        sur = np.array([float(F(S[k], Ls[k])) for k in range(native.t.size)])
        fo = native.tendon_force[:, i]
        out[m.name] = {"path_rms_mm": 1e3 * float(np.sqrt(np.mean((Ls - Lo) ** 2))),
                       "path_max_mm": 1e3 * float(np.max(np.abs(Ls - Lo))),
                       "muscle_max_N": float(np.max(np.abs(exact - fo))),
                       "force_max_N": float(np.max(np.abs(sur - fo))),
                       "force_max_share": float(np.max(np.abs(sur - fo)) / m.max_isometric_force)}
    return out


def on_times(run: NativeRun, t) -> NativeRun:
    """``run``'s coordinates at times ``t`` (a cubic spline through its states; for comparing a
    run at its own steps with one on a grid)."""
    t = np.asarray(t, float)
    q = CubicSpline(run.t, run.q, axis=0)(t)
    return NativeRun(t, q, np.zeros((t.size, 0)), np.zeros((t.size, 0)), run.cpu_s, run.status, run.message,
                     run.integrator, run.accuracy)


def model_form_error(problem, t, x, native: NativeRun) -> dict:
    """The forms' trajectory (``t``, states ``x`` (n_t, n_x)) against a native run on the
    times both have: per coordinate RMS and largest difference in its unit (deg, mm), and
    the worst of each kind (``rms_deg``, ``max_deg``, ``rms_mm``, ``max_mm``; NaN for a kind
    the model has no coordinate of; ``worst``: the coordinate where the RMS is largest)."""
    n = min(len(t), len(native.t))
    if n == 0:
        return {"rms_deg": math.nan, "max_deg": math.nan, "rms_mm": math.nan, "max_mm": math.nan, "worst": "",
                "per_coordinate": {}}
    d = np.asarray(x, float)[:n, :problem.n_dof] - native.q[:n]
    per, out = {}, {"rms_deg": math.nan, "max_deg": math.nan, "rms_mm": math.nan, "max_mm": math.nan}
    worst, worst_share = "", -1.0
    for k, (name, kind) in enumerate(zip(problem.coordinate_names, problem.coordinate_kinds)):
        unit, scale = COORDINATE_UNITS[kind]
        rms, big = scale * float(np.sqrt(np.mean(d[:, k] ** 2))), scale * float(np.max(np.abs(d[:, k])))
        per[name] = {"rms": rms, "max": big, "unit": unit}
        key = "deg" if unit == "deg" else "mm"
        out[f"rms_{key}"] = float(np.nanmax([out[f"rms_{key}"], rms]))
        out[f"max_{key}"] = float(np.nanmax([out[f"max_{key}"], big]))
        share = rms if key == "deg" else rms / 10.0   # 1 deg against 10 mm, to name one coordinate
        if share > worst_share:
            worst, worst_share = name, share
    return dict(out, worst=worst, per_coordinate=per)
