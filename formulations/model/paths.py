"""A muscle path's length and its first and second derivatives, from its structure.

The implicit form's Jacobian needs, per muscle, the path length L(q), its gradient g =
dL/dq (the moment arms are -g) and its Hessian H (the velocity V = g . qd moves with q by
H qd, and the torque -g F by -H F). Generic AD of the whole residual (CasADi's
``jacobian`` through every muscle at once) rebuilds these for every colour of the Jacobian
and made most of the full-size kernels' code (myohand: 187 000 of its instructions).

:class:`PolynomialPath` is the structure every fitted path here has (MJCF imports,
:mod:`formulations.mjcf_import.importer`; DAS3's ``musclepoly.txt``): a polynomial in the
coordinates it spans, scaled z_c = (q_c - centre_c) / half_width_c. Its monomials z^e are
built once, each from a lower one by one multiplication, and L, every g_c and every H_cd
are dot products of constant coefficient vectors with them: g_c's are the coefficients
c_e e_c / w_c on the monomials z^(e - u_c), H_cd's c_e e_c (e_d - delta_cd) / (w_c w_d) on
z^(e - u_c - u_d), so the derivatives use only the monomials of lower degree (a degree-4
path in 6 coordinates: 210 terms for L, 84 for each g_c, 28 for each H_cd) and no power or
AD sweep at all. Sums are pairwise (a balanced tree: independent chains the CPU can
overlap, rather than one chain of 210 dependent additions).

:func:`path_derivatives` gives the same four quantities for any :class:`MusclePath`
(a polynomial through the above, any other length expression by AD of that one muscle's
length in its own few coordinates).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as ca


def pairwise_sum(terms):
    """The sum of ``terms`` as a balanced tree (0 for none)."""
    terms = list(terms)
    if not terms:
        return 0
    while len(terms) > 1:
        nxt = [terms[i] + terms[i + 1] for i in range(0, len(terms) - 1, 2)]
        if len(terms) % 2:
            nxt.append(terms[-1])
        terms = nxt
    return terms[0]


def _linear(coefficients: dict, monomial):
    """sum c_e z^e over ``coefficients`` (exponent tuple -> constant), zeros skipped."""
    return pairwise_sum(c * monomial(e) if any(e) else c for e, c in coefficients.items() if c != 0.0)


@dataclass(frozen=True)
class PolynomialPath:
    """L(q) = sum_e c_e prod_c z_c^e_c, z_c = (q[coordinates[c]] - centre[c]) / half_width[c].

    Attributes
    ----------
    coordinates : tuple of int
        The coordinates the path spans (indices into q).
    exponents : tuple of tuple of int
        One exponent per spanned coordinate, per term.
    coefficients : tuple of float
        m.
    centre, half_width : tuple of float, optional
        Scaling of each spanned coordinate (default 0 and 1: the polynomial in q itself).
    """

    coordinates: tuple
    exponents: tuple
    coefficients: tuple
    centre: tuple = ()
    half_width: tuple = ()

    def __post_init__(self):
        k = len(self.coordinates)
        if not self.centre:
            object.__setattr__(self, "centre", (0.0,) * k)
        if not self.half_width:
            object.__setattr__(self, "half_width", (1.0,) * k)
        if len(self.exponents) != len(self.coefficients):
            raise ValueError(f"PolynomialPath: {len(self.exponents)} exponent rows for "
                             f"{len(self.coefficients)} coefficients")
        bad = [e for e in self.exponents if len(e) != k or any(int(p) != p or p < 0 for p in e)]
        if bad:
            raise ValueError(f"PolynomialPath: exponents must be {k} non-negative integers per term "
                             f"(one per coordinate {self.coordinates}), got {bad[0]!r}")
        if len(self.centre) != k or len(self.half_width) != k or any(w == 0 for w in self.half_width):
            raise ValueError(f"PolynomialPath: centre and half_width need {k} entries, half widths non-zero")

    # -- coefficient vectors of L, g_c, H_cd on the monomials (constants, computed once) ----
    @cached_property
    def _tables(self):
        k = len(self.coordinates)
        w = self.half_width
        unit = [tuple(int(i == c) for i in range(k)) for c in range(k)]

        def sub(e, u):
            return tuple(a - b for a, b in zip(e, u))

        value, grad, hess = {}, [dict() for _ in range(k)], [[dict() for _ in range(k)] for _ in range(k)]
        for e, c in zip(self.exponents, self.coefficients):
            e = tuple(int(p) for p in e)
            value[e] = value.get(e, 0.0) + float(c)
            for i in range(k):
                if e[i] == 0:
                    continue
                ei = sub(e, unit[i])
                grad[i][ei] = grad[i].get(ei, 0.0) + float(c) * e[i] / w[i]
                for j in range(i, k):
                    if ei[j] == 0:
                        continue
                    eij = sub(ei, unit[j])
                    hess[i][j][eij] = hess[i][j].get(eij, 0.0) + float(c) * e[i] * ei[j] / (w[i] * w[j])
        return value, grad, hess

    def _monomials(self, q):
        """z^e -> expression, each built from z^(e - u_c) by one multiplication (memoised)."""
        z = [(q[c] - m) / w for c, m, w in zip(self.coordinates, self.centre, self.half_width)]
        memo = {}

        def monomial(e):
            if e not in memo:
                c = next(i for i, p in enumerate(e) if p)
                lower = tuple(p - (i == c) for i, p in enumerate(e))
                memo[e] = z[c] if not any(lower) else monomial(lower) * z[c]
            return memo[e]
        return monomial

    def length(self, q):
        """L(q), m (CasADi expressions or numbers)."""
        return _linear(self._tables[0], self._monomials(q))

    def derivatives(self, q, hessian: bool = True):
        """(L, g, H): the length, its gradient over ``coordinates`` (list) and its Hessian
        (list of lists, symmetric; None without ``hessian``), from one set of monomials."""
        value, grad, hess = self._tables
        monomial = self._monomials(q)
        k = len(self.coordinates)
        g = [_linear(grad[i], monomial) for i in range(k)]
        H = None
        if hessian:
            H = [[None] * k for _ in range(k)]
            for i in range(k):
                for j in range(i, k):
                    H[i][j] = H[j][i] = _linear(hess[i][j], monomial)
        return _linear(value, monomial), g, H


@dataclass(frozen=True)
class PathDerivatives:
    """One muscle's path at q: what the forms and their Jacobians need.

    Attributes
    ----------
    coordinates : tuple of int
        The coordinates L depends on; every other entry of g, H, arms is zero.
    length : expression
    gradient : list of expressions, dL/dq_c
    hessian : list of lists, d2L/dq_c dq_d (None when not asked for)
    arms : list of expressions
        Moment arms about ``coordinates`` (-gradient unless the path gives its own).
    arm_jacobian : list of lists, d arms_c / dq_d (None with ``hessian``)
    """

    coordinates: tuple
    length: object
    gradient: list
    hessian: list | None
    arms: list
    arm_jacobian: list | None

    def velocity(self, qd):
        """V = g . qd, the path's lengthening rate at rates ``qd`` (all coordinates)."""
        return pairwise_sum([g * qd[c] for c, g in zip(self.coordinates, self.gradient)])

    def hessian_times(self, qd) -> list:
        """H qd over ``coordinates``: how the velocity moves with each coordinate."""
        return [pairwise_sum([h * qd[c] for h, c in zip(row, self.coordinates)]) for row in self.hessian]


