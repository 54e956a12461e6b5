"""Consistent state derivatives of an implicit form: solve f(x, xdot, u) = 0 for xdot.

Paper 000 (section 3.1, Appendix A) starts its Rosenbrock method from a state, a state
derivative and controls that satisfy the state equation; its "correct" reference solved
xdot from f by Newton at every ODE evaluation. Both uses live here, beside the forms, so
that the reference solvers (:mod:`reference`) and the integrators (:mod:`bench.methods`)
depend on :mod:`formulations` alone.
"""

from __future__ import annotations

import numpy as np


def _solve(B: np.ndarray, b: np.ndarray) -> np.ndarray:
    if B.shape[0] <= 60:
        return np.linalg.solve(B, b)
    import scipy.sparse.linalg as spla
    from scipy import sparse

    return spla.splu(sparse.csc_matrix(B)).solve(b)


def consistent_state_derivative(form, x, u, xdot_guess=None, *, tol: float = 1e-12,
                                max_iterations: int = 50, polish: bool = False) -> tuple[np.ndarray, dict]:
    """Solve f(x, xdot, u) = 0 for xdot (the consistent initialisation of paper 000).

    Newton on xdot with the exact df/dxdot, with step halving on the residual norm; if
    that fails (df/dxdot singular or no descent), Levenberg-Marquardt (scipy ``root``,
    method 'lm') from the same guess. Converged means max |f| <= tol (1 + max |f(x, 0, u)|),
    a tolerance relative to the residual's own scale.

    Parameters
    ----------
    form : ImplicitForm
        Anything with ``n_states`` and ``newton_system(x, xdot, u, c_x, c_xdot)``.
    x : array (n_x,)
    u : array (n_u,)
    xdot_guess : array (n_x,), optional (default zeros)
    polish : bool
        After convergence take one more Newton step (kept where it does not raise the
        residual). A guess that already meets ``tol`` is otherwise returned unchanged, off
        by up to ``tol`` absolute: harmless for an initial value, but a reference solver
        that calls this as its right-hand side sees that as noise; on Robertson's problem
        (xdot of order 1e-9 late on) Radau crawled with steps ~1e6 times too small (measured).

    Returns
    -------
    xdot : ndarray (n_x,)
    info : dict
        ``converged``, ``iterations``, ``residual`` (max |f|) and ``method``.
    """
    xdot = np.zeros(form.n_states) if xdot_guess is None else np.array(xdot_guess, float)

    def res(v):
        return form.newton_system(x, v, u, 0.0, 1.0)

    scale = 1.0 + float(np.max(np.abs(res(np.zeros(form.n_states))[0])))
    tol = tol * scale
    f, B = res(xdot)
    norm = np.max(np.abs(f))
    for it in range(1, max_iterations + 1):
        if norm < tol:
            if polish and norm > 0:
                try:
                    trial = xdot + _solve(B, -f)
                    ft, _ = res(trial)
                    if np.max(np.abs(ft)) <= norm:
                        xdot, norm = trial, np.max(np.abs(ft))
                except (np.linalg.LinAlgError, RuntimeError):
                    pass
            return xdot, {"converged": True, "iterations": it - 1, "residual": float(norm),
                          "method": "newton"}
        try:
            d = _solve(B, -f)
        except (np.linalg.LinAlgError, RuntimeError):
            break
        lam = 1.0
        while lam > 1e-6:
            trial = xdot + lam * d
            ft, Bt = res(trial)
            nt = np.max(np.abs(ft))
            if np.isfinite(nt) and nt < norm:
                xdot, f, B, norm = trial, ft, Bt, nt
                break
            lam *= 0.5
        else:
            break
    from scipy.optimize import root

    sol = root(lambda v: res(v)[0], xdot, jac=lambda v: res(v)[1], method="lm",
               options={"xtol": 1e-14, "ftol": 1e-14})
    norm = float(np.max(np.abs(res(sol.x)[0])))
    return sol.x, {"converged": norm < max(tol, 1e-9 * scale), "iterations": int(sol.nfev),
                   "residual": norm, "method": "levenberg-marquardt"}
