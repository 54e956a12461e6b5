"""Dynamic consistency of a collocation solution: its controls replayed through the model by a
certified forward simulation (:func:`~.certified.certified_reference`: two stiff
solvers that must agree), against the solution's own states.

Two replays (:func:`replay`):

``local``
    Every mesh interval alone, from the solution's state at its start, under the solution's
    controls on it: the error at the interval's end is the transcription's local error (what
    one interval of the scheme gets wrong), free of the growth an unstable motion adds.
``open_loop``
    The whole window from the solution's first state, each interval from the replay's own
    end of the one before: the error a user sees who plays the optimal controls without
    feedback. Gait is unstable without feedback, so this error grows whatever the mesh; the
    replay stops once the coordinates have left the solution by ``stop_deg`` and reports
    when they first left it by ``departure_deg``.

The controls the replay applies are the scheme's own between mesh points: constant on an
interval for backward Euler (the control at the interval's end) and the midpoint rule (one
control per interval); for the other schemes piecewise linear through the control nodes
within the interval (their interpolating polynomial where it is linear, an approximation of
Hermite-Simpson's and LGR's).

Errors are taken on the coordinates, per kind: rotations in deg, translations in mm.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np
from mskbench.formulations.model.problem import COORDINATE_UNITS
from mskbench.formulations.model.scenario import ExcitationSchedule, Scenario

from .certified import ReferenceSettings, certified_reference

MODES = ("local", "open_loop")
#: The tightest tolerance a disagreeing interval is solved again at.
TIGHTEST_RTOL = 1e-9
#: Schemes whose control is constant on each interval, and which node it is.
CONSTANT_CONTROL = {"backward_euler": "end", "midpoint": "middle"}


@dataclass(frozen=True)
class Replay:
    """One replay of a collocation solution (module docstring).

    Attributes
    ----------
    mode : {"local", "open_loop"}
    t : ndarray (k + 1,), s
        The mesh points replayed to (k <= N intervals: an open loop stopped early has fewer).
    rotation_deg, translation_mm : ndarray (k,)
        Largest error over the rotational (translational) coordinates at the end of each
        interval.
    certified : bool
        Every interval's reference certified (its two solvers agreeing).
    agreement_deg : float
        The largest disagreement of the two solvers over the intervals they both solved
        (rotations, deg).
    departure_s : float
        Open loop: the first mesh time at which the rotation error exceeds
        ``departure_deg``; the window's end where it never does. Local: nan.
    status : {"ok", "failed"}
    message : str
    cpu_s : float
    """

    mode: str
    t: np.ndarray
    rotation_deg: np.ndarray
    translation_mm: np.ndarray
    certified: bool
    agreement_deg: float
    departure_s: float
    status: str
    message: str
    cpu_s: float

    @property
    def max_deg(self) -> float:
        return float(np.max(self.rotation_deg)) if self.rotation_deg.size else math.nan

    @property
    def median_deg(self) -> float:
        return float(np.median(self.rotation_deg)) if self.rotation_deg.size else math.nan

    @property
    def max_mm(self) -> float:
        return float(np.max(self.translation_mm)) if self.translation_mm.size else math.nan


def mesh_indices(result) -> np.ndarray:
    """Indices of the mesh points t0 + k h (k = 0..N) among the state nodes ``result.tx``."""
    t0 = result.tx[0]
    mesh = t0 + result.h * np.arange(result.n_intervals + 1)
    idx = np.searchsorted(result.tx, mesh - 1e-9 * result.h)
    if idx.max() >= result.tx.size or not np.allclose(result.tx[idx], mesh, rtol=0, atol=1e-9 * max(1.0, result.tf)):
        raise ValueError(f"{result.scheme}: the state nodes do not include the mesh points")
    return idx


def interval_schedule(result, k: int) -> ExcitationSchedule:
    """The solution's controls on mesh interval ``k``, in time from the interval's start."""
    t0 = result.tx[0] + k * result.h
    t1 = t0 + result.h
    U = np.clip(result.U, 0.0, 1.0)   # bounds met to IPOPT's tolerance; the schedule wants [0, 1]
    how = CONSTANT_CONTROL.get(result.scheme)
    if how is not None:
        target = t1 if how == "end" else t0 + result.h / 2
        j = int(np.argmin(np.abs(result.tu - target)))
        return ExcitationSchedule((0.0,), (tuple(U[:, j]),))
    inside = np.flatnonzero((result.tu >= t0 - 1e-9 * result.h) & (result.tu <= t1 + 1e-9 * result.h))
    if inside.size == 0:
        raise ValueError(f"{result.scheme}: no control node on interval {k}")
    times = result.tu[inside] - t0
    if times[0] > 0:   # held from the interval's start to its first node
        times = np.concatenate([[0.0], times])
        inside = np.concatenate([[inside[0]], inside])
    times[0] = 0.0
    return ExcitationSchedule(tuple(float(v) for v in times), tuple(tuple(U[:, j]) for j in inside))


def replay(result, explicit, implicit, mode: str = "local", settings=None, departure_deg: float = 5.0,
           stop_deg: float = 30.0) -> Replay:
    """Replay ``result``'s controls through the model (module docstring).

    Parameters
    ----------
    result : CollocationResult
        A solve of a problem whose states are the model's (the same layout).
    explicit, implicit : ExplicitForm, ImplicitForm
        The model's forms: the certified reference's two solvers use one each.
    mode : {"local", "open_loop"}
    settings : reference.ReferenceSettings, optional
        Default: tolerances 1e-7, the solvers to agree within 1e-5 rad (and m). Its grid
        step is the mesh's. An interval whose solvers disagree is solved again at tolerances
        100x tighter (down to :data:`TIGHTEST_RTOL`) before it counts as uncertified.
    departure_deg, stop_deg : float
        Open loop: the error that counts as departed, and the error at which to stop.
    """
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    if result.X.shape[0] != explicit.n_states:
        raise ValueError(f"the solution has {result.X.shape[0]} states, the model {explicit.n_states}")
    settings = replace(settings or ReferenceSettings(rtol=1e-7, atol=1e-7, tolerance_rad=1e-5, tolerance_rel=0.0),
                       grid_step=float(result.h))
    nodes = mesh_indices(result)
    problem = getattr(explicit, "problem", None)
    idx = list(explicit.angle_indices)
    kinds = tuple(getattr(problem, "coordinate_kinds", None) or ("rotation",) * len(idx))
    rot = [i for i, kd in zip(idx, kinds) if kd == "rotation"]
    tra = [i for i, kd in zip(idx, kinds) if kd == "translation"]
    deg, mm = COORDINATE_UNITS["rotation"][1], COORDINATE_UNITS["translation"][1]
    errs_r, errs_t, agree, uncertified, tightened = [], [], 0.0, [], 0
    status, message, departure = "ok", "", math.nan
    x = result.X[:, nodes[0]].copy()
    cpu0 = time.process_time()
    for k in range(result.n_intervals):
        if mode == "local":
            x = result.X[:, nodes[k]].copy()
        sc = Scenario(f"{result.problem}_interval{k}", f"{mode} replay, interval {k}", float(result.h),
                      tuple(float(v) for v in x), interval_schedule(result, k))
        try:
            ref = certified_reference(sc, explicit=explicit, implicit=implicit, settings=settings)
        except Exception as exc:  # a solver raising on this interval is the replay's result
            status, message = "failed", f"interval {k}: {type(exc).__name__}: {exc}"
            break
        if ref.success and not ref.certified and settings.rtol > TIGHTEST_RTOL:
            # two solvers that disagree at 1e-7 are asked again 100x tighter before the interval
            # is called uncertified: on gait2d's contact, one took another path through a
            # stiff touch-down (radau and CVODES 1.92 deg apart at 1e-7, 1.4e-8 deg at 1e-9)
            tight = replace(settings, rtol=max(TIGHTEST_RTOL, settings.rtol / 100),
                            atol=max(TIGHTEST_RTOL, settings.atol / 100))
            try:
                again = certified_reference(sc, explicit=explicit, implicit=implicit, settings=tight)
            except Exception:  # noqa: BLE001 - the first, uncertified answer stands
                again = None
            if again is not None and again.success and again.certified and np.all(np.isfinite(again.x[-1])):
                ref = again
                tightened += 1
        if not ref.success or not np.all(np.isfinite(ref.x[-1])):
            status, message = "failed", f"interval {k}: {ref.message}"
            break
        if not ref.certified:
            uncertified.append(f"interval {k}: {ref.message}")
        if math.isfinite(ref.agreement_rad):
            agree = max(agree, ref.agreement_rad)
        x = ref.x[-1]
        target = result.X[:, nodes[k + 1]]
        errs_r.append(deg * float(np.max(np.abs(x[rot] - target[rot]))) if rot else 0.0)
        errs_t.append(mm * float(np.max(np.abs(x[tra] - target[tra]))) if tra else 0.0)
        if mode == "open_loop":
            if math.isnan(departure) and errs_r[-1] > departure_deg:
                departure = float(result.h * (k + 1))
            if errs_r[-1] > stop_deg:
                message = f"stopped after interval {k}: the replay left the solution by {errs_r[-1]:.1f} deg"
                break
    if mode == "open_loop" and math.isnan(departure) and status == "ok" and len(errs_r) == result.n_intervals:
        departure = float(result.h * result.n_intervals)
    n = len(errs_r)
    if status == "ok" and not message:
        message = (f"uncertified on {len(uncertified)} of {n} intervals (first, {uncertified[0]})" if uncertified
                   else f"certified: the solvers agree to {deg * agree:.2g} deg")
        if tightened:
            message += f" ({tightened} interval(s) certified at 100x tighter tolerances)"
    certified = not uncertified
    return Replay(mode=mode, t=result.tx[nodes[:n + 1]], rotation_deg=np.array(errs_r),
                  translation_mm=np.array(errs_t), certified=bool(certified and status == "ok"),
                  agreement_deg=deg * agree, departure_s=departure, status=status, message=message,
                  cpu_s=time.process_time() - cpu0)
