"""Static equilibria of implicit forms: robust solves of f(x, 0, u) = 0.

Paper 000 (section 5) found the passive equilibrium f(x_eq, 0, 0) = 0 of its arm
"harder to find than expected" and needed several Levenberg-Marquardt attempts.
:func:`static_equilibrium` makes it routine:

1. **Pseudo-transient continuation** from the guess: backward-Euler steps on the
   implicit form, f(x+, (x+ - x)/h, u) = 0 by Newton, with h growing tenfold after each
   converged step and shrinking after a failed one (10 us up to 1e4 s). Each step is a
   damped physical motion, so it cannot jump to a far, unphysical root; as h grows the
   step becomes Newton's method on f(x, 0, u) = 0 itself.
2. **Newton polish** on f(x, 0, u) = 0 with the exact df/dx until max |f| < tol.
3. If 1-2 fail, **Levenberg-Marquardt** (scipy ``root``, method 'lm') from the best
   point found.

It returns the state and a report (method, steps, residual) that callers record.
"""

from __future__ import annotations

import numpy as np


def _newton(form, x0, xprev, h, u, tol, max_it=30):
    x = x0.copy()
    cxd = 0.0 if h is None else 1.0 / h
    for it in range(1, max_it + 1):
        xd = np.zeros_like(x) if h is None else (x - xprev) / h
        f, J = form.newton_system(x, xd, u, 1.0, cxd)
        try:
            dx = np.linalg.solve(J, -f)
        except np.linalg.LinAlgError:
            return x, False, it
        x = x + dx
        if not np.all(np.isfinite(x)):
            return x, False, it
        if np.max(np.abs(dx) / (1 + np.abs(x))) < tol:
            return x, True, it
    return x, False, max_it


def static_equilibrium(form, x_guess, u=None, *, tol: float = 1e-12) -> tuple[np.ndarray, dict]:
    """Solve f(x, 0, u) = 0 for x (see module docstring). ``u`` defaults to zeros."""
    u = np.zeros(form.n_controls) if u is None else np.asarray(u, float)
    x = np.asarray(x_guess, float).copy()
    h, steps, failures = 1e-5, 0, 0
    while h < 1e4 and steps < 400:
        xn, ok, _ = _newton(form, x, x, h, u, 1e-10)
        steps += 1
        if ok:
            x, h = xn, h * 10
        else:
            failures += 1
            h /= 4
            if h < 1e-9:
                break
    xs, ok, it = _newton(form, x, x, None, u, tol, max_it=50)
    residual = float(np.max(np.abs(form.newton_system(xs, np.zeros_like(xs), u, 1.0, 0.0)[0])))
    method = f"pseudo-transient continuation ({steps} backward-Euler steps, {failures} retries) + Newton ({it})"
    if not (ok and residual < 1e-9):
        from scipy.optimize import root

        sol = root(lambda v: form.newton_system(v, np.zeros_like(v), u, 1.0, 0.0)[0], x,
                   jac=lambda v: form.newton_system(v, np.zeros_like(v), u, 1.0, 0.0)[1],
                   method="lm", options={"xtol": 1e-15, "ftol": 1e-15})
        xs = sol.x
        residual = float(np.max(np.abs(form.newton_system(xs, np.zeros_like(xs), u, 1.0, 0.0)[0])))
        method += f"; Newton failed, Levenberg-Marquardt ({sol.nfev} evaluations)"
    return xs, {"method": method, "residual": residual, "converged": residual < 1e-9}
