"""The Newton iteration and the linear algebra shared by the implicit methods (VM backend).

Linear solvers (``linear_solver``):

- ``dense``: scipy's ``lu_factor``/``lu_solve`` (LAPACK getrf/getrs), the same routines
  the compiled driver calls through ``scipy.linalg.cython_lapack``, so both backends
  factorise identically;
- ``sparse``: scipy's SuperLU (``splu``) here; CasADi's sparse QR in the compiled driver.

``auto`` chooses by size, dense up to :data:`DENSE_MAX_STATES` states (the crossover the
scaling study measures).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla


LINEAR_SOLVERS = ("auto", "dense", "sparse")
#: Largest system for which ``auto`` picks the dense LU (see the scaling study).
DENSE_MAX_STATES = 60


def resolve_linear_solver(linear_solver: str | None, n: int) -> str:
    """``dense`` or ``sparse`` for a system of n states (``auto``/None: by size)."""
    if linear_solver in (None, "auto"):
        return "dense" if n <= DENSE_MAX_STATES else "sparse"
    if linear_solver not in LINEAR_SOLVERS:
        raise ValueError(f"unknown linear solver {linear_solver!r}; valid: {', '.join(LINEAR_SOLVERS)}")
    return linear_solver


class SingularMatrix(np.linalg.LinAlgError):
    """An iteration matrix with a zero pivot or non-finite factors."""


def lu_factor(G: np.ndarray):
    """LU factors of G; :class:`SingularMatrix` on a zero or non-finite pivot (non-finite
    entries elsewhere reach the solution, and the step is then unstable)."""
    lu, piv = sla.lu_factor(G, check_finite=False)
    d = np.diag(lu)
    if not np.all(np.isfinite(d)) or np.any(d == 0):
        raise SingularMatrix("singular iteration matrix")
    return lu, piv


def lu_solve(factors, b: np.ndarray) -> np.ndarray:
    if isinstance(factors, tuple):
        return sla.lu_solve(factors, b, check_finite=False)
    return factors.solve(b)


def factorize(G: np.ndarray, linear_solver: str = "dense"):
    """Factors of G for :func:`lu_solve`: dense LU, or SuperLU for ``sparse``."""
    if linear_solver == "dense":
        return lu_factor(G)
    import scipy.sparse.linalg as spla
    from scipy import sparse

    try:
        lu = spla.splu(sparse.csc_matrix(G))
    except RuntimeError as exc:  # "Factor is exactly singular"
        raise SingularMatrix(str(exc)) from None
    d = lu.U.diagonal()
    if not np.all(np.isfinite(d)) or np.any(d == 0):
        raise SingularMatrix("singular iteration matrix")
    return lu


@dataclass(frozen=True)
class NewtonSettings:
    """Newton's stopping rule: max |scale dK| / (1 + |X|) < ``tol`` within ``max_iterations``."""

    tol: float = 1e-10
    max_iterations: int = 20


def newton_stage(form, base, K0, u, cx, scale, settings: NewtonSettings, counters,
                 linear_solver: str = "dense"):
    """Solve f(base + cx K, K, u) = 0 for the stage derivative K by Newton's method.

    The iteration matrix is cx df/dx + df/dxdot (from the form's Jacobians), refactorised
    every iteration (full Newton, as paper 000 eq. 15); the increment test is on the stage value,
    max |scale dK| / (1 + |X|). Returns (K, status) with status ``ok``,
    ``newton_not_converged``, ``singular`` or ``unstable`` (non-finite iterate).
    """
    K = np.array(K0, float)
    for _ in range(settings.max_iterations):
        X = base + cx * K
        f, A, B, _ = form.residual_jacobians(X, K, u)
        G = cx * A + B
        counters.jacobians += 1
        counters.newton_iterations += 1
        counters.factorizations += 1
        try:
            factors = factorize(G, linear_solver)
        except (SingularMatrix, ValueError):
            return K, "singular"
        dK = lu_solve(factors, -f)
        counters.linear_solves += 1
        K = K + dK
        if not np.all(np.isfinite(K)):
            return K, "unstable"
        if np.max(np.abs(scale * dK) / (1.0 + np.abs(base + cx * K))) < settings.tol:
            return K, "ok"
    return K, "newton_not_converged"
