"""Paper 000's gait optimal control (section 4.3, eq. 18-20, Fig. 6): gait2d tracking Winter's
normal gait, able-bodied and with a below-knee prosthesis.

The problem (:func:`tracking_problem`):

- the model :mod:`formulations.problems.gait2d` in its implicit form (the paper's) or its
  explicit form (for the comparison the paper expects the implicit form to win);
- a half gait cycle with left-right symmetry as the periodicity, x(T/2) = S x(0) + v T/2 x_hat
  (S swaps the sides; x_hat moves the trunk and the contact points forward), for the
  able-bodied model; a full cycle with x(T) = x(0) + v T x_hat (eq. 19) for the prosthesis,
  whose sides differ. Winter's speed 1.325 m/s and duration 1.1396 s by default (the paper
  ran 1.1 m/s and 1.28 s); with ``free_duration=(lower, upper)`` (s, the whole cycle's) the
  duration is a variable of the NLP at that speed: the data are tracked in phase (percent
  of the cycle, as Winter's are sampled), the translation is v times the window, and the
  cost stays a mean over the window;
- the cost of eq. 20, (1/T) int [ (1/10) sum_i ((s_i - m_i) / sigma_i)^2 + (W/16) sum_j u_j^2 ] dt
  with W = 100: the ten signals are the hip, knee and ankle angles and the horizontal and
  vertical ground reaction forces of each leg (the GRFs the sums of the contact points'
  force states, in body weights, as Winter's), sigma_i Winter's standard deviation at each
  instant with floors of 2 deg and 2 % of body weight (csu-hmc/optim2d, the 2011 code). The
  effort term is the paper's: squared excitations, their sum divided by 16 also for the
  prosthesis's 13 muscles (the paper's remark that effort fell "mainly because three of the
  sixteen muscles were removed ... while the denominator ... was still 16"). The 2011 code
  used the cube of the excitations; eq. 20, printed with the numbers it reports, squares them;
- the pelvis starts at x = 0 (the problem is invariant to a forward shift).

A tracking file (``--tracking FILE.csv``) replaces Winter's table: the format is
:func:`read_tracking`'s.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from ..collocation.problem import OptimalControlProblem
from ..collocation.schemes import get_scheme
from ..collocation.transcribe import CollocationSolver, InitialGuess
from ..forms.builders import build_explicit, build_implicit
from ..problems import gait2d

WINTER = Path(gait2d.__file__).with_name("data") / "winter_normal.json"
#: The tracked signals in Winter's (and the tracking file's) order, and the model's coordinate
#: for each angle.
SIGNALS = ("hip_flexion_r", "knee_angle_r", "ankle_angle_r", "GRF_x_r", "GRF_y_r",
           "hip_flexion_l", "knee_angle_l", "ankle_angle_l", "GRF_x_l", "GRF_y_l")
ANGLE_FLOOR = math.radians(2.0)   # rad (2011 code: SD floors of 2 deg ...)
FORCE_FLOOR = 0.02                # BW (... and 2 % body weight)
EFFORT_WEIGHT = 100.0             # paper 000 eq. 20: W = 100
EFFORT_DENOMINATOR = 16           # eq. 20: W/16, kept at 16 for the prosthesis (section 4.3)
SPEED, DURATION = 1.325, 1.1396   # Winter's normal gait (winter_normal_scalars)
DYNAMICS_ROW_SCALE = 0.01         # gait2dc's Zero = (Fr + Fr*)/100


class TrackingFileError(ValueError):
    """A tracking file that cannot be read: names the file, the row or column, and the fix."""


@dataclass(frozen=True)
class Tracking:
    """Gait data to track: per signal its mean and SD (floored) at ``percent`` of the cycle.

    Attributes
    ----------
    percent : (k,) float, 0 <= p < 100, increasing
    mean, sd : dict signal -> (k,) float (rad, BW)
    speed, duration : float (m/s, s)
    source : str
    """

    percent: np.ndarray
    mean: dict
    sd: dict
    speed: float
    duration: float
    source: str

    def at(self, fraction) -> tuple[np.ndarray, np.ndarray]:
        """Means and SDs (10, k) at cycle fractions (periodic, linear interpolation)."""
        f = np.mod(np.asarray(fraction, float).reshape(-1), 1.0) * 100.0
        xp = np.append(self.percent, 100.0)
        mean = np.vstack([np.interp(f, xp, np.append(self.mean[s], self.mean[s][0])) for s in SIGNALS])
        sd = np.vstack([np.interp(f, xp, np.append(self.sd[s], self.sd[s][0])) for s in SIGNALS])
        return mean, sd


def _floored(signal: str, sd: np.ndarray) -> np.ndarray:
    return np.maximum(sd, FORCE_FLOOR if signal.startswith("GRF") else ANGLE_FLOOR)


def winter() -> Tracking:
    """Winter's normal gait (``data/winter_normal.json``; the table's ``_var`` are variances)."""
    data = json.loads(WINTER.read_text())
    sig, sc = data["signals"], data["scalars"]
    return Tracking(percent=np.array(data["percent_cycle"]),
                    mean={s: np.array(sig[f"{s}_mean"]) for s in SIGNALS},
                    sd={s: _floored(s, np.sqrt(np.array(sig[f"{s}_var"]))) for s in SIGNALS},
                    speed=sc["speed"]["mean"], duration=sc["dur"]["mean"], source="Winter (1991), normal gait")


def read_tracking(path, speed: float = SPEED, duration: float = DURATION) -> Tracking:
    """A tracking file: CSV with a header row ``percent_cycle`` then, per signal of
    :data:`SIGNALS`, ``<signal>_mean`` and ``<signal>_sd`` (rad for angles, body weights for
    forces; standard deviations, not variances); one row per sample, percent_cycle
    increasing in [0, 100). SDs are floored at 2 deg and 2 % BW."""
    path = Path(path)
    where = f"tracking file {path}"
    try:
        with open(path, newline="") as fh:
            rows = list(csv.DictReader(fh))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise TrackingFileError(f"{where}: cannot be read as CSV ({exc}); give a CSV file with the "
                                f"columns percent_cycle, <signal>_mean, <signal>_sd") from None
    need = ["percent_cycle"] + [f"{s}_{k}" for s in SIGNALS for k in ("mean", "sd")]
    header = list(rows[0]) if rows else []
    missing = [c for c in need if c not in header]
    if missing:
        raise TrackingFileError(f"{where}: missing column {missing[0]!r} (needs {', '.join(need)})")
    if len(rows) < 2:
        raise TrackingFileError(f"{where}: needs at least 2 sample rows, has {len(rows)}")
    cols = {}
    for c in need:
        vals = []
        for i, r in enumerate(rows, start=2):
            try:
                v = float(r[c])
            except (TypeError, ValueError):
                raise TrackingFileError(f"{where}: row {i}, column {c!r}: {r[c]!r} is not a number") from None
            if not math.isfinite(v):
                raise TrackingFileError(f"{where}: row {i}, column {c!r}: {v} is not finite")
            vals.append(v)
        cols[c] = np.array(vals)
    pc = cols["percent_cycle"]
    if np.any(np.diff(pc) <= 0) or pc[0] < 0 or pc[-1] >= 100:
        raise TrackingFileError(f"{where}: column 'percent_cycle' must increase within [0, 100)")
    for s in SIGNALS:
        if np.any(cols[f"{s}_sd"] < 0):
            raise TrackingFileError(f"{where}: column {s + '_sd'!r} has a negative standard deviation")
    return Tracking(percent=pc, mean={s: cols[f"{s}_mean"] for s in SIGNALS},
                    sd={s: _floored(s, cols[f"{s}_sd"]) for s in SIGNALS}, speed=speed,
                    duration=duration, source=str(path))


def mirror_name(name: str) -> str:
    """The other side's state name (``_r`` <-> ``_l``, ``R.`` <-> ``L.``, ``Rheel`` <-> ``Lheel``)."""
    for a, b in (("_r", "_l"), ("_l", "_r")):
        if name.endswith(a):
            return name[:-len(a)] + b
    for a, b in (("R.", "L."), ("L.", "R."), ("Rheel", "Lheel"), ("Lheel", "Rheel"), ("Rtoe", "Ltoe"),
                 ("Ltoe", "Rtoe")):
        if name.startswith(a):
            return b + name[len(a):]
    return name


