"""The Newton iteration shared by the implicit methods (VM backend), and the factorisation
of its iteration matrix by the linear solver a run uses.

Linear solvers (``linear_solver``; the choice is :mod:`bench.methods.linear_solver`'s):

- ``dense``: LAPACK's LU through scipy (:mod:`bench.methods.lu`), as the compiled driver;
- ``sparse``: scipy's SuperLU here; CasADi's sparse QR in the compiled driver;
- ``schur``: block elimination of the muscle states, then of the coordinates, and a dense
  LU of the n_dof x n_dof system left in the velocities (:mod:`bench.methods.schur`; a
  problem's implicit form only).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .lu import SingularMatrix, lu_factor, lu_solve, sparse_lu_factor
from .schur import SchurFactors, form_schur_structure

__all__ = ["factorize", "NewtonSettings", "newton_stage", "SingularMatrix", "lu_solve"]


def factorize(G: np.ndarray, linear_solver: str = "dense", form=None):
    """Factors of G for :func:`lu_solve`: dense LU, SuperLU for ``sparse``, block
    elimination for ``schur`` (needs ``form``, whose iteration matrix G is)."""
    if linear_solver == "dense":
        return lu_factor(G)
    if linear_solver == "schur":
        return SchurFactors(form_schur_structure(form), G)
    return sparse_lu_factor(G)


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
            factors = factorize(G, linear_solver, form)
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
