"""Transcribe an :class:`~.problem.OptimalControlProblem` with a scheme and solve it (IPOPT by default).

Layout of the free vector ``w`` (what the multipliers and initial guesses refer to)::

    w = [ vec(X)   n_states   x n_xnodes   state nodes, node by node (column-major)
          vec(U)   n_controls x n_unodes   control nodes, node by node
          vec(XD)  n_states   x n_eval     implicit form only: state derivatives at the
                                           collocation points
          t_f      1                       free final time only ]

and of the constraint vector ``g``::

    g = [ vec(defects)   n_states x n_def    X @ A - h XD @ B = 0 (explicit form: XD is
                                             the dynamics evaluated at the points)
          vec(residual)  n_states x n_eval   implicit form only: f(x, xd, u, p) = 0
          vec(path)      n_path   x n_eval   path_lower <= g <= path_upper
          boundary       n_boundary          boundary_lower <= b(x_first, x_last) <= upper ]

(:mod:`.schemes` defines the node sets and A, B, Ex, Eu for each scheme). The returned
:class:`CollocationResult` keeps IPOPT's multipliers split the same way
(``multipliers["defects"]``, ``["residual"]``, ``["path"]``, ``["states"]`` for the
bound multipliers of X). The derivatives IPOPT uses are exact: CasADi's sparse
Jacobian of g and Hessian of the Lagrangian (``hessian_approximation = exact``); the
per-point functions are expanded to scalar form and mapped over the points.

IPOPT settings default to paper 001's: ``tol`` 1e-6, ``max_iter`` 2000, MUMPS as the
linear solver (the one shipped with CasADi's wheels); the solver used is recorded.
Other solvers and compiled NLP functions are chosen with ``solver=`` and ``compile=``
(:mod:`.solvers`). A solver failure is a result (``status`` "not_converged", the
solver's return status in ``return_status``), never an exception.
"""

from __future__ import annotations

import math
import re
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .costate import costate_estimate
from .nlp import TranscribedNlp, expanded, point_data
from .problem import OptimalControlProblem
from .schemes import get_scheme
from .solvers import (
    DEFAULT_SOLVER,
    compiled_nlpsol,
    plugin_options,
    require_solver,
    resolve_compile,
)
from .stages import transcribe_stages

#: IPOPT options used unless overridden (paper 001: tolerance 1e-6, at most 2000 iterations).
DEFAULT_IPOPT = {"tol": 1e-6, "max_iter": 2000, "linear_solver": "mumps",
                 "print_level": 0, "hessian_approximation": "exact"}
#: IPOPT options for a warm start (:meth:`CollocationSolver.solve`'s ``warm_from``): start
#: from a solution's point and multipliers, pushed off the bounds by as little as possible.
#: Measured on paper 000's gait (25 intervals, backward Euler, L-BFGS), re-solving at a
#: speed 0.01 m/s higher from the solution: 223 iterations and 32 s warm, 1073 and 84 s
#: from the same point without its multipliers.
WARM_START = {"warm_start_init_point": "yes", "warm_start_bound_push": 1e-9, "warm_start_mult_bound_push": 1e-9,
              "warm_start_slack_bound_push": 1e-9}
_OK_STATUSES = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
_TIMEOUT_STATUSES = ("Maximum_CpuTime_Exceeded", "Maximum_WallTime_Exceeded")