def forward_states(problem) -> np.ndarray:
    """x_hat: 1 on the states that move with a forward translation (the trunk's x and the
    contact points' x)."""
    names = problem.state_names
    return np.array([n == "q_pelvis_tx" or n.endswith(".x") for n in names], float)


def symmetry_matrix(problem) -> np.ndarray:
    """S with (S x)_i = x_{mirror(i)}."""
    names = problem.state_names
    index = {n: i for i, n in enumerate(names)}
    S = np.zeros((len(names), len(names)))
    for i, n in enumerate(names):
        m = mirror_name(n)
        if m not in index:
            raise ValueError(f"{problem.name}: state {n!r} has no mirror {m!r}; a model with sides "
                             f"that differ needs the full cycle (cycle='full')")
        S[i, index[m]] = 1.0
    return S


def signals(problem):
    """SX Function x -> the 10 model signals of :data:`SIGNALS`."""
    x = ca.SX.sym("x", problem.n_states)
    names = problem.state_names
    idx = {n: i for i, n in enumerate(names)}
    out = []
    for side in ("r", "l"):
        out += [x[idx[f"q_hip_flexion_{side}"]], x[idx[f"q_knee_angle_{side}"]], x[idx[f"q_ankle_angle_{side}"]]]
        pts = ["Rheel", "Rtoe"] if side == "r" else ["Lheel", "Ltoe"]
        out += [sum(x[idx[f"{p}.Fx"]] for p in pts), sum(x[idx[f"{p}.Fy"]] for p in pts)]
    return ca.Function("gait_signals", [x], [ca.vertcat(*out)], ["x"], ["s"])


