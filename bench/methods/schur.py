"""Block elimination of the muscle states: the ``schur`` linear solver.

The iteration matrix G = c_x df/dx + c_xdot df/dxdot of a problem's implicit form
(states x = [q, v, s]: coordinates, their velocities, the muscles' states) has three
structures a general sparse solver does not see (``formulations.forms.builders.build_implicit``):

- the q rows are q' - v = 0: G_qq is diagonal and G_qs = 0;
- each muscle's residual involves only its own states: G_ss is block diagonal, one block
  per muscle (1 or 2 states);
- the coupling to the skeleton goes through the few coordinates each path spans.

So the muscle states are eliminated first (each block inverted alone), then the
coordinates (a diagonal), leaving one dense system in the velocities (n_dof unknowns)
for LAPACK's LU:

    H = [G_vq, G_vv] - G_vs G_ss^-1 [G_sq, G_sv]
    S = H_v - H_q G_qq^-1 G_qv
    solve:  w = G_ss^-1 b_s;  S v = b_v - G_vs w - H_q G_qq^-1 b_q;
            q = G_qq^-1 (b_q - G_qv v);  s = w - G_ss^-1 [G_sq, G_sv] [q; v].

The cost is O(n_dof^3) for S plus a few operations per non-zero of the couplings, where
a general LU or QR of G pays for the fill the dense mass-matrix rows spread into the
muscle columns. This is Schur-complement elimination (static condensation) of a
block-structured system; the structure is the one paper 000 (van den Bogert et al. 2011,
Fig. 3 and section 2.5) shows in its Jacobians: the muscle-skeleton coupling "only
produces non-zero Jacobian elements when the muscle actually crosses the joint".

:func:`schur_structure` checks a form's pattern and returns the index lists the C
driver (``driver.c``) and the VM (:class:`SchurFactors`) both use; a form without this
structure (a user's implicit expressions) raises :class:`SchurUnavailable`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .lu import SingularMatrix, lu_factor, lu_solve


class SchurUnavailable(ValueError):
    """The form's iteration matrix does not have the structure the ``schur`` solver needs."""


@dataclass(frozen=True)
class SchurStructure:
    """Where G's non-zeros go (positions ``*_pos`` index G's non-zeros in CasADi's
    column-major order). Columns of H are [q, v] (0 .. 2 n_dof); block-local rows and
    columns count from the block's first state."""

    n_dof: int
    blocks: tuple            # (start, size) of each muscle block, in state order
    D_pos: np.ndarray        # G_qq diagonal
    qv: np.ndarray           # rows (q index, v index, pos) of G_qv
    h: np.ndarray            # (v row, column of [q, v], pos) of G_vq and G_vv
    ss: np.ndarray           # (block, local row, local col, pos)
    sx: np.ndarray           # (block, local row, column of [q, v], pos)
    vs: np.ndarray           # (block, v row, local col, pos)


