"""LU factorisations of iteration matrices (dense: LAPACK through scipy; sparse: SuperLU).

The bottom of the implicit methods' linear algebra: :mod:`bench.methods.schur` (block
elimination) and :mod:`bench.methods.newton` build on it. Dense LU is scipy's
``lu_factor``/``lu_solve`` (LAPACK getrf/getrs), the routines the compiled driver calls
through ``scipy.linalg.cython_lapack``, so both backends factorise identically.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
import scipy.sparse.linalg as spla
from scipy import sparse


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


def sparse_lu_factor(G: np.ndarray):
    """SuperLU factors of G (scipy's ``splu``); :class:`SingularMatrix` as :func:`lu_factor`."""
    try:
        lu = spla.splu(sparse.csc_matrix(G))
    except RuntimeError as exc:  # "Factor is exactly singular"
        raise SingularMatrix(str(exc)) from None
    d = lu.U.diagonal()
    if not np.all(np.isfinite(d)) or np.any(d == 0):
        raise SingularMatrix("singular iteration matrix")
    return lu


def lu_solve(factors, b: np.ndarray) -> np.ndarray:
    """Solve with the factors of :func:`lu_factor` (a tuple) or any object with ``solve``."""
    if isinstance(factors, tuple):
        return sla.lu_solve(factors, b, check_finite=False)
    return factors.solve(b)
