"""Collocation schemes as linear maps, one registry.

Every scheme is described, for a mesh of ``N`` equal intervals of length h, by

- its **state nodes** (times of the state variables X, n_states x n_xnodes) and
  **control nodes** (times of U, n_controls x n_unodes);
- its **collocation points**, where dynamics, path constraints and the cost integrand
  are evaluated, at states ``X @ Ex`` and controls ``U @ Eu`` (sparse matrices
  n_xnodes x n_eval and n_unodes x n_eval);
- its **defects**: ``X @ A - h * XD @ B = 0`` (A: n_xnodes x n_def, B: n_eval x n_def),
  where XD are the state derivatives at the collocation points (the explicit dynamics'
  value, or free variables tied to the implicit residual);
- its **quadrature weights** ``w`` (per unit h) at the collocation points.

The schemes (h = mesh interval, i = interval index):

``trapezoidal``
    nodes = mesh points (controls too); x_{i+1} - x_i = h/2 (f_i + f_{i+1}); order 2.
``backward_euler``
    nodes = mesh points, controls at mesh points 1..N; x_{i+1} - x_i = h f_{i+1}; order 1.
``midpoint``
    paper 000 eq. 18: the dynamics at ((x_i + x_{i+1})/2, (x_{i+1} - x_i)/h, u_i) with one
    control per interval (piecewise-constant controls: eq. 18's average (u_i + u_{i+1})/2
    leaves the alternating control pattern invisible to cost and constraints, a null
    space the NLP solver cannot resolve); order 2.
``hermite_simpson``
    nodes = mesh points and interval midpoints (controls too), separated form:
    x_c = (x_i + x_{i+1})/2 + h/8 (f_i - f_{i+1}),
    x_{i+1} - x_i = h/6 (f_i + 4 f_c + f_{i+1}); Simpson quadrature; order 4 (states).
``lgr3``
    Legendre-Gauss-Radau collocation with 3 points per interval as GPOPS-II (paper 001):
    the flipped-Radau points tau = 0, (6 - sqrt(6))/10, (6 + sqrt(6))/10 of each interval
    plus the interval end as state support points (a cubic), collocation at the three
    Radau points (not at the final mesh point, which has no control), Radau quadrature
    weights 1/9, (16 + sqrt(6))/36, (16 - sqrt(6))/36; order 5 at mesh points.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np


def _sparse(rows, cols, vals, n, m) -> ca.DM:
    if not len(rows):
        return ca.DM(n, m)
    return ca.DM.triplet([int(r) for r in rows], [int(c) for c in cols],
                         ca.DM([float(v) for v in vals]), n, m)


class _Triplets:
    def __init__(self):
        self.r, self.c, self.v = [], [], []

    def add(self, r, c, v):
        self.r.append(r)
        self.c.append(c)
        self.v.append(v)

    def dm(self, n, m) -> ca.DM:
        # Duplicate entries are summed, as a sparse assembly should.
        dense = np.zeros((n, m))
        np.add.at(dense, (np.array(self.r, dtype=int), np.array(self.c, dtype=int)),
                  np.array(self.v, dtype=float))
        rr, cc = np.nonzero(dense)
        return _sparse(rr, cc, dense[rr, cc], n, m)


@dataclass(frozen=True)
class SchemeMatrices:
    """The linear maps of one scheme on one mesh (see the module docstring).

    Times are in units of h after t0: ``tx`` (n_xnodes,), ``tu`` (n_unodes,),
    ``teval`` (n_eval,).
    """

    Ex: ca.DM
    Eu: ca.DM
    A: ca.DM
    B: ca.DM
    w: np.ndarray
    tx: np.ndarray
    tu: np.ndarray
    teval: np.ndarray

    @property
    def n_xnodes(self) -> int:
        return self.Ex.size1()

    @property
    def n_unodes(self) -> int:
        return self.Eu.size1()

    @property
    def n_eval(self) -> int:
        return self.Ex.size2()

    @property
    def n_def(self) -> int:
        return self.A.size2()


class Scheme:
    """Base of the collocation schemes: ``name``, ``order``, ``matrices(N)``."""

    name: str = ""
    order: int = 0
    description: str = ""

    def matrices(self, n_intervals: int) -> SchemeMatrices:  # pragma: no cover - abstract
        raise NotImplementedError


class Trapezoidal(Scheme):
    name, order = "trapezoidal", 2
    description = "trapezoidal rule on mesh points"

    def matrices(self, N):
        n = N + 1
        Ex = _Triplets(); A = _Triplets(); B = _Triplets()
        for j in range(n):
            Ex.add(j, j, 1.0)
        for i in range(N):
            A.add(i + 1, i, 1.0); A.add(i, i, -1.0)
            B.add(i, i, 0.5); B.add(i + 1, i, 0.5)
        w = np.ones(n); w[0] = w[-1] = 0.5
        t = np.arange(n, dtype=float)
        return SchemeMatrices(Ex.dm(n, n), Ex.dm(n, n), A.dm(n, N), B.dm(n, N), w, t, t, t)


class BackwardEuler(Scheme):
    name, order = "backward_euler", 1
    description = "backward Euler on mesh points (controls at points 1..N)"

    def matrices(self, N):
        n = N + 1
        Ex = _Triplets(); Eu = _Triplets(); A = _Triplets(); B = _Triplets()
        for i in range(N):
            Ex.add(i + 1, i, 1.0)
            Eu.add(i, i, 1.0)
            A.add(i + 1, i, 1.0); A.add(i, i, -1.0)
            B.add(i, i, 1.0)
        t = np.arange(n, dtype=float)
        return SchemeMatrices(Ex.dm(n, N), Eu.dm(N, N), A.dm(n, N), B.dm(N, N), np.ones(N), t,
                              t[1:], t[1:])


class Midpoint(Scheme):
    name, order = "midpoint", 2
    description = "implicit midpoint (paper 000 eq. 18), one control per interval"

    def matrices(self, N):
        n = N + 1
        Ex = _Triplets(); Eu = _Triplets(); A = _Triplets(); B = _Triplets()
        for i in range(N):
            Ex.add(i, i, 0.5); Ex.add(i + 1, i, 0.5)
            Eu.add(i, i, 1.0)
            A.add(i + 1, i, 1.0); A.add(i, i, -1.0)
            B.add(i, i, 1.0)
        t = np.arange(n, dtype=float)
        mid = t[:-1] + 0.5
        return SchemeMatrices(Ex.dm(n, N), Eu.dm(N, N), A.dm(n, N), B.dm(N, N), np.ones(N), t,
                              mid, mid)


class HermiteSimpson(Scheme):
    name, order = "hermite_simpson", 4
    description = "Hermite-Simpson, separated form (states and controls at interval midpoints)"

    def matrices(self, N):
        n = 2 * N + 1
        Ex = _Triplets(); A = _Triplets(); B = _Triplets()
        for j in range(n):
            Ex.add(j, j, 1.0)
        for i in range(N):
            k0, kc, k1 = 2 * i, 2 * i + 1, 2 * i + 2
            d = 2 * i  # interpolation defect
            A.add(kc, d, 1.0); A.add(k0, d, -0.5); A.add(k1, d, -0.5)
            B.add(k0, d, 1 / 8); B.add(k1, d, -1 / 8)
            d = 2 * i + 1  # Simpson defect
            A.add(k1, d, 1.0); A.add(k0, d, -1.0)
            B.add(k0, d, 1 / 6); B.add(kc, d, 4 / 6); B.add(k1, d, 1 / 6)
        w = np.zeros(n)
        for i in range(N):
            w[2 * i] += 1 / 6; w[2 * i + 1] += 4 / 6; w[2 * i + 2] += 1 / 6
        t = np.arange(n) / 2.0
        return SchemeMatrices(Ex.dm(n, n), Ex.dm(n, n), A.dm(n, 2 * N), B.dm(n, 2 * N), w, t, t, t)


#: Flipped Legendre-Gauss-Radau points on [0, 1] (3 points, left end included), the
#: roots of P_2 + P_3 on [-1, 1] mapped by (tau + 1)/2, and their quadrature weights.
LGR3_POINTS = np.array([0.0, (6 - math.sqrt(6)) / 10, (6 + math.sqrt(6)) / 10])
LGR3_WEIGHTS = np.array([1 / 9, (16 + math.sqrt(6)) / 36, (16 - math.sqrt(6)) / 36])


def lagrange_derivative_matrix(support: np.ndarray, at: np.ndarray) -> np.ndarray:
    """D[j, k] = l_k'(at_j) for the Lagrange basis on ``support``."""
    m = len(support)
    D = np.zeros((len(at), m))
    for k in range(m):
        others = np.delete(support, k)
        coeffs = np.poly(others) / np.prod(support[k] - others)
        D[:, k] = np.polyval(np.polyder(coeffs), at)
    return D