def path_derivatives(path, q, n_dof: int, hessian: bool = True) -> PathDerivatives:
    """:class:`PathDerivatives` of a :class:`~formulations.model.problem.MusclePath` at SX q
    (``hessian``: also the second derivatives, which only the Jacobians need)."""
    poly = getattr(path, "polynomial", None)
    if poly is not None and path.moment_arms is None:
        L, g, H = poly.derivatives(q, hessian)
        k = len(g)
        return PathDerivatives(tuple(poly.coordinates), L, g, H, [-gi for gi in g],
                               [[-H[i][j] for j in range(k)] for i in range(k)] if hessian else None)
    # Any other path: AD of this muscle's length alone, in the coordinates it depends on.
    qs = ca.SX.sym("q", n_dof)
    L = path.length(qs)
    arms_full = path.arms(qs, n_dof)
    used = ca.vertcat(L, arms_full)
    cols = tuple(i for i in range(n_dof) if ca.depends_on(used, qs[i]))
    qc = ca.vertcat(*[qs[i] for i in cols]) if cols else ca.SX(0, 1)
    g = ca.jacobian(L, qc)
    arms = ca.vertcat(*[arms_full[i] for i in cols]) if cols else ca.SX(0, 1)
    outs = [L, g.T, arms] + ([ca.jacobian(g.T, qc), ca.jacobian(arms, qc)] if hessian else [])
    vals = ca.Function("path", [qs], outs)(q)
    k = len(cols)
    square = [[[M[i, j] for j in range(k)] for i in range(k)] for M in vals[3:]] or [None, None]
    return PathDerivatives(cols, vals[0], [vals[1][i] for i in range(k)], square[0],
                           [vals[2][i] for i in range(k)], square[1])