def state_bounds(problem, form: str):
    """Bounds of every state: the coordinates within the gait's plausible range, velocities
    within 20 (m/s, rad/s), Lce 0.2-2 Lceopt, activations 0-1, contact points within 0.3 m of
    the ground and forces within 3 BW; the explicit form's contact heights strictly above 0
    (its normal force lambda / (400 y) has no value at or below the ground)."""
    lo, hi = [], []
    coords = {"pelvis_tx": (-5, 5), "pelvis_ty": (0.5, 1.5), "pelvis_tilt": (-0.5, 0.5)}
    for n in problem.state_names:
        base = n.split(".")[-1]
        if n.startswith("q_"):
            c = n[2:]
            if c in coords:
                b = coords[c]
            elif c.startswith("hip"):
                b = (-1.0, 1.5)
            elif c.startswith("knee"):
                b = (-2.0, 0.05)
            else:
                b = (-0.8, 0.6)
        elif n.startswith("qd_"):
            b = (-20, 20)
        elif base == "Lce":
            b = (0.2, 2.0)
        elif base == "activation":
            b = (0.0, 1.0)
        elif base == "x":
            b = (-5, 5)
        elif base == "y":
            b = (0.0 if form == "explicit" else -0.02, 0.3)
        elif base == "Fx":
            b = (-1.5, 1.5)
        elif base == "Fy":
            b = (-0.05, 3.0)
        else:  # pragma: no cover - every gait2d state is named above
            raise ValueError(f"no bound for state {n!r}")
        lo.append(b[0])
        hi.append(b[1])
    return np.array(lo, float), np.array(hi, float)


