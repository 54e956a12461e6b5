"""Smoothness and monotonicity checks of one muscle curve on a dense grid.

Gradient-based optimal control (IPOPT with exact Hessians) needs every curve it
evaluates to be twice continuously differentiable where the iterates go, and the
tendon and passive-fiber curves to have no negative stiffness (a negative slope makes
the force-length equilibrium of a Hill muscle ambiguous). :func:`check_curve` tests
both for a curve given as callables.

Discontinuity detection: on a grid of ``n`` intervals, an interval whose change in
``g`` (the value, first or second derivative) is a local peak and exceeds ``jump_ratio``
times the change two intervals away on both sides (a jump on a grid point splits over
two intervals) is a candidate; it is bisected ``bisections`` times,
keeping the half with the larger change. A continuous ``g`` changes by about
``width * |g'|`` over the final, ~1e-12-wide interval; a jump keeps its full size. A
change left above ``tol * (1 + max|g|)`` is reported as a discontinuity of that order.

This module imports only the standard library and numpy: the OpenSim worker loads it
by path (opensim and casadi cannot share a process).
"""

from __future__ import annotations

import math

import numpy as np

ORDER_NAMES = ("value", "first derivative", "second derivative")


def _first_difference(f, h):
    def d(x):
        return (f(x + h) - f(x - h)) / (2.0 * h)
    return d


def _second_difference(f, h):
    def d(x):
        return (f(x + h) - 2.0 * f(x) + f(x - h)) / (h * h)
    return d


def _discontinuities(g, xs, gs, scale, jump_ratio, bisections, min_width):
    """[(x, jump)] where ``g`` (sampled as ``gs`` at ``xs``) jumps.

    A candidate interval is halved down to ``min_width`` (or ``bisections`` times). At
    the end the change over the last interval is compared with the change over its
    parent: a continuous ``g`` changes about half as much over half the width, a jump
    keeps its full size in the half that holds it.
    """
    dg = np.abs(np.diff(gs))
    found = []
    for i in np.flatnonzero(dg > scale):
        near = dg[max(i - 1, 0):i + 2]
        far = [dg[j] for j in (i - 2, i + 2) if 0 <= j < dg.size]
        if dg[i] < near.max() or dg[i] <= jump_ratio * max(far, default=0.0):
            continue  # not a local peak, or changes like its neighbours: smooth and steep
        a, b, ga, gb = xs[i], xs[i + 1], gs[i], gs[i + 1]
        parent = abs(gb - ga)
        for _ in range(bisections):
            if b - a < 2.0 * min_width:
                break
            m = 0.5 * (a + b)
            gm = g(m)
            parent = abs(gb - ga)
            if abs(gm - ga) >= abs(gb - gm):
                b, gb = m, gm
            else:
                a, ga = m, gm
        change = abs(gb - ga)
        if change > scale and change >= 0.75 * parent:
            found.append((float(0.5 * (a + b)), float(gb - ga)))
    return found


def check_curve(name: str, f, lo: float, hi: float, d1=None, d2=None, *, n: int = 2000,
                monotone: bool = False, tol: float = 1e-6, fd_tol: float = 1e-4, jump_ratio: float = 4.0,
                bisections: int = 40) -> dict:
    """Check curve ``f`` on [lo, hi] for C2 continuity (and monotonicity if ``monotone``).

    Parameters
    ----------
    name : str
        Label used in the result.
    f, d1, d2 : callable float -> float
        The curve and its first and second derivatives; a missing derivative is taken by
        central differences of ``f`` (steps 1e-6 and 1e-4 of the domain width; jumps are
        then resolved only down to ten such steps and ``fd_tol`` replaces ``tol``).
    lo, hi : float
        The domain the solver needs.
    monotone : bool
        Also require f' >= -tol * (1 + max|f'|) on the grid (no negative stiffness).

    Returns
    -------
    dict with ``name``, ``lo``, ``hi``, ``n``, ``discontinuities`` (list of
    ``{"order", "what", "x", "jump"}``), ``min_slope`` and its ``x``, ``max_abs_second``,
    ``nonfinite`` (grid points where f, f' or f'' is not finite), ``monotone`` (required)
    and ``ok``.
    """
    if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
        raise ValueError(f"curve {name}: domain [{lo}, {hi}] must be finite with hi > lo")
    width = hi - lo
    steps = (0.0, 0.0 if d1 else 1e-6 * width, 0.0 if d2 else 1e-4 * width)
    d1 = d1 or _first_difference(f, steps[1])
    d2 = d2 or _second_difference(f, steps[2])
    xs = np.linspace(lo, hi, n + 1)
    funcs = (f, d1, d2)
    samples = [np.array([float(g(x)) for x in xs]) for g in funcs]
    bad = [float(xs[i]) for i in np.flatnonzero(~np.all([np.isfinite(s) for s in samples], axis=0))]
    disc = []
    if not bad:
        for order, (g, gs) in enumerate(zip(funcs, samples)):
            scale = (fd_tol if steps[order] else tol) * (1.0 + float(np.max(np.abs(gs))))
            last = -math.inf
            for x, jump in _discontinuities(g, xs, gs, scale, jump_ratio, bisections,
                                            10.0 * steps[order]):
                if x - last > 2.0 * width / n:  # one jump seen from two intervals counts once
                    disc.append({"order": order, "what": ORDER_NAMES[order], "x": x, "jump": jump})
                last = x
    slope = samples[1]
    i_min = int(np.nanargmin(slope)) if np.any(np.isfinite(slope)) else 0
    min_slope = float(slope[i_min])
    negative = monotone and min_slope < -tol * (1.0 + float(np.nanmax(np.abs(slope))))
    return {"name": name, "lo": float(lo), "hi": float(hi), "n": int(n), "discontinuities": disc,
            "min_slope": min_slope, "min_slope_x": float(xs[i_min]),
            "max_abs_second": float(np.nanmax(np.abs(samples[2]))), "nonfinite": bad[:10],
            "monotone": bool(monotone), "negative_stiffness": bool(negative),
            "ok": not bad and not disc and not negative}
