"""OpenSim's one-argument functions (a CustomJoint's transform axes, a coordinate coupler's
relation) as CasADi expressions and as numbers.

The worker (``model_worker.py``) describes each function as a dict (``class`` and its
parameters); :func:`expression` gives its value as a CasADi expression of one argument,
:func:`value` the same as a number. Read:

- ``Constant`` (``value``); ``LinearFunction`` (``slope``, ``intercept``);
- ``PolynomialFunction`` (``coefficients``, highest power first, as OpenSim stores them);
- ``SimmSpline`` (``x``, ``y``): SIMM's interpolating cubic spline, the spline of Forsythe,
  Malcolm and Moler (Computer Methods for Mathematical Computations, 1977, routine SPLINE):
  the third derivative at each end equal to that of the cubic through the four end points
  (a quadratic's through three points; a line through two), and outside the knots the
  tangent line at the end knot (OpenSim's ``SimmSpline::calcValue``);
- ``MultiplierFunction`` (``scale`` times its ``function``), which scaled models put around
  the others.

Anything else is refused by :class:`UnsupportedFunction`, naming the class and what is read.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

SUPPORTED = ("Constant", "LinearFunction", "PolynomialFunction", "SimmSpline", "MultiplierFunction")


class UnsupportedFunction(ValueError):
    """A function class the reader does not translate."""


def spline_coefficients(x, y) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(b, c, d) of SIMM's spline through (x, y): on [x_k, x_k+1] the value is
    y_k + b_k t + c_k t^2 + d_k t^3, t = x - x_k; b at the last knot is its slope there."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    n = x.size
    if n < 2 or y.size != n:
        raise UnsupportedFunction(f"a SimmSpline needs at least 2 points and as many x as y, got {n} and {y.size}")
    h = np.diff(x)
    if np.any(h <= 0):
        raise UnsupportedFunction(f"a SimmSpline's x must increase, got {x.tolist()}")
    delta = np.diff(y) / h
    if n == 2:
        return np.full(2, delta[0]), np.zeros(2), np.zeros(2)
    # sigma_i = s''(x_i) / 6 from the tridiagonal system: interior rows the spline's
    # continuity, end rows the third derivative of the interpolating cubic of the end points
    A, r = np.zeros((n, n)), np.zeros(n)
    for i in range(1, n - 1):
        A[i, i - 1:i + 2] = h[i - 1], 2 * (h[i - 1] + h[i]), h[i]
        r[i] = delta[i] - delta[i - 1]
    A[0, :2] = -h[0], h[0]
    A[-1, -2:] = h[-1], -h[-1]
    if n > 3:
        def third(k):  # third divided difference over x_k..x_k+3
            d2 = lambda j: (delta[j + 1] - delta[j]) / (x[j + 2] - x[j])
            return (d2(k + 1) - d2(k)) / (x[k + 3] - x[k])

        r[0] = h[0] ** 2 * third(0)
        r[-1] = -h[-1] ** 2 * third(n - 4)
    sigma = np.linalg.solve(A, r)
    b = np.empty(n)
    b[:-1] = delta - h * (sigma[1:] + 2 * sigma[:-1])
    b[-1] = delta[-1] + h[-1] * (sigma[-2] + 2 * sigma[-1])
    d = np.empty(n)
    d[:-1] = (sigma[1:] - sigma[:-1]) / h
    d[-1] = d[-2]
    return b, 3 * sigma, d


def _spline(f, x, if_else):
    xs, ys = np.asarray(f["x"], float), np.asarray(f["y"], float)
    b, c, d = spline_coefficients(xs, ys)
    # from the right: beyond the last knot its tangent, then each interval k for x <= x_k+1,
    # and before the first knot its tangent
    out = ys[-1] + (x - xs[-1]) * b[-1]
    for k in range(xs.size - 2, -1, -1):
        t = x - xs[k]
        out = if_else(x <= xs[k + 1], ys[k] + t * (b[k] + t * (c[k] + t * d[k])), out)
    return if_else(x < xs[0], ys[0] + (x - xs[0]) * b[0], out)


def _evaluate(f: dict, x, if_else):
    cls = f.get("class")
    if cls == "Constant":
        return f["value"] + 0 * x
    if cls == "LinearFunction":
        return f["slope"] * x + f["intercept"]
    if cls == "PolynomialFunction":
        out = 0 * x
        for c in f["coefficients"]:  # Horner, highest power first
            out = out * x + c
        return out
    if cls == "SimmSpline":
        return _spline(f, x, if_else)
    if cls == "MultiplierFunction":
        return f["scale"] * _evaluate(f["function"], x, if_else)
    raise UnsupportedFunction(f"a {cls} (only {', '.join(SUPPORTED)} are read)")


def expression(f: dict, x):
    """The value of function ``f`` (the worker's dict) at the CasADi expression ``x``."""
    return _evaluate(f, x, lambda cond, a, b: ca.if_else(cond, a, b))


def value(f: dict, x) -> np.ndarray:
    """The value of function ``f`` at the numbers ``x``."""
    x = np.asarray(x, float)
    return np.asarray(_evaluate(f, x, np.where), float)


def is_constant(f: dict) -> bool:
    """Whether ``f`` does not depend on its argument (a Constant, possibly scaled)."""
    cls = f.get("class")
    if cls == "MultiplierFunction":
        return is_constant(f["function"])
    return cls == "Constant"


def identity_slope(f: dict) -> float | None:
    """+1 or -1 when ``f`` is ``+-x + intercept`` (a LinearFunction, possibly scaled), else None."""
    if f.get("class") == "LinearFunction":
        s = float(f["slope"])
    elif f.get("class") == "MultiplierFunction" and f["function"].get("class") == "LinearFunction":
        s = float(f["scale"]) * float(f["function"]["slope"])
    else:
        return None
    return s if abs(abs(s) - 1.0) <= 1e-12 else None


def intercept(f: dict) -> float:
    """The value at 0 of a (possibly scaled) LinearFunction."""
    if f.get("class") == "MultiplierFunction":
        return float(f["scale"]) * intercept(f["function"])
    return float(f["intercept"])