def standing_state(model) -> np.ndarray:
    """Standing still, feet flat, each contact point carrying a quarter of the body weight
    with its contact equations satisfied (its deformation and height consistent with that
    force), muscles at 1 % activation in equilibrium."""
    n = len(model.contact.points)
    fy = 1.0 / n
    kyy = model.contact.points[0].stiffness(model.contact.bodyweight)[2]
    seg = gait2d.parameters()["segments"]
    lam = np.array([p.lambda_y for p in model.contact.points])
    height = lam / (2 * 200.0 * fy)   # the contact point's height under that force
    # the foot's points sit fy / k below the contact points: the spring carries fy
    hip = (seg["Thigh"]["length"] + seg["Shank"]["length"] + seg["Foot"]["ankle_height"] + height[0]
           - fy / kyy)
    x = model.initial_state([0.0, hip] + [0.0] * (model.n_dof - 2), activation=0.01)
    c = model.contact_slice
    xc = x[c].reshape(n, 4)
    xc[:, 1] = height
    xc[:, 2], xc[:, 3] = 0.0, fy
    x[c] = xc.ravel()
    return x


def tracking_problem(prosthesis: bool = False, form: str = "implicit", cycle: str | None = None,
                     tracking: Tracking | None = None, speed: float | None = None,
                     duration: float | None = None, effort_weight: float = EFFORT_WEIGHT,
                     smoothing: float = gait2d.SMOOTHING,
                     free_duration: tuple | None = None) -> OptimalControlProblem:
    """Paper 000's tracking problem (module docstring).

    Parameters
    ----------
    prosthesis : bool
        The below-knee prosthesis model (its cycle is the full one).
    form : {"implicit", "explicit"}
    cycle : {"half", "full"}, default "half" able-bodied, "full" with the prosthesis
    tracking : Tracking, default Winter's
    speed, duration : float, default the tracking's (Winter: 1.325 m/s, 1.1396 s)
        With ``free_duration``, ``duration`` is the initial guess.
    free_duration : (lower, upper) or None
        Bounds of the cycle's duration, s, when it is free (0 < lower <= upper).
    smoothing : float
        The contact conditions' lambda (:func:`~formulations.problems.gait2d.build`).
    """
    if form not in ("implicit", "explicit"):
        raise ValueError(f"form must be 'implicit' or 'explicit', got {form!r}")
    cycle = cycle or ("full" if prosthesis else "half")
    if cycle not in ("half", "full"):
        raise ValueError(f"cycle must be 'half' or 'full', got {cycle!r}")
    tracking = tracking or winter()
    speed = tracking.speed if speed is None else float(speed)
    duration = tracking.duration if duration is None else float(duration)
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be a positive number of s, got {duration!r}")
    if not math.isfinite(speed):
        raise ValueError(f"speed must be a finite number of m/s, got {speed!r}")
    if free_duration is not None:
        try:
            lo_d, hi_d = (float(v) for v in free_duration)
        except (TypeError, ValueError):
            lo_d = hi_d = math.nan
        if not (math.isfinite(lo_d) and math.isfinite(hi_d) and 0 < lo_d <= hi_d):
            raise ValueError(f"free_duration must be (lower, upper) in s with 0 < lower <= upper, "
                             f"got {free_duration!r}")
    model = gait2d.build(prosthesis=prosthesis, smoothing=smoothing)
    T = duration / 2 if cycle == "half" else duration
    nx, nu = model.n_states, model.n_muscles
    fwd = forward_states(model)
    S = symmetry_matrix(model) if cycle == "half" else np.eye(nx)
    x, xd, u = ca.SX.sym("x", nx), ca.SX.sym("xdot", nx), ca.SX.sym("u", nu)
    p = ca.SX.sym("p", 2 * len(SIGNALS))
    if form == "implicit":
        f = build_implicit(model).residual
        # the equations of motion in N m / 100, as gait2dc scales them: rows of one size
        rows = np.ones(nx)
        rows[model.n_dof:2 * model.n_dof] = DYNAMICS_ROW_SCALE
        dynamics = ca.Function("gait_dynamics", [x, xd, u, p], [ca.DM(rows) * f(x, xd, u)])
    else:
        F = build_explicit(model).rhs
        dynamics = ca.Function("gait_dynamics", [x, u, p], [F(x, u)])
    s = signals(model)(x)
    mean, sd = p[:len(SIGNALS)], p[len(SIGNALS):]
    track = ca.sumsqr((s - mean) / sd) / len(SIGNALS)
    effort = effort_weight / EFFORT_DENOMINATOR * ca.sumsqr(u)
    # eq. 20's 1/T: the problem's average_cost (the window's length, also when it is free)
    integrand = ca.Function("gait_integrand", [x, u, p], [track + effort])
    terms = ca.Function("gait_terms", [x, u, p], [track, effort], ["x", "u", "p"], ["tracking", "effort"])
    x0, x1, tf = ca.SX.sym("x0", nx), ca.SX.sym("x1", nx), ca.SX.sym("t_final")
    # the forward translation over the window, v t_final (T v at the fixed duration)
    boundary = ca.Function("gait_periodicity", [x0, x1, tf], [x1 - ca.DM(S) @ x0 - speed * tf * ca.DM(fwd)])
    lo, hi = state_bounds(model, form)
    ilo, ihi = lo.copy(), hi.copy()
    k = model.state_names.index("q_pelvis_tx")
    ilo[k] = ihi[k] = 0.0

    share = 0.5 if cycle == "half" else 1.0   # of the gait cycle in the window

    def data(phi):
        m, sdev = tracking.at(share * np.asarray(phi))
        return np.vstack([m, sdev])

    name = f"gait2d{'_prosthesis' if prosthesis else ''}_tracking_{form}"
    meta = {"model": model, "signals": signals(model), "terms": terms, "cycle": cycle, "speed": speed, "duration": duration,
            "window": T, "tracking": tracking, "symmetry": S, "forward": fwd, "cycle_share": share,
            "free_duration": None if free_duration is None else (lo_d, hi_d)}
    free = None if free_duration is None else (share * lo_d, share * hi_d)
    return OptimalControlProblem(
        name=name, form=form, state_names=model.state_names, control_names=model.control_names,
        dynamics=dynamics, integrand=integrand, t0=0.0, tf=T, state_lower=lo, state_upper=hi,
        control_lower=np.zeros(nu), control_upper=np.ones(nu), initial_lower=ilo, initial_upper=ihi,
        boundary=boundary, data=data, n_data=2 * len(SIGNALS), data_clock="phase", average_cost=True,
        free_final_time=free, metadata=meta)