class LGR3(Scheme):
    name, order = "lgr3", 5
    description = "Legendre-Gauss-Radau, 3 points per interval (as GPOPS-II)"

    def matrices(self, N):
        n = 3 * N + 1
        support = np.append(LGR3_POINTS, 1.0)
        D = lagrange_derivative_matrix(support, LGR3_POINTS)  # (3, 4), per unit h
        Ex = _Triplets(); A = _Triplets(); B = _Triplets()
        for j in range(3 * N):
            Ex.add(j, j, 1.0)
        for i in range(N):
            for jj in range(3):
                d = 3 * i + jj
                for kk in range(4):
                    A.add(3 * i + kk, d, D[jj, kk])
                B.add(3 * i + jj, d, 1.0)
        w = np.tile(LGR3_WEIGHTS, N)
        tx = np.append((np.arange(N)[:, None] + LGR3_POINTS[None, :]).ravel(), float(N))
        return SchemeMatrices(Ex.dm(n, 3 * N), Ex.dm(3 * N, 3 * N), A.dm(n, 3 * N),
                              B.dm(3 * N, 3 * N), w, tx, tx[:-1], tx[:-1])


#: Collocation schemes by name.
SCHEMES: dict[str, Scheme] = {s.name: s for s in (Trapezoidal(), BackwardEuler(), Midpoint(),
                                                  HermiteSimpson(), LGR3())}


def get_scheme(name: str) -> Scheme:
    if name not in SCHEMES:
        raise ValueError(f"unknown transcription {name!r}; valid transcriptions: "
                         f"{', '.join(SCHEMES)}")
    return SCHEMES[name]
