"""The muscle redundancy problem of paper 001 in its four formulations, and its starts.

De Groote, Kinney, Rao & Fregly (2016), Ann. Biomed. Eng. 44:2922 (``../shared/papers/001``):

- cost eq. 8: int (sum_m e_m^2 + w sum_k e_Tk^2) dt, w = 1000;
- bounds eqs. 9-10: 0 <= e <= 1, -1 <= e_T <= 1; activations in [a_min, 1] (a_min = 0.01,
  or 0 for formulations 3-4 as in Tables 3-4); normalised tendon force in [0, 3]; normalised
  fiber length in [0.4, 1.6]; u_F in [-50, 50]; u_v in [-1, 1]; initial and final states
  free within these bounds;
- formulations 2 and 4 (fiber length as state) bound the tendon force computed from it to
  [0, 3] by a path constraint, so all four solve the same problem (see the code comment);
- eq. 11 as a path constraint, T_ID,k = sum_m d_mk F_T,m + e_Tk T_max, T_max = 150 N m,
  imposed divided by T_max (same feasible set, O(1) scaling);
- activation dynamics eqs. 1-2 (:meth:`DeGrooteCurves.activation_derivative`);
- contraction dynamics (eqs. 3-7 with the published curves):

  1. state F~_T, explicit: dF~_T/dt = f_1(a, F~_T) (force-velocity inverted; divides by a);
  2. state l~_M, explicit: dl~_M/dt = f_2(a, l~_M) (same inversion);
  3. state F~_T, control u_F: dF~_T/dt = s_F u_F (s_F = 10), Hill equilibrium
     f_3(a, F~_T, u_F) = a f_act f_v + f_pas - F~_T / cos(alpha) = 0 as a path constraint;
  4. state l~_M, control u_v: dl~_M/dt = (v_max / l_opt) u_v, f_4(a, l~_M, u_v) = 0 likewise.

Variable order: states [a (M); s (M)] with s = F~_T (1, 3) or l~_M (2, 4); controls
[e (M); e_T (K); u_F or u_v (M, formulations 3-4 only)].
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

from ...collocation import InitialGuess, OptimalControlProblem
from ...muscles.degroote2016 import DEGROOTE2016_CURVES, DeGrooteCurves
from .data import RedundancyData

FORMULATIONS = (1, 2, 3, 4)
RESERVE_WEIGHT = 1000.0
RESERVE_TORQUE = 150.0  # N m
FORCE_RATE_SCALE = 10.0  # s_F


@dataclass(frozen=True)
class MuscleSet:
    """Muscle parameters as vectors (M,) and the curves they share."""

    F0: np.ndarray
    l0: np.ndarray
    ls: np.ndarray
    alpha0: np.ndarray
    vmax: np.ndarray  # m/s
    kT: float
    curves: DeGrooteCurves

    @classmethod
    def from_data(cls, data: RedundancyData, curves=DEGROOTE2016_CURVES, tendon_stiffness=None):
        l0 = data.param("optimal_fiber_length")
        return cls(F0=data.param("max_isometric_force"), l0=l0,
                   ls=data.param("tendon_slack_length"), alpha0=data.param("pennation_angle_at_optimal"),
                   vmax=data.param("max_contraction_velocity") * l0,
                   kT=float(curves.tendon_stiffness if tendon_stiffness is None else tendon_stiffness),
                   curves=curves)

    @property
    def width(self) -> np.ndarray:
        return self.l0 * np.sin(self.alpha0)

    # Geometry helpers (vectorised over muscles; arguments are CasADi column vectors).
    def from_tendon_force(self, FT, lMT):
        """(l~_T, l~_M, cos alpha, along = l_M cos alpha) from the normalised tendon force."""
        lTn = self.curves.tendon_length_from_force(FT, self.kT)
        along = lMT - self.ls * lTn
        lM = ca.sqrt(along ** 2 + self.width ** 2)
        return lTn, lM / self.l0, along / lM, along

    def from_fiber_length(self, lMn, lMT):
        """(F~_T, cos alpha, l~_T) from the normalised fiber length."""
        lM = lMn * self.l0
        along = ca.sqrt(lM ** 2 - self.width ** 2)
        lTn = (lMT - along) / self.ls
        return self.curves.tendon_force_length(lTn, self.kT), along / lM, lTn

    def tendon_stiffness_norm(self, FT):
        """d f_t / d l~_T at the normalised force F~_T (= kT c1 exp(kT (l~_T - c2)))."""
        c = self.curves
        shift = c._tendon_shift(self.kT)
        return self.kT * (FT + c.c3 - shift)


def _split_data(p, K: int, M: int):
    T = p[:K]
    lMT = p[K:K + M]
    vMT = p[K + M:K + 2 * M]
    d = ca.reshape(p[K + 2 * M:], M, K)
    return T, lMT, vMT, d


def redundancy_problem(data: RedundancyData, formulation: int, activation_lower: float = 0.01,
                       curves: DeGrooteCurves = DEGROOTE2016_CURVES, tendon_stiffness: float | None = None,
                       window: tuple | None = None, tendon_force_lower: float = 0.0,
                       reserve_torque=RESERVE_TORQUE, reserve_weight: float = RESERVE_WEIGHT,
                       ignore_passive_fiber_force: bool = False, fiber_damping: float = 0.0,
                       tendon_force_rate_weight: float = 0.0,
                       excitation_lower: float = 0.0) -> OptimalControlProblem:
    """The OCP of paper 001 for ``data`` in one of the four formulations.

    Parameters
    ----------
    data : RedundancyData
    formulation : {1, 2, 3, 4}
    activation_lower : float
        Lower activation bound (0.01 in Tables 1-2, 0 allowed for formulations 3-4).
    curves : DeGrooteCurves
        Curve constants and activation time constants (the limit check of paper 001 uses
        5 ms time constants).
    tendon_stiffness : float, optional
        kT (35 published; 1000 in the static-dynamic limit check).
    window : (t0, tf), optional
        Defaults to ``data.window``.
    tendon_force_lower : float
        Lower bound of the normalised tendon force (paper 001: 0). The published passive
        curve is negative below optimal fiber length, so with this bound at 0 a muscle
        whose fiber works far below l_opt must be activated just to keep its tendon force
        non-negative; a slightly negative bound (e.g. -0.1) lets it go slack instead. The
        report quantifies the effect on the gait models.
    reserve_torque : float or array (K,)
        T_max per coordinate, N m (paper: 150); 0 removes a coordinate's reserve.
    reserve_weight : float
        w of eq. 8 (paper: 1000).
    ignore_passive_fiber_force : bool
        Drop f_pas (as OpenSim's ModOpIgnorePassiveFiberForcesDGF), for side-by-side runs.
    fiber_damping : float
        Normalised fiber damping beta added to the fiber force (OpenSim's fiber_damping);
        formulations 3 and 4 only.
    tendon_force_rate_weight : float
        Formulation 3 only: adds this weight times sum (dF~_T/dt)^2 to the integrand (Moco's
        penalty on implicit auxiliary derivatives); 0 as in the paper.
    excitation_lower : float
        Lower excitation bound (paper: 0; OpenSim muscles carry a min_control, often 0.01).
    """
    if formulation not in FORMULATIONS:
        raise ValueError(f"formulation must be one of {FORMULATIONS} (paper 001), got {formulation!r}")
    if not 0.0 <= activation_lower < 1.0:
        raise ValueError(f"activation_lower must be in [0, 1), got {activation_lower!r}")
    if activation_lower <= 0.0 and formulation in (1, 2):
        raise ValueError(f"formulation {formulation} divides by activation; give activation_lower "
                         f"> 0 (paper 001 uses 0.01)")
    ms = MuscleSet.from_data(data, curves, tendon_stiffness)
    K, M = data.n_coordinates, data.n_muscles
    tmax = np.broadcast_to(np.asarray(reserve_torque, float), (K,)).copy()
    if np.any(tmax < 0) or not np.all(np.isfinite(tmax)):
        raise ValueError(f"reserve_torque must be >= 0 N m per coordinate, got {reserve_torque!r}")
    if fiber_damping and formulation in (1, 2):
        raise ValueError("fiber_damping is supported by the implicit formulations 3 and 4 only")
    n_p = K + 2 * M + K * M
    fiber_state = formulation in (2, 4)
    implicit = formulation in (3, 4)
    x = ca.MX.sym("x", 2 * M)
    nu = M + K + (M if implicit else 0)
    u = ca.MX.sym("u", nu)
    p = ca.MX.sym("p", n_p)
    a, s = x[:M], x[M:]
    e, eT = u[:M], u[M:M + K]
    T, lMT, vMT, d = _split_data(p, K, M)
    c = curves
    adot = c.activation_derivative(e, a)
    if fiber_state:
        lMn = s
        FT, cos_a, _ = ms.from_fiber_length(lMn, lMT)
    else:
        FT = s
        lTn, lMn, cos_a, along = ms.from_tendon_force(FT, lMT)
    fact = c.active_force_length(lMn)
    fpas = 0 * lMn if ignore_passive_fiber_force else c.passive_force_length(lMn)
    path = [(T - ca.mtimes(d.T, ms.F0 * FT) - tmax * eT) / RESERVE_TORQUE]
    if formulation == 1:
        fv = (FT / cos_a - fpas) / (a * fact)
        vM = c.force_velocity_inverse(fv) * ms.vmax
        vT = vMT - vM / cos_a
        sdot = ms.tendon_stiffness_norm(FT) * vT / ms.ls
    elif formulation == 2:
        fv = (FT / cos_a - fpas) / (a * fact)
        sdot = c.force_velocity_inverse(fv) * ms.vmax / ms.l0
    elif formulation == 3:
        uF = u[M + K:]
        sdot = FORCE_RATE_SCALE * uF
        vT = sdot * ms.ls / ms.tendon_stiffness_norm(FT)
        vM = (vMT - vT) * cos_a
        vn = vM / ms.vmax
        path.append(a * fact * c.force_velocity(vn) + fpas + fiber_damping * vn - FT / cos_a)
    else:
        uv = u[M + K:]
        sdot = ms.vmax / ms.l0 * uv
        path.append(a * fact * c.force_velocity(uv) + fpas + fiber_damping * uv - FT / cos_a)
    n_hill = M if formulation in (3, 4) else 0
    if fiber_state:
        # The tendon force is not a variable here; bound it by a path constraint as the
        # tendon-force formulations bound their state (paper 001: normalised forces in
        # [0, 3]). Without it the published passive curve (negative below l_opt) and the
        # tendon curve (negative when slack) let the muscles push, and formulations 2 and 4
        # would solve a different problem from 1 and 3.
        path.append(FT)
    dyn = ca.Function("redundancy_dynamics", [x, u, p], [ca.vertcat(adot, sdot)])
    effort = ca.sumsqr(e) + reserve_weight * ca.sumsqr(eT)
    if tendon_force_rate_weight and formulation == 3:
        effort = effort + tendon_force_rate_weight * ca.sumsqr(sdot)
    L = ca.Function("effort", [x, u, p], [effort])
    g = ca.Function("path", [x, u, p], [ca.vertcat(*path)])
    if not -1.0 <= tendon_force_lower <= 0.0:
        raise ValueError(f"tendon_force_lower must be in [-1, 0], got {tendon_force_lower!r}")
    s_lo, s_hi = ((0.4, 1.6) if fiber_state else (tendon_force_lower, 3.0))
    state_names = tuple(f"{m}.activation" for m in data.muscles) + tuple(
        f"{m}.{'fiber_length_norm' if fiber_state else 'tendon_force_norm'}" for m in data.muscles)
    control_names = (tuple(f"{m}.excitation" for m in data.muscles)
                     + tuple(f"{k}.reserve" for k in data.coordinates))
    u_lo = [float(excitation_lower)] * M + [-1.0 if t > 0 else 0.0 for t in tmax]
    u_hi = [1.0] * M + [1.0 if t > 0 else 0.0 for t in tmax]
    if formulation == 3:
        control_names += tuple(f"{m}.tendon_force_rate" for m in data.muscles)
        u_lo += [-50.0] * M; u_hi += [50.0] * M
    elif formulation == 4:
        control_names += tuple(f"{m}.fiber_velocity_norm" for m in data.muscles)
        u_lo += [-1.0] * M; u_hi += [1.0] * M
    t0, tf = window if window is not None else data.window
    path_lo = [0.0] * K + [0.0] * n_hill + ([tendon_force_lower] * M if fiber_state else [])
    path_hi = [0.0] * K + [0.0] * n_hill + ([3.0] * M if fiber_state else [])
    return OptimalControlProblem(
        name=f"{data.name}/f{formulation}", form="explicit", state_names=state_names,
        control_names=control_names, dynamics=dyn, integrand=L, t0=float(t0), tf=float(tf),
        state_lower=[activation_lower] * M + [s_lo] * M, state_upper=[1.0] * M + [s_hi] * M,
        control_lower=u_lo, control_upper=u_hi, path=g, path_lower=path_lo, path_upper=path_hi,
        data=data.interpolant(), n_data=n_p,
        metadata={"formulation": formulation, "activation_lower": activation_lower,
                  "n_muscles": M, "n_coordinates": K, "tendon_stiffness": ms.kT,
                  "tau_activation": c.tau_activation, "tau_deactivation": c.tau_deactivation,
                  "tendon_force_lower": tendon_force_lower, "reserve_torque": tmax.tolist(),
                  "reserve_weight": reserve_weight})


# -- static optimisation and the starts --------------------------------------------------------
def rigid_tendon_fibers(data: RedundancyData, t, ms: MuscleSet):
    """Fiber length, velocity (normalised) and cos(alpha) with rigid tendons at times t, (M, n)."""
    P = data.interpolant()(t)
    K, M = data.n_coordinates, data.n_muscles
    lMT, vMT = P[K:K + M], P[K + M:K + 2 * M]
    along = lMT - ms.ls[:, None]
    lM = np.sqrt(along ** 2 + ms.width[:, None] ** 2)
    cos_a = along / lM
    return lM / ms.l0[:, None], vMT * cos_a / ms.vmax[:, None], cos_a, P


def static_optimization(data: RedundancyData, t, curves=DEGROOTE2016_CURVES, activation_lower=0.0,
                        with_velocity: bool = True, tendon_force_lower: float | None = None):
    """Static optimisation with rigid tendons at times ``t`` (paper 001's limit check).

    At every time: min sum a^2 + w sum e_T^2 subject to eq. 11 with tendon forces linear
    in activation, F~_T = (a f_act f_v + f_pas) cos(alpha), rigid tendon at l_s, and
    ``activation_lower`` <= a <= 1, -1 <= e_T <= 1, and with ``tendon_force_lower``
    also F~_T >= that bound (the dynamic problem's tendon-force bound; the published
    passive curve would otherwise let short fibers push). One QP per time point, solved
    together with IPOPT (all are convex and separable).

    Returns
    -------
    activation (M, n), reserve (K, n), status str
    """
    ms = MuscleSet.from_data(data, curves)
    t = np.asarray(t, float)
    lMn, vMn, cos_a, P = rigid_tendon_fibers(data, t, ms)
    K, M, n = data.n_coordinates, data.n_muscles, t.size
    T = P[:K]
    d = P[K + 2 * M:].reshape(K, M, n).transpose(1, 0, 2)  # (M, K, n)
    fact = np.asarray(ca.Function("fa", [x := ca.SX.sym("x")], [curves.active_force_length(x)])
                      .map(M * n)(lMn.reshape(1, -1))).reshape(M, n)
    fpas = np.asarray(ca.Function("fp", [x], [curves.passive_force_length(x)])
                      .map(M * n)(lMn.reshape(1, -1))).reshape(M, n)
    fv = (np.asarray(ca.Function("fv", [x], [curves.force_velocity(x)]).map(M * n)(vMn.reshape(1, -1)))
          .reshape(M, n) if with_velocity else np.ones((M, n)))
    A = ca.SX.sym("a", M, n)
    E = ca.SX.sym("eT", K, n)
    FT = (A * (fact * fv) + fpas) * cos_a * ms.F0[:, None]
    g = []
    for j in range(n):
        g.append((T[:, j] - ca.mtimes(d[:, :, j].T, FT[:, j]) - RESERVE_TORQUE * E[:, j]) / RESERVE_TORQUE)
    J = ca.sumsqr(A) + RESERVE_WEIGHT * ca.sumsqr(E)
    lbg, ubg = [0.0] * (K * n), [0.0] * (K * n)
    if tendon_force_lower is not None:
        g.append(ca.vec(FT / ms.F0[:, None]))
        lbg += [float(tendon_force_lower)] * (M * n)
        ubg += [np.inf] * (M * n)
    solver = ca.nlpsol("static_opt", "ipopt", {"x": ca.vertcat(ca.vec(A), ca.vec(E)), "f": J,
                                               "g": ca.vertcat(*g)},
                       {"ipopt": {"print_level": 0, "tol": 1e-10}, "print_time": False})
    sol = solver(x0=np.full(M * n + K * n, 0.1),
                 lbx=np.r_[np.full(M * n, activation_lower), np.full(K * n, -1.0)],
                 ubx=np.r_[np.ones(M * n), np.ones(K * n)], lbg=lbg, ubg=ubg)
    w = np.asarray(sol["x"]).ravel()
    return (w[:M * n].reshape(M, n, order="F"), w[M * n:].reshape(K, n, order="F"),
            solver.stats()["return_status"])


def arbitrary_guess(problem: OptimalControlProblem) -> InitialGuess:
    """Paper 001's arbitrary initial guess: 0.2 for excitations, activations and tendon
    force, 1 for fiber length, 0 for everything else (reserves, u_F, u_v)."""
    M = problem.metadata["n_muscles"]
    K = problem.metadata["n_coordinates"]
    f = problem.metadata["formulation"]
    x = np.r_[np.full(M, 0.2), np.full(M, 1.0 if f in (2, 4) else 0.2)]
    u = np.r_[np.full(M, 0.2), np.zeros(K), np.zeros(M if f in (3, 4) else 0)]
    return InitialGuess.constant(x, u)


class _OverTime(Exception):
    pass


def hot_start_guess(data: RedundancyData, problem: OptimalControlProblem, n_samples: int = 201,
                    curves=DEGROOTE2016_CURVES, time_limit: float | None = None) -> InitialGuess:
    """Paper 001's hot start.

    Activations from a static optimisation with rigid tendons (the fast solve that
    ignores contraction dynamics) are the guess for excitations and activations;
    tendon forces and fiber lengths come from integrating contraction dynamics
    (formulation 1's ODE, stiff solver) with those activations as input, so they are
    dynamically consistent; u_F and u_v follow from them; reserves from the static
    solve.

    ``time_limit`` (wall s) caps the contraction-dynamics integration: over it (scipy Radau
    took more than an hour with over-stretched muscles, measured) the tendon forces fall
    back to the rigid-tendon ones, as when the integration fails.
    """
    start = time.perf_counter()
    f = problem.metadata["formulation"]
    a_lo = max(problem.metadata["activation_lower"], 0.01)
    ms = MuscleSet.from_data(data, curves, problem.metadata["tendon_stiffness"])
    t = np.linspace(problem.t0, problem.tf, n_samples)
    act, reserve, _ = static_optimization(data, t, curves, activation_lower=a_lo)
    act = np.clip(act, a_lo, 1.0)
    K, M = data.n_coordinates, data.n_muscles
    # Contraction dynamics with prescribed activation: formulation 1's state equation.
    FT = ca.MX.sym("FT", M)
    a = ca.MX.sym("a", M)
    p = ca.MX.sym("p", K + 2 * M + K * M)
    _, lMT, vMT, _ = _split_data(p, K, M)
    lTn, lMn, cos_a, _ = ms.from_tendon_force(FT, lMT)
    fv = (FT / cos_a - curves.passive_force_length(lMn)) / (a * curves.active_force_length(lMn))
    fv = ca.fmin(ca.fmax(fv, 0.01), 1.75)  # keep the inverse finite while the start settles
    vM = curves.force_velocity_inverse(fv) * ms.vmax
    FTdot = ms.tendon_stiffness_norm(FT) * (vMT - vM / cos_a) / ms.ls
    rhs = ca.Function("ft_rhs", [FT, a, p], [FTdot])
    jac = ca.Function("ft_jac", [FT, a, p], [ca.jacobian(FTdot, FT)])
    interp = data.interpolant()

    def a_at(tt):
        return np.array([np.interp(tt, t, row) for row in act])

    lMn0, vMn0, cos0, _ = rigid_tendon_fibers(data, t[:1], ms)
    fa0 = np.array([float(curves.active_force_length(v)) for v in lMn0[:, 0]])
    fp0 = np.array([float(curves.passive_force_length(v)) for v in lMn0[:, 0]])
    F_init = np.clip((act[:, 0] * fa0 + fp0) * cos0[:, 0], 0.0, 3.0)
    def fun(tt, y):
        if time_limit is not None and time.perf_counter() - start > time_limit:
            raise _OverTime
        return np.asarray(rhs(y, a_at(tt), interp(np.array([tt]))[:, 0])).ravel()

    try:
        sol = solve_ivp(fun, (t[0], t[-1]), F_init, method="Radau", t_eval=t, rtol=1e-6, atol=1e-8,
                        jac=lambda tt, y: np.asarray(jac(y, a_at(tt), interp(np.array([tt]))[:, 0])))
    except _OverTime:
        sol = None
    if sol is not None and sol.success:
        Ft = np.clip(sol.y, 0.0, 3.0)
    else:  # fall back to the rigid-tendon forces
        lMn_r, _, cos_r, _ = rigid_tendon_fibers(data, t, ms)
        Ft = np.clip(act * np.vectorize(lambda v: float(curves.active_force_length(v)))(lMn_r) * cos_r,
                     0.0, 3.0)
    # Fiber length from the tendon force, fiber velocity and force rate from differences.
    P = interp(t)
    lMT_t = P[K:K + M]
    lTn_t = np.asarray(ca.Function("lt", [FT], [curves.tendon_length_from_force(FT, ms.kT)]).map(t.size)(Ft))
    along = lMT_t - ms.ls[:, None] * lTn_t
    lM_t = np.sqrt(along ** 2 + ms.width[:, None] ** 2)
    lMn_t = np.clip(lM_t / ms.l0[:, None], 0.4, 1.6)
    if f in (1, 3):
        x = np.vstack([act, Ft])
    else:
        x = np.vstack([act, lMn_t])
    u = [act, reserve]
    if f == 3:
        u.append(np.clip(np.gradient(Ft, t, axis=1) / FORCE_RATE_SCALE, -50, 50))
    elif f == 4:
        u.append(np.clip(np.gradient(lMn_t, t, axis=1) * ms.l0[:, None] / ms.vmax[:, None], -1, 1))
    return InitialGuess(t, x, np.vstack(u))


def reserve_torques(data: RedundancyData, result, reserve_torque=RESERVE_TORQUE) -> np.ndarray:
    """Reserve torques e_T T_max at the control nodes, N m (K, n)."""
    M, K = data.n_muscles, data.n_coordinates
    tmax = np.broadcast_to(np.asarray(reserve_torque, float), (K,))
    return tmax[:, None] * result.U[M:M + K]


def excitations(data: RedundancyData, result, t) -> np.ndarray:
    """Excitations at times ``t`` (M, n)."""
    return result.controls_at(t)[:data.n_muscles]


def activations(data: RedundancyData, result, t) -> np.ndarray:
    return result.states_at(t)[:data.n_muscles]


def tendon_forces(data: RedundancyData, result, formulation: int, t, curves=DEGROOTE2016_CURVES,
                  tendon_stiffness=None) -> np.ndarray:
    """Normalised tendon forces at times ``t`` (M, n) from any formulation's states."""
    M = data.n_muscles
    s = result.states_at(t)[M:]
    if formulation in (1, 3):
        return s
    ms = MuscleSet.from_data(data, curves, tendon_stiffness)
    K = data.n_coordinates
    lMT = data.interpolant()(t)[K:K + M]
    lMn = ca.MX.sym("l", M)
    L = ca.MX.sym("L", M)
    fun = ca.Function("ft", [lMn, L], [ms.from_fiber_length(lMn, L)[0]])
    return np.asarray(fun.map(len(t))(s, lMT))