def data_guess(ocp: OptimalControlProblem, times=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """An initial guess from the tracked data itself (times, states, controls): the joint angles
    tracked, the trunk upright and moving at the speed, its height putting the lowest contact
    point on the ground, the contact points where the feet put them carrying the tracked
    vertical force shared between the points within 1 cm of the ground, muscles in
    equilibrium at 5 % activation and excitation."""
    meta = ocp.metadata
    model, tracking = meta["model"], meta["tracking"]
    times = np.linspace(ocp.t0, ocp.tf, 51) if times is None else np.asarray(times, float)
    mean, _ = tracking.at(times / meta["duration"])
    n = model.n_dof
    Q = np.zeros((n, times.size))
    Q[0] = meta["speed"] * times
    Q[3:6] = mean[0:3]   # right hip, knee, ankle (SIGNALS order)
    Q[6:9] = mean[5:8]   # left
    points = model.contact.points
    qs = ca.SX.sym("q", n)
    Rs, ps = model.skeleton.poses(qs)
    heights = ca.Function("heights", [qs], [ca.vertcat(*[ps[p.body][1] + (Rs[p.body] @ ca.DM([p.x, p.y, 0]))[1]
                                                          for p in points])])
    for j in range(times.size):
        Q[1, j] = -float(np.min(np.asarray(heights(Q[:, j])).ravel()))  # lowest point at y = 0
    Qd = np.vstack([np.gradient(row, times) for row in Q])
    X = np.zeros((model.n_states, times.size))
    for j in range(times.size):
        x = model.initial_state(Q[:, j], Qd[:, j], activation=0.05)
        c = model.contact_slice
        xc = x[c].reshape(len(points), 4)
        down = xc[:, 1] <= 0.01
        for foot, cols in ((points[0].body, [3, 4]), (None, [8, 9])):
            mine = np.array([(p.body == points[0].body) == (foot is not None) for p in points])
            share = down & mine
            if share.any():
                xc[share, 3] = max(mean[cols[1], j], 0.01) / share.sum()
                xc[share, 2] = mean[cols[0], j] / share.sum()
        lam = np.array([p.lambda_y for p in points])
        xc[:, 1] = np.where(xc[:, 3] > 1e-3, lam / (400.0 * np.maximum(xc[:, 3], 1e-3)), xc[:, 1])
        x[c] = xc.ravel()
        X[:, j] = x
    U = np.full((model.n_muscles, times.size), 0.05)
    return times, X, U


#: IPOPT settings for the tracking problem, measured (50 intervals, backward Euler, from the
#: data guess): with the exact Hessian the dual infeasibility grows to 1e9-1e12 and the
#: restoration phase never returns (4 runs, midpoint and backward Euler, 20 and 50
#: intervals); with L-BFGS (how gait2dc's own users solve it: its MEX function has first
#: derivatives only) the same solves reach objectives near the paper's. L-BFGS's tail is slow
#: (the scaled dual infeasibility hovers at 0.1-2 for hundreds of iterations while the
#: objective changes in its fifth digit), so a solve ends at IPOPT's acceptable level: the
#: constraints met to 1e-6, the objective changing by under 1e-5 (relative) for 10 iterations.
IPOPT = {"hessian_approximation": "limited-memory", "tol": 1e-4, "acceptable_tol": 1.0,
         "acceptable_constr_viol_tol": 1e-6, "acceptable_obj_change_tol": 1e-5, "acceptable_iter": 10,
         "max_iter": 3000}

#: Paper 000's reported costs (section 4.3): total, tracking, effort.
PAPER = {"able_bodied": (2.04, 0.49, 1.55), "prosthesis": (2.78, 1.52, 1.26)}


def evaluate(ocp: OptimalControlProblem, result) -> dict:
    """What paper 000 reports of a solution: its cost split into tracking and effort, how far
    the ten signals are from the mean in SDs (their mean absolute z, and the share of samples
    within half an SD), and the ranges of motion of the right hip and ankle (deg).

    The signals are taken where the transcription evaluates the cost (its collocation
    points), the ranges over the state nodes."""
    meta = ocp.metadata
    sig, terms = meta["signals"], meta["terms"]
    m = get_scheme(result.scheme).matrices(result.n_intervals)
    XE = result.X @ np.asarray(ca.densify(m.Ex))
    UE = result.U @ np.asarray(ca.densify(m.Eu))
    P = ocp.data_at(result.teval, result.tf)
    track, eff = (np.asarray(v).ravel() for v in terms.map(XE.shape[1])(XE, UE, P))
    w = np.asarray(m.w) / result.n_intervals   # h / T: eq. 20's mean over the window
    s = np.asarray(sig.map(XE.shape[1])(XE))
    z = (s - P[:len(SIGNALS)]) / P[len(SIGNALS):]
    names = meta["model"].state_names
    rom = {k: math.degrees(float(np.ptp(result.X[names.index(f"q_{k}")]))) for k in ("hip_flexion_r", "ankle_angle_r")}
    return {"tracking": float(track @ w), "effort": float(eff @ w), "mean_abs_z": float(np.mean(np.abs(z))),
            "within_half_sd": float(np.mean(np.abs(z) <= 0.5)), "hip_rom_r_deg": rom["hip_flexion_r"],
            "ankle_rom_r_deg": rom["ankle_angle_r"], "signals": s, "mean": P[:len(SIGNALS)],
            "sd": P[len(SIGNALS):], "time": result.teval}


def speed_sensitivity(ocp: OptimalControlProblem, result) -> float:
    """dJ*/dv, the optimal cost's sensitivity to the walking speed, from the solve's
    multipliers of the periodicity.

    The speed enters only the periodicity b = x(T) - S x(0) - v T x_hat = 0, so a speed
    v + dv is the constraint b = dv T x_hat at speed v; with IPOPT's Lagrangian J + lam' g,
    dJ*/dc = -lam for a constraint g = c, hence dJ*/dv = -T lam_b' x_hat, T the solution's
    window (with a free duration the same: v enters only through v T) (the costate check
    of De Groote et al. 2016's Table 5, on a constraint instead of an initial state)."""
    meta = ocp.metadata
    window = float(result.tf) - ocp.t0   # the solution's (a free duration's variable)
    return -window * float(np.asarray(result.multipliers["boundary"]) @ meta["forward"])


def full_cycle(half_ocp: OptimalControlProblem, tx, X, tu, U):
    """A half-cycle solution of the symmetric problem extended to the full cycle (its mirror
    image, shifted forward, for the second half): (t, X, U) on the state nodes, the controls
    interpolated there."""
    meta = half_ocp.metadata
    S, fwd, T = meta["symmetry"], meta["forward"], float(tx[-1] - tx[0])   # the solution's window
    names = list(half_ocp.control_names)
    swap = [names.index(mirror_name(n)) for n in names]
    Uc = np.vstack([np.interp(tx, tu, row) for row in U])
    X2 = S @ X + meta["speed"] * T * fwd[:, None]
    t = np.concatenate([tx, tx[1:] + T])
    return t, np.hstack([X, X2[:, 1:]]), np.hstack([Uc, Uc[swap][:, 1:]])


#: Our own converged solution of the able-bodied problem (implicit form, backward Euler, 25
#: intervals, from :func:`data_guess` with :data:`IPOPT`: 1574 iterations, about two minutes),
#: shipped as a hot start so that a coarse solve can start from a solution at another mesh
#: without first solving one (the quick suite's). Written by :func:`write_stored_solution`;
#: tests/test_gait2d.py checks that it still meets that problem's constraints.
STORED_SOLUTION = Path(__file__).with_name("data") / "gait2d_able_bodied_N25.json"


def solve_stored_solution(time_limit: float = 1800.0):
    """The solve :data:`STORED_SOLUTION` holds, run again: (problem, result)."""
    ocp = tracking_problem()
    t, X, U = data_guess(ocp)
    return ocp, CollocationSolver(ocp, "backward_euler", 25, ipopt=IPOPT, time_limit=time_limit).solve(
        InitialGuess(t, X, U))


def write_stored_solution(path=STORED_SOLUTION, time_limit: float = 1800.0) -> dict:
    """Solve the able-bodied problem again (:func:`solve_stored_solution`) and write it to
    ``path`` as JSON (times, states and controls to 12 significant digits, with the settings
    and the outcome); raises if the solve does not converge. Returns what it wrote.

    ``python -c "from mskbench.formulations.ocp.gait_tracking import write_stored_solution as w; w()"``
    """
    ocp, res = solve_stored_solution(time_limit)
    if not res.success:
        raise RuntimeError(f"the stored solution's solve did not converge: {res.status} ({res.return_status})")

    def r(a):
        return [float(f"{v:.12g}") for v in np.asarray(a, float).ravel()]

    out = {"source": "mskbench: gait2d_tracking able-bodied, Winter's data, implicit form, backward Euler, "
                     "25 intervals, from data_guess (formulations/ocp/gait_tracking.py write_stored_solution)",
           "problem": ocp.name, "scheme": res.scheme, "n_intervals": res.n_intervals, "ipopt": IPOPT,
           "speed_m_s": ocp.metadata["speed"], "duration_s": ocp.metadata["duration"],
           "objective": res.objective, "iterations": res.iterations, "return_status": res.return_status,
           "state_names": list(ocp.state_names), "control_names": list(ocp.control_names),
           "tx": r(res.tx), "X": [r(row) for row in res.X], "tu": r(res.tu), "U": [r(row) for row in res.U]}
    Path(path).write_text(json.dumps(out, indent=0) + "\n")
    return out


def stored_solution(path=STORED_SOLUTION) -> dict:
    """The stored solution (:data:`STORED_SOLUTION`) as written: ``tx``, ``X``, ``tu``, ``U`` as
    arrays, the rest as :func:`write_stored_solution` wrote it."""
    try:
        d = json.loads(Path(path).read_text())
        for k in ("tx", "tu"):
            d[k] = np.asarray(d[k], float)
        for k in ("X", "U"):
            d[k] = np.asarray(d[k], float)
        if d["X"].shape != (len(d["state_names"]), d["tx"].size) or \
                d["U"].shape != (len(d["control_names"]), d["tu"].size):
            raise ValueError("X or U does not match its names and times")
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"{path}: not a stored gait2d solution ({exc}); write it again with "
                         f"write_stored_solution()") from exc
    return d


