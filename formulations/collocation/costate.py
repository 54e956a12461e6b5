"""Costate estimates from the NLP multipliers of the collocation defects.

With the defects written as ``X @ A - h XD @ B = 0`` (:mod:`.schemes`), each defect is a
quadrature of h (x' - f) over its interval or point, so its multiplier nu approximates
the costate times the quadrature weight of that defect, with IPOPT's sign (Lagrangian
f + nu^T g) opposite to Pontryagin's (H = L + lambda^T f):

``lgr3``
    lambda(t_k) = -nu_k / w_k at the collocation points (the Legendre-Gauss-Radau
    transformation of Garg et al. 2010: multipliers divided by the quadrature weights;
    our defects are per unit h, so w_k are the weights on [0, 1] per interval).
``trapezoidal``, ``backward_euler``, ``midpoint``
    lambda(t_i + h/2) = -nu_i: one defect per interval whose weight is the interval
    itself (the multiplier is not divided by h because the defect is not).
``hermite_simpson``
    lambda(t_i + h/2) = -nu_i of the Simpson defect x_{i+1} - x_i - h/6 (f_i + 4 f_c +
    f_{i+1}) (the interpolation defect's multiplier vanishes as h -> 0).

The error of each estimate shrinks with the mesh at the rate ``tests/test_costate.py``
measures against the closed-form costate of a linear-quadratic problem.
"""

from __future__ import annotations

import numpy as np

from .schemes import get_scheme


def _interval_midpoints(result):
    mesh = result.tx if result.scheme != "hermite_simpson" else result.tx[::2]
    return 0.5 * (mesh[:-1] + mesh[1:])


def _lgr(result, nu):
    w = get_scheme("lgr3").matrices(result.n_intervals).w
    return result.teval, -nu / w[None, :]


def _per_interval(result, nu):
    return _interval_midpoints(result), -nu


def _simpson(result, nu):
    return _interval_midpoints(result), -nu[:, 1::2]


#: How each scheme's costate is obtained from its defect multipliers.
COSTATE_RULES = {"lgr3": _lgr, "trapezoidal": _per_interval, "backward_euler": _per_interval,
                 "midpoint": _per_interval, "hermite_simpson": _simpson}


def costate_estimate(result) -> tuple[np.ndarray, np.ndarray]:
    """Costate estimate of a :class:`~.transcribe.CollocationResult`: (t (k,), lambda (n_states, k)).

    Raises ValueError when the result's scheme has no costate rule, or when the solve
    produced no multipliers.
    """
    if getattr(result, "layout", "by_kind") != "by_kind":
        raise ValueError(f"result of {result.problem!r} is of the stage-ordered transcription (layout {result.layout!r}), whose "
                         f"gap multipliers no costate rule here is derived for; solve the by-kind one "
                         f"(an IPOPT solver or 'fatrop') for costates")
    rule = COSTATE_RULES.get(result.scheme)
    if rule is None:
        raise ValueError(f"transcription {result.scheme!r} has no costate estimate; schemes with "
                         f"one: {', '.join(COSTATE_RULES)}")
    nu = np.asarray(result.multipliers.get("defects"))
    if nu.size == 0 or not np.all(np.isfinite(nu)):
        raise ValueError(f"result of {result.problem!r} ({result.status}) has no multipliers; "
                         f"costates need a finished IPOPT solve")
    return rule(result, nu)
