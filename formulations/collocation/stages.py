"""The stage-ordered transcription: the NLP in the shape FATROP's structure detection reads.

FATROP (CasADi's ``fatrop`` plugin with ``structure_detection="auto"``) exploits an optimal
control problem's stage structure with a Riccati recursion when the NLP is written stage by
stage: the variables ``x_0, u_0, x_1, u_1, ..., x_N`` in that order, each stage's
constraints after its gap-closing constraint ``x_{k+1} = F_k(x_k, u_k)``, and no
constraint coupling two stages other than those. :func:`transcribe` (:mod:`.transcribe`)
orders ``w`` by kind and writes the defects implicitly in the next node, so FATROP can only
run it as one dense stage (generic mode). This module writes the same NLP in stage order.

**Which schemes.** One-step schemes with one collocation point per interval and defect
``x_{k+1} - x_k = h xd_k``, evaluated at ``x_k + c (x_{k+1} - x_k)`` with interval k's
control: ``backward_euler`` (c = 1, the control at node k + 1) and ``midpoint`` (c = 1/2,
paper 000's eq. 18 with a control per interval). The state derivative at the point
becomes a stage control ``v_k``; the gap is ``x_{k+1} = x_k + h v_k``, and the point's
state is ``x_k + c h v_k``, so the implicit residual (or, for the explicit form,
``v_k - F(x, u)``) and the path constraints are constraints of stage k alone. At a
feasible point this is the by-kind NLP with ``x_{k+1}`` substituted from its defect: the
same optimum, objective and trajectories (measured: ``tests/test_solvers.py``). The
schemes with two or more points per interval (trapezoidal, Hermite-Simpson, LGR) couple
a point to the next node's derivative and are refused with their names.

**What couples the ends.** A boundary ``b(x_0, x_N)`` (paper 000's gait: left-right
symmetry and the forward translation) and a free final time (every interval's h) are not
stage-wise; each stage carries copies of them as states that its gap passes on unchanged
(``c_{k+1} = c_k``), fixed to ``x_0`` by a constraint of stage 0, so that the boundary
becomes a constraint of the last stage and h a function of stage k's own copy of t_f.
On paper 000's gait (66 states) the copies double each stage's states.

Layout of ``w``: per stage k < N ``[x_k, c_k, u_k, v_k]``, then ``[x_N, c_N]`` with
``c = [x_0 copy (when there is a boundary), t_f copy (when free)]``. Of ``g``: per stage
``[gap (x, then c), stage 0 only: c_0 - x_0, residual (or the explicit dynamics), path]``
then the boundary. :meth:`StageTranscription.index` gives each block's indices, so a
result reads the same ``X``, ``U``, ``XD`` as from the by-kind layout.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .nlp import TranscribedNlp, expanded, point_data
from .problem import OptimalControlProblem
from .schemes import SCHEMES, SchemeMatrices, get_scheme


def one_step_fraction(m: SchemeMatrices, n_intervals: int) -> float | None:
    """c of a one-step scheme (its point at x_k + c (x_{k+1} - x_k), defect x_{k+1} - x_k =
    h xd_k, interval k's control), read from its matrices; None for any other scheme."""
    N = n_intervals
    if not (m.n_xnodes == N + 1 and m.n_eval == N and m.n_def == N and m.n_unodes == N):
        return None
    A, B = np.asarray(ca.densify(m.A)), np.asarray(ca.densify(m.B))
    Ex, Eu = np.asarray(ca.densify(m.Ex)), np.asarray(ca.densify(m.Eu))
    diff = np.zeros((N + 1, N))
    diff[np.arange(N), np.arange(N)], diff[np.arange(1, N + 1), np.arange(N)] = -1.0, 1.0
    if not (np.array_equal(A, diff) and np.array_equal(B, np.eye(N)) and np.array_equal(Eu, np.eye(N))):
        return None
    c = float(Ex[1, 0])
    expect = np.zeros((N + 1, N))
    expect[np.arange(N), np.arange(N)], expect[np.arange(1, N + 1), np.arange(N)] = 1.0 - c, c
    return c if np.allclose(Ex, expect, rtol=0, atol=1e-15) else None


@functools.lru_cache(maxsize=None)
def stage_schemes() -> tuple[str, ...]:
    """The schemes :func:`transcribe_stages` takes (one-step ones, see the module docstring)."""
    return tuple(n for n in SCHEMES if one_step_fraction(get_scheme(n).matrices(2), 2) is not None)


@dataclass(frozen=True, eq=False)
class StageTranscription(TranscribedNlp):
    """A problem transcribed in stage order on one mesh (layout in the module docstring);
    ``indices`` holds each block's positions."""

    indices: dict
    layout = "stages"

    def blocks(self, which: str = "w") -> tuple:
        return tuple(self.indices[which])

    def index(self, name: str, which: str = "w") -> np.ndarray:
        return self.indices[which][name]

    def pack(self, blocks: dict) -> np.ndarray:
        """``w`` from the by-kind blocks (``X``, ``U``, ``XD``, ``tf``); the copies from them."""
        w = np.zeros(self.lbw.size)
        for name in ("X", "U", "XD"):
            w[self.indices["w"][name]] = blocks[name]
        if "X0" in self.indices["w"]:
            w[self.indices["w"]["X0"]] = np.asarray(blocks["X"])[:, :1]
        if "tf" in self.indices["w"]:
            w[self.indices["w"]["tf"]] = float(np.ravel(blocks["tf"])[0])
        return w


def transcribe_stages(problem: OptimalControlProblem, scheme: str = "midpoint",
                      n_intervals: int = 50) -> StageTranscription:
    """The NLP of ``problem`` in stage order (module docstring); a ValueError naming the
    schemes it takes for any other ``scheme``."""
    if not isinstance(n_intervals, (int, np.integer)) or n_intervals < 1:
        raise ValueError(f"n_intervals must be a positive integer, got {n_intervals!r}")
    N = int(n_intervals)
    m = get_scheme(scheme).matrices(N)
    c = one_step_fraction(m, N)
    if c is None:
        raise ValueError(f"the stage-ordered transcription (FATROP's structure) takes the one-step "
                         f"schemes {', '.join(stage_schemes())}; {scheme!r} couples a collocation point "
                         f"to the next node's derivative: use solver 'fatrop' (generic mode) or IPOPT")
    nx, nu, npth = problem.n_states, problem.n_controls, problem.n_path
    implicit = problem.form == "implicit"
    free_time = problem.free_final_time is not None
    has_b = problem.boundary is not None
    nc = (nx if has_b else 0) + (1 if free_time else 0)
    dyn = expanded(problem.dynamics)
    L = expanded(problem.integrand)
    path = expanded(problem.path) if npth else None
    P = np.asarray(point_data(problem, N, m))

    X = [ca.MX.sym(f"x{k}", nx) for k in range(N + 1)]
    C = [ca.MX.sym(f"c{k}", nc) for k in range(N + 1)]
    U = [ca.MX.sym(f"u{k}", nu) for k in range(N)]
    V = [ca.MX.sym(f"v{k}", nx) for k in range(N)]
    w, lbw, ubw, g, lbg, ubg = [], [], [], [], [], []
    iw = {"X": np.zeros((nx, N + 1), int), "U": np.zeros((nu, N), int), "XD": np.zeros((nx, N), int)}
    if has_b:
        iw["X0"] = np.zeros((nx, N + 1), int)
    if free_time:
        iw["tf"] = np.zeros(N + 1, int)
    ig = {"defects": np.zeros((nx, N), int), "residual" if implicit else "dynamics": np.zeros((nx, N), int)}
    if npth:
        ig["path"] = np.zeros((npth, N), int)
    nw = ng = 0

    def add_w(sym, lo, hi):
        nonlocal nw
        w.append(sym); lbw.append(np.asarray(lo, float)); ubw.append(np.asarray(hi, float))
        nw += sym.numel()
        return np.arange(nw - sym.numel(), nw)

    def add_g(expr, lo, hi):
        nonlocal ng
        g.append(expr); lbg.append(np.broadcast_to(np.asarray(lo, float), expr.shape[:1]).copy())
        ubg.append(np.broadcast_to(np.asarray(hi, float), expr.shape[:1]).copy())
        ng += expr.numel()
        return np.arange(ng - expr.numel(), ng)

    def state_bounds(k):
        lo, hi = problem.state_lower.copy(), problem.state_upper.copy()
        if k == 0:
            lo, hi = np.maximum(lo, problem.initial_lower), np.minimum(hi, problem.initial_upper)
        if k == N:
            lo, hi = np.maximum(lo, problem.final_lower), np.minimum(hi, problem.final_upper)
        return lo, hi

    copy_lo = np.r_[np.full(nx if has_b else 0, -np.inf), [problem.free_final_time[0]] if free_time else []]
    copy_hi = np.r_[np.full(nx if has_b else 0, np.inf), [problem.free_final_time[1]] if free_time else []]
    J = 0
    for k in range(N + 1):
        iw["X"][:, k] = add_w(X[k], *state_bounds(k))
        idx = add_w(C[k], copy_lo, copy_hi) if nc else np.zeros(0, int)
        if has_b:
            iw["X0"][:, k] = idx[:nx]
        if free_time:
            iw["tf"][k] = idx[-1]
        if k == N:
            break
        iw["U"][:, k] = add_w(U[k], problem.control_lower, problem.control_upper)
        iw["XD"][:, k] = add_w(V[k], np.full(nx, -np.inf), np.full(nx, np.inf))
        tf = C[k][-1] if free_time else problem.tf
        h = (tf - problem.t0) / N
        ig["defects"][:, k] = add_g(X[k + 1] - X[k] - h * V[k], 0.0, 0.0)
        if nc:
            add_g(C[k + 1] - C[k], 0.0, 0.0)
        if k == 0 and has_b:
            add_g(C[0][:nx] - X[0], 0.0, 0.0)
        xe, p = X[k] + c * h * V[k], ca.DM(P[:, k])
        if implicit:
            ig["residual"][:, k] = add_g(dyn(xe, V[k], U[k], p), 0.0, 0.0)
        else:
            ig["dynamics"][:, k] = add_g(V[k] - dyn(xe, U[k], p), 0.0, 0.0)
        if npth:
            ig["path"][:, k] = add_g(path(xe, U[k], p), problem.path_lower, problem.path_upper)
        J = J + (float(m.w[k]) / N if problem.average_cost else h * float(m.w[k])) * L(xe, U[k], p)
    if has_b:
        ends = (C[N][:nx], X[N]) + ((C[N][-1] if free_time else problem.tf,) if problem.boundary_takes_time else ())
        ig["boundary"] = add_g(problem.boundary(*ends), problem.boundary_lower, problem.boundary_upper)
    if problem.terminal_cost is not None:
        J = J + problem.terminal_cost(X[N], C[N][-1] if free_time else problem.tf)
    nlp = {"x": ca.vertcat(*w), "f": J, "g": ca.vertcat(*g)}
    return StageTranscription(problem, scheme, N, m, nlp, np.concatenate(lbw), np.concatenate(ubw),
                              np.concatenate(lbg), np.concatenate(ubg), {"w": iw, "g": ig})