def stored_guess(ocp: OptimalControlProblem, path=STORED_SOLUTION):
    """The stored solution as an initial guess for ``ocp`` (a hot start from another mesh): its
    times stretched onto ``ocp``'s window and its forward translation to ``ocp``'s speed times
    that window (so another duration or speed starts from the same gait, scaled); over a full
    cycle (the prosthesis's), the half cycle and its mirror image; for a problem with fewer
    states or controls (the prosthesis), those it has. A state or control of ``ocp`` the
    stored solution lacks is refused."""
    d = stored_solution(path)
    names, controls = list(d["state_names"]), list(d["control_names"])
    missing = [n for n in [*ocp.state_names, *ocp.control_names] if n not in names + controls]
    if missing:
        raise ValueError(f"{path}: the stored solution has no {missing} of problem {ocp.name!r}")
    meta = ocp.metadata
    t_s = np.union1d(d["tx"], d["tu"])
    X = np.vstack([np.interp(t_s, d["tx"], row) for row in d["X"]])
    U = np.vstack([np.interp(t_s, d["tu"], row) for row in d["U"]])
    window_s = float(d["tx"][-1] - d["tx"][0])
    half = meta["duration"] / 2   # the stored half cycle stretched onto this problem's
    fwd = np.array([n == "q_pelvis_tx" or n.endswith(".x") for n in names])   # forward_states's
    X[fwd] *= (meta["speed"] * half) / (d["speed_m_s"] * window_s)
    t = ocp.t0 + (t_s - t_s[0]) * half / window_s
    if meta["cycle"] == "full":
        # its mirror image for the second half (the able-bodied half-cycle problem's symmetry)
        able = tracking_problem(form=ocp.form, tracking=meta["tracking"], speed=meta["speed"],
                                duration=meta["duration"])
        X = X[[names.index(n) for n in able.state_names]]
        U = U[[controls.index(n) for n in able.control_names]]
        names, controls = list(able.state_names), list(able.control_names)
        t, X, U = full_cycle(able, t, X, t, U)
    keep = [names.index(n) for n in ocp.state_names]
    ukeep = [controls.index(n) for n in ocp.control_names]
    return InitialGuess(t, X[keep], U[ukeep], float(t[-1]))