def schur_structure(form, pattern) -> SchurStructure:
    """The :class:`SchurStructure` of ``form``'s iteration matrix ``pattern`` (a
    ``casadi.Sparsity``), or :class:`SchurUnavailable` saying what is missing."""
    problem = getattr(form, "problem", None)
    if problem is None or not hasattr(problem, "muscle_state_slices"):
        raise SchurUnavailable(f"{form.name}: the schur solver needs a problem's implicit form "
                               f"(states [q, v, muscle states]); this form has no problem")
    n = problem.n_dof
    N = form.n_states
    blocks = tuple((sl.start, sl.stop - sl.start) for sl in problem.muscle_state_slices())
    if sum(b for _, b in blocks) != N - 2 * n or (blocks and blocks[0][0] != 2 * n):
        raise SchurUnavailable(f"{form.name}: the muscle states do not follow q and v")
    block_of = np.full(N, -1)
    for k, (s, b) in enumerate(blocks):
        block_of[s:s + b] = k
    rows, cols = pattern.get_triplet()
    D = np.full(n, -1)
    qv, h, ss, sx, vs = [], [], [], [], []
    for pos, (r, c) in enumerate(zip(rows, cols)):
        r, c = int(r), int(c)
        if r < n:                                   # q rows
            if c == r:
                D[r] = pos
            elif n <= c < 2 * n:
                qv.append((r, c - n, pos))
            else:
                raise SchurUnavailable(f"{form.name}: row {r} (a coordinate's) has an entry in column {c}: "
                                       f"G_qq must be diagonal and G_qs zero")
        elif r < 2 * n:                             # v rows
            if c < 2 * n:
                h.append((r - n, c, pos))
            else:
                k = block_of[c]
                vs.append((k, r - n, c - blocks[k][0], pos))
        else:                                       # muscle rows
            k = block_of[r]
            if c < 2 * n:
                sx.append((k, r - blocks[k][0], c, pos))
            elif block_of[c] == k:
                ss.append((k, r - blocks[k][0], c - blocks[k][0], pos))
            else:
                raise SchurUnavailable(f"{form.name}: muscle states {r} and {c} of different muscles couple: "
                                       f"G_ss must be block diagonal")
    if np.any(D < 0):
        raise SchurUnavailable(f"{form.name}: coordinate rows {np.where(D < 0)[0].tolist()} have no diagonal")
    arr = lambda v, k: np.array(v, dtype=np.intc).reshape(-1, k)  # noqa: E731
    return SchurStructure(n, blocks, D.astype(np.intc), arr(qv, 3), arr(h, 3), arr(ss, 4), arr(sx, 4), arr(vs, 4))


class SchurFactors:
    """The factorisation of G by block elimination (VM backend; same steps as driver.c).

    ``G`` is dense here (the VM's iteration matrices are); the structure gives where each
    block sits. Raises :class:`~bench.methods.lu.SingularMatrix` on a zero or
    non-finite pivot."""

    def __init__(self, st: SchurStructure, G: np.ndarray):
        n, self.st = st.n_dof, st
        q, v = slice(0, n), slice(n, 2 * n)
        self.D = np.diag(G)[:n].copy()
        if np.any(self.D == 0) or not np.all(np.isfinite(self.D)):
            raise SingularMatrix("singular iteration matrix (a coordinate row)")
        H = G[v, :2 * n].copy()
        self.blocks = []
        for s, b in st.blocks:
            Gss = G[s:s + b, s:s + b]
            try:
                inv = np.linalg.inv(Gss)
            except np.linalg.LinAlgError:
                raise SingularMatrix("singular iteration matrix (a muscle block)") from None
            if not np.all(np.isfinite(inv)):
                raise SingularMatrix("singular iteration matrix (a muscle block)")
            T = inv @ G[s:s + b, :2 * n]
            H -= G[v, s:s + b] @ T
            self.blocks.append((s, b, inv, T, G[v, s:s + b].copy()))
        self.Hq = H[:, q]
        self.Gqv = G[q, v].copy()
        self.S = lu_factor(H[:, v] - (self.Hq / self.D) @ self.Gqv)

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        n = self.st.n_dof
        x = np.array(rhs, float)
        r = x[n:2 * n].copy()
        for s, b, inv, _, Gvs in self.blocks:
            x[s:s + b] = inv @ x[s:s + b]
            r -= Gvs @ x[s:s + b]
        r -= self.Hq @ (x[:n] / self.D)
        x[n:2 * n] = lu_solve(self.S, r)
        x[:n] = (x[:n] - self.Gqv @ x[n:2 * n]) / self.D
        for s, b, _, T, _ in self.blocks:
            x[s:s + b] -= T @ x[:2 * n]
        return x


def form_schur_structure(form) -> SchurStructure:
    """The :class:`SchurStructure` of ``form``'s iteration matrix (worked out once per form)."""
    st = getattr(form, "_schur_structure", None)
    if st is None:
        st = schur_structure(form, form.newton.sparsity_out(1))
        object.__setattr__(form, "_schur_structure", st)  # a derived cache on the frozen form
    return st