@dataclass(frozen=True)
class InitialGuess:
    """Trajectories to start from, linearly interpolated onto the nodes.

    ``t`` (k,) s; ``x`` (n_states, k); ``u`` (n_controls, k). A single column (k = 1)
    is a constant guess. ``tf`` is the final-time guess for free-time problems.
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    tf: float | None = None

    @classmethod
    def constant(cls, x, u, tf=None) -> "InitialGuess":
        return cls(np.zeros(1), np.asarray(x, float).reshape(-1, 1),
                   np.asarray(u, float).reshape(-1, 1), tf)

    def _interp(self, values, t_new):
        values = np.asarray(values, dtype=float)
        if values.shape[1] == 1:
            return np.repeat(values, len(t_new), axis=1)
        return np.vstack([np.interp(t_new, self.t, row) for row in values])

    def states_at(self, t):
        return self._interp(self.x, t)

    def controls_at(self, t):
        return self._interp(self.u, t)


@dataclass
class CollocationResult:
    """One collocation solve: outcome, sizes, trajectories and multipliers.

    Arrays: ``X`` (n_states, n_xnodes) at times ``tx``; ``U`` (n_controls, n_unodes) at
    ``tu``; ``XD`` (n_states, n_eval) at ``teval``. ``cpu_s`` is process time of the
    IPOPT solve (function evaluations, derivatives and linear algebra; building the NLP
    is ``build_s``).
    """

    problem: str
    scheme: str
    n_intervals: int
    status: str
    success: bool
    return_status: str
    message: str
    iterations: int
    objective: float
    cpu_s: float
    wall_s: float
    build_s: float
    linear_solver: str
    n_variables: int
    n_constraints: int
    n_free_variables: int
    nnz_jacobian: int
    nnz_hessian: int
    h: float
    tf: float
    tx: np.ndarray
    X: np.ndarray
    tu: np.ndarray
    U: np.ndarray
    teval: np.ndarray
    XD: np.ndarray
    w: np.ndarray
    lam_g: np.ndarray
    lam_x: np.ndarray
    multipliers: dict = field(default_factory=dict)
    timing: dict = field(default_factory=dict)
    #: The NLP solver (a name from :data:`~.solvers.NLP_SOLVERS`) and how the NLP's
    #: functions were evaluated (``none``, ``expand`` or ``jit``).
    solver: str = DEFAULT_SOLVER
    compile: str = "none"
    #: The NLP's order: ``by_kind`` (:func:`transcribe`) or ``stages`` (:mod:`.stages`).
    layout: str = "by_kind"
    #: Of ``build_s``: C generation and compilation of a ``jit`` NLP, s (0 from the cache).
    compile_s: float = 0.0

    def costate(self) -> tuple[np.ndarray, np.ndarray]:
        """Costate estimate from the defect multipliers: (t (k,), lambda (n_states, k)); see
        :mod:`.costate` for how each scheme's is derived."""
        return costate_estimate(self)

    def initial_state_sensitivity(self) -> np.ndarray:
        """dJ/dx(t0) of the discrete problem when the initial state is fixed by its bounds:
        minus IPOPT's bound multipliers of the first state node, (n_states,)."""
        return -np.asarray(self.multipliers["states"])[:, 0]

    def controls_at(self, t) -> np.ndarray:
        """Controls at times ``t`` (linear interpolation between control nodes)."""
        t = np.asarray(t, dtype=float)
        return np.vstack([np.interp(t, self.tu, row) for row in self.U])

    def states_at(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        return np.vstack([np.interp(t, self.tx, row) for row in self.X])

    def as_guess(self) -> InitialGuess:
        """This solution as an initial guess (e.g. for a finer mesh)."""
        t = np.union1d(self.tx, self.tu)
        return InitialGuess(t, self.states_at(t), self.controls_at(t), self.tf)


@dataclass(frozen=True, eq=False)
class Transcription(TranscribedNlp):
    """A problem transcribed on one mesh, ``w`` and ``g`` ordered by kind (module docstring):
    each block a contiguous slice, column-major in its shape."""

    slices: dict
    shapes: dict
    layout = "by_kind"

    def blocks(self, which: str = "w") -> tuple:
        return tuple(self.slices[which])

    def index(self, name: str, which: str = "w") -> np.ndarray:
        sl = self.slices[which][name]
        return np.arange(sl.start, sl.stop).reshape(self.shapes[which][name], order="F")

    def pack(self, blocks: dict) -> np.ndarray:
        """``w`` from its blocks (``X``, ``U``, ``XD`` on the implicit form, ``tf`` when free)."""
        return np.concatenate([np.asarray(blocks[name], float).ravel(order="F") for name in self.slices["w"]])


def transcribe(problem: OptimalControlProblem, scheme: str = "lgr3",
               n_intervals: int = 100) -> Transcription:
    """Build the NLP of ``problem`` on ``n_intervals`` equal intervals with ``scheme``."""
    if not isinstance(n_intervals, (int, np.integer)) or n_intervals < 1:
        raise ValueError(f"n_intervals must be a positive integer, got {n_intervals!r}")
    sch = get_scheme(scheme)
    m = sch.matrices(int(n_intervals))
    N = int(n_intervals)
    nx, nu, npth = problem.n_states, problem.n_controls, problem.n_path
    implicit = problem.form == "implicit"
    free_time = problem.free_final_time is not None

    # The per-point Functions are expanded to scalar (SX) form once and mapped over the
    # points inside an MX graph: CasADi then differentiates one point and maps the
    # derivative. (Expanding the whole NLP to SX evaluates marginally faster but takes
    # 15x longer to build: 4.3 s vs 0.28 s for gait10dof18musc on 100 LGR intervals.)
    Sym = ca.MX
    X = Sym.sym("X", nx, m.n_xnodes)
    U = Sym.sym("U", nu, m.n_unodes)
    parts = [ca.vec(X), ca.vec(U)]
    XD = None
    if implicit:
        XD = Sym.sym("XD", nx, m.n_eval)
        parts.append(ca.vec(XD))
    TF = Sym.sym("tf") if free_time else None
    if free_time:
        parts.append(TF)
    w = ca.vertcat(*parts)
    h = (TF - problem.t0) / N if free_time else (problem.tf - problem.t0) / N

    XE = ca.mtimes(X, m.Ex)
    UE = ca.mtimes(U, m.Eu)
    P = point_data(problem, N, m)

    g_parts, lbg, ubg = [], [], []
    if implicit:
        residual = expanded(problem.dynamics).map(m.n_eval)(XE, XD, UE, P)
        xd_eval = XD
    else:
        xd_eval = expanded(problem.dynamics).map(m.n_eval)(XE, UE, P)
        residual = None
    defects = ca.mtimes(X, m.A) - h * ca.mtimes(xd_eval, m.B)
    g_parts.append(ca.vec(defects)); lbg.append(np.zeros(nx * m.n_def)); ubg.append(np.zeros(nx * m.n_def))
    if implicit:
        g_parts.append(ca.vec(residual)); lbg.append(np.zeros(nx * m.n_eval)); ubg.append(np.zeros(nx * m.n_eval))
    if npth:
        path = expanded(problem.path).map(m.n_eval)(XE, UE, P)
        g_parts.append(ca.vec(path))
        lbg.append(np.tile(problem.path_lower, m.n_eval))
        ubg.append(np.tile(problem.path_upper, m.n_eval))
    if problem.boundary is not None:
        ends = (X[:, 0], X[:, -1]) + (((TF if free_time else problem.tf),) if problem.boundary_takes_time else ())
        g_parts.append(problem.boundary(*ends))
        lbg.append(problem.boundary_lower)
        ubg.append(problem.boundary_upper)
    L = expanded(problem.integrand).map(m.n_eval)(XE, UE, P)
    # the mean over the window: h / (tf - t0) = 1 / N, also with a free final time
    J = ca.mtimes(L, ca.DM(m.w)) * (1.0 / N if problem.average_cost else h)
    if problem.terminal_cost is not None:
        J = J + problem.terminal_cost(X[:, -1], TF if free_time else problem.tf)

    lx = np.tile(problem.state_lower, (m.n_xnodes, 1)).T.copy()
    ux = np.tile(problem.state_upper, (m.n_xnodes, 1)).T.copy()
    lx[:, 0] = np.maximum(lx[:, 0], problem.initial_lower)
    ux[:, 0] = np.minimum(ux[:, 0], problem.initial_upper)
    lx[:, -1] = np.maximum(lx[:, -1], problem.final_lower)
    ux[:, -1] = np.minimum(ux[:, -1], problem.final_upper)
    lbw = [lx.ravel(order="F"), np.tile(problem.control_lower, m.n_unodes)]
    ubw = [ux.ravel(order="F"), np.tile(problem.control_upper, m.n_unodes)]
    if implicit:
        lbw.append(np.full(nx * m.n_eval, -np.inf)); ubw.append(np.full(nx * m.n_eval, np.inf))
    if free_time:
        lbw.append([problem.free_final_time[0]]); ubw.append([problem.free_final_time[1]])

    slices_w, shapes_w, k = {}, {}, 0
    for name, shape in (("X", (nx, m.n_xnodes)), ("U", (nu, m.n_unodes)),
                        ("XD", (nx, m.n_eval) if implicit else None),
                        ("tf", (1,) if free_time else None)):
        if shape is None:
            continue
        size = int(np.prod(shape))
        slices_w[name], shapes_w[name], k = slice(k, k + size), shape, k + size
    slices_g, shapes_g, k = {}, {}, 0
    for name, shape in (("defects", (nx, m.n_def)), ("residual", (nx, m.n_eval) if implicit else None),
                        ("path", (npth, m.n_eval) if npth else None),
                        ("boundary", (problem.n_boundary,) if problem.n_boundary else None)):
        if shape is None:
            continue
        size = int(np.prod(shape))
        slices_g[name], shapes_g[name], k = slice(k, k + size), shape, k + size
    return Transcription(problem, scheme, N, m, {"x": w, "f": J, "g": ca.vertcat(*g_parts)},
                         np.concatenate(lbw), np.concatenate(ubw), np.concatenate(lbg),
                         np.concatenate(ubg), {"w": slices_w, "g": slices_g},
                         {"w": shapes_w, "g": shapes_g})


def _initial_vector(tr: Transcription, guess: InitialGuess) -> np.ndarray:
    p, m = tr.problem, tr.mats
    tf = guess.tf if (p.free_final_time is not None and guess.tf is not None) else p.tf
    h = (tf - p.t0) / tr.n_intervals
    x = guess.states_at(p.t0 + h * m.tx)
    u = guess.controls_at(p.t0 + h * m.tu)
    if x.shape[0] != p.n_states or u.shape[0] != p.n_controls:
        raise ValueError(f"initial guess for {p.name!r}: {x.shape[0]} states and {u.shape[0]} "
                         f"controls, expected {p.n_states} and {p.n_controls}")
    blocks = {"X": x, "U": u, "tf": [tf]}
    if "XD" in tr.blocks():  # the state derivatives are variables (implicit form or stage order)
        te = p.t0 + h * m.teval
        if m.n_xnodes > 1:
            dx = np.vstack([np.gradient(row, p.t0 + h * m.tx) for row in x])
            blocks["XD"] = np.vstack([np.interp(te, p.t0 + h * m.tx, row) for row in dx])
        else:
            blocks["XD"] = np.zeros((p.n_states, m.n_eval))
    return np.clip(tr.pack(blocks), tr.lbw, tr.ubw)


def _middle(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Middle of the bounds; the finite bound where one is infinite; 0 where both are."""
    out = np.zeros_like(lo)
    both = np.isfinite(lo) & np.isfinite(hi)
    out[both] = 0.5 * (lo[both] + hi[both])
    only_lo, only_hi = np.isfinite(lo) & ~both, np.isfinite(hi) & ~both
    out[only_lo], out[only_hi] = lo[only_lo], hi[only_hi]
    return out


def _nnz(solver, name: str, index: int) -> int:
    try:
        return int(solver.get_function(name).sparsity_out(index).nnz())
    except Exception:  # pragma: no cover - older CasADi without the derivative functions
        return -1


class CollocationSolver:
    """A problem transcribed once, solvable many times (other starts, bounds, initial states).

    Parameters
    ----------
    problem, scheme, n_intervals, ipopt, time_limit
        As :func:`solve`.

    ``lbw``/``ubw`` (the bounds of ``w``) may be changed between solves, e.g. to fix the
    initial state (:meth:`fix_initial_state`).
    """

    def __init__(self, problem: OptimalControlProblem, scheme: str = "lgr3", n_intervals: int = 100,
                 ipopt: dict | None = None, time_limit: float | None = None, expand: bool = False,
                 solver: str = DEFAULT_SOLVER, compile: str = "auto"):
        t_build = time.perf_counter()
        self.solver_choice = choice = require_solver(solver)
        self.problem = problem
        if choice.layout == "stages":
            self.transcription = tr = transcribe_stages(problem, scheme, n_intervals)
        else:
            self.transcription = tr = transcribe(problem, scheme, n_intervals)
        self.options = dict(DEFAULT_IPOPT, **problem.ipopt_options, **(ipopt or {}))
        if time_limit is not None:
            self.options["max_wall_time"] = float(time_limit)
        # ``expand=True`` is the older spelling of compile="expand".
        self.compile = resolve_compile("expand" if expand and compile == "auto" else compile, tr.lbw.size)
        label = "nlp_" + "_".join(filter(None, re.split(r"[^A-Za-z0-9]+", f"{problem.name}_{scheme}")))
        opts = dict(plugin_options(choice, self.options, None), show_eval_warnings=False)
        if choice.layout == "stages":
            opts["equality"] = tr.equality
        self.compile_s = 0.0
        if self.compile == "jit":
            built = compiled_nlpsol(label, choice.plugin, tr.nlp, opts)
            self._solver, self.compile_s = built.solver, built.generate_s + built.compile_s
        else:
            self._solver = ca.nlpsol(label, choice.plugin, tr.nlp,
                                     dict(opts, print_time=False, expand=self.compile == "expand"))
        self.lbw, self.ubw = tr.lbw.copy(), tr.ubw.copy()
        self.build_s = time.perf_counter() - t_build

    def fix_initial_state(self, x0) -> None:
        """Fix the first state node to ``x0`` (n_states,) for the next solves."""
        idx = self.transcription.index("X")[:, 0]
        x0 = np.asarray(x0, float).reshape(-1)
        if x0.size != idx.size:
            raise ValueError(f"fix_initial_state: x0 has {x0.size} entries, expected {idx.size}")
        self.lbw[idx] = x0
        self.ubw[idx] = x0

    def solve(self, guess: InitialGuess | None = None, warm_from: CollocationResult | None = None
              ) -> CollocationResult:
        """Solve from ``guess`` (default: the middle of the bounds), or warm from
        ``warm_from``, a solve of a problem with the same transcription (scheme, mesh and
        sizes; its bounds or constants may differ): its point and multipliers. A warm start
        needs a solver built with :data:`WARM_START` among its IPOPT options."""
        problem, tr, solver = self.problem, self.transcription, self._solver
        warm = {}
        if warm_from is not None:
            if self.options.get("warm_start_init_point") != "yes" or not self.solver_choice.is_ipopt:
                raise ValueError("warm_from needs an IPOPT solver built with warm_start_init_point='yes': "
                                 "CollocationSolver(..., ipopt=dict(options, **WARM_START))")
            if np.size(warm_from.w) != tr.lbw.size or np.size(warm_from.lam_g) != tr.lbg.size:
                raise ValueError(f"warm_from has {np.size(warm_from.w)} variables and {np.size(warm_from.lam_g)} "
                                 f"constraints; this transcription {tr.lbw.size} and {tr.lbg.size}: warm starts "
                                 "need the same scheme and mesh (start from an InitialGuess otherwise)")
            w0 = np.clip(np.asarray(warm_from.w, float), self.lbw, self.ubw)
            warm = {"lam_x0": np.asarray(warm_from.lam_x, float), "lam_g0": np.asarray(warm_from.lam_g, float)}
        else:
            if guess is None:
                guess = InitialGuess.constant(_middle(problem.state_lower, problem.state_upper),
                                              _middle(problem.control_lower, problem.control_upper))
            w0 = np.clip(_initial_vector(tr, guess), self.lbw, self.ubw)
        cpu0, wall0 = time.process_time(), time.perf_counter()
        try:
            sol = solver(x0=w0, lbx=self.lbw, ubx=self.ubw, lbg=tr.lbg, ubg=tr.ubg, **warm)
            error = None
        except Exception as exc:  # IPOPT raising (e.g. invalid numbers at the start) is a result
            sol, error = None, f"{type(exc).__name__}: {exc}"
        cpu_s, wall_s = time.process_time() - cpu0, time.perf_counter() - wall0
        return _result(self, sol, error, w0, cpu_s, wall_s)


def solve(problem: OptimalControlProblem, scheme: str = "lgr3", n_intervals: int = 100,
          guess: InitialGuess | None = None, ipopt: dict | None = None,
          time_limit: float | None = None, solver: str = DEFAULT_SOLVER,
          compile: str = "auto") -> CollocationResult:
    """Transcribe ``problem`` and solve it (IPOPT by default); always returns a result.

    Parameters
    ----------
    problem : OptimalControlProblem
    scheme : str
        A name from :data:`~.schemes.SCHEMES`.
    n_intervals : int
        Number of equal mesh intervals.
    guess : InitialGuess, optional
        Defaults to the middle of the bounds (zero where unbounded).
    ipopt : dict, optional
        IPOPT options overriding :data:`DEFAULT_IPOPT`.
    time_limit : float, optional
        Wall-clock limit for IPOPT, s; reaching it gives status "timeout".
    solver : str
        A name from :data:`~.solvers.NLP_SOLVERS`; an unknown name is a ValueError naming
        the valid ones, one missing from this CasADi build a
        :class:`~.solvers.SolverUnavailable`.
    compile : str
        How the NLP's functions are evaluated: one of :data:`~.solvers.COMPILE_MODES`.
    """
    return CollocationSolver(problem, scheme, n_intervals, ipopt, time_limit, solver=solver,
                             compile=compile).solve(guess)


def _result(cs: CollocationSolver, sol, error, w0, cpu_s, wall_s) -> CollocationResult:
    problem, tr, solver = cs.problem, cs.transcription, cs._solver
    opts = dict(cs.options, **cs.solver_choice.options)
    build_s = cs.build_s
    scheme = tr.scheme
    stats = solver.stats()
    ret = str(stats.get("return_status", "unknown"))
    if not cs.solver_choice.is_ipopt and "unified_return_status" in stats:
        ret = f"{ret} ({stats['unified_return_status']})"
    iters = int(stats.get("iter_count", -1))
    if error is not None:
        status, message = "failed", error
    elif ret in _OK_STATUSES or (not cs.solver_choice.is_ipopt and stats.get("success")):
        status, message = "ok", ret
    elif ret in _TIMEOUT_STATUSES:
        status, message = "timeout", f"{cs.solver_choice.name} stopped: {ret}"
    else:
        status, message = "not_converged", f"{cs.solver_choice.name} stopped: {ret}"
    if sol is not None:
        wv = np.asarray(sol["x"]).ravel()
        lam_g = np.asarray(sol["lam_g"]).ravel()
        lam_x = np.asarray(sol["lam_x"]).ravel()
        f = float(sol["f"])
    else:
        wv, lam_g, lam_x, f = w0, np.full(tr.lbg.size, np.nan), np.full(w0.size, np.nan), math.nan
    parts = tr.unpack(wv)
    m = tr.mats
    tf = float(parts["tf"][0]) if "tf" in parts else problem.tf
    h = (tf - problem.t0) / tr.n_intervals
    if "XD" in parts:
        XD = parts["XD"]
    else:
        XE = parts["X"] @ np.asarray(ca.densify(m.Ex))
        UE = parts["U"] @ np.asarray(ca.densify(m.Eu))
        P = point_data(problem, tr.n_intervals, m)
        XD = np.asarray(problem.dynamics.map(m.n_eval)(XE, UE, P))
    mult = tr.unpack(lam_g, "g")
    mult["states"] = tr.unpack(lam_x)["X"]
    return CollocationResult(
        problem=problem.name, scheme=scheme, n_intervals=tr.n_intervals, status=status,
        success=status == "ok", return_status=ret, message=message, iterations=iters,
        objective=f, cpu_s=cpu_s, wall_s=wall_s, build_s=build_s,
        linear_solver=str(opts.get("linear_solver")) if cs.solver_choice.is_ipopt else "",
        n_variables=int(tr.lbw.size), solver=cs.solver_choice.name, compile=cs.compile, compile_s=cs.compile_s,
        layout=tr.layout,
        n_free_variables=int(np.sum(cs.lbw < cs.ubw)),
        n_constraints=int(tr.lbg.size), nnz_jacobian=_nnz(solver, "nlp_jac_g", 1),
        nnz_hessian=_nnz(solver, "nlp_hess_l", 0), h=h, tf=tf,
        tx=problem.t0 + h * m.tx, X=parts["X"], tu=problem.t0 + h * m.tu, U=parts["U"],
        teval=problem.t0 + h * m.teval, XD=XD, w=wv, lam_g=lam_g, lam_x=lam_x, multipliers=mult,
        timing={k: float(v) for k, v in stats.items() if k.startswith("t_proc_") or k.startswith("t_wall_")})
