"""Costate estimates from NLP multipliers against the closed-form costate of an LQ problem."""

import math

import numpy as np
import pytest

from mskbench.formulations.collocation import SCHEMES, solve
from mskbench.formulations.collocation.costate import COSTATE_RULES, costate_estimate
from test_collocation import _lq

#: min int_0^1 x^2 + u^2, x' = u, x(0) = 1: with H = x^2 + u^2 + lambda u the Riccati
#: solution gives lambda(t) = 2 sinh(1 - t) / cosh(1) (and lambda(0) = dJ*/dx0 = 2 tanh 1).
def exact_costate(t):
    return 2 * np.sinh(1 - t) / np.cosh(1)


#: Observed order of the max costate error over N = 5, 10, 20, at least (measured here:
#: trapezoidal 1.86, backward_euler 0.92, midpoint 1.92, hermite_simpson 1.93, lgr3 2.97;
#: max errors at N = 20: 6.1e-4, 3.1e-2, 6.3e-4, 1.5e-4, 4.1e-6).
MIN_COSTATE_ORDER = {"trapezoidal": 1.7, "backward_euler": 0.85, "midpoint": 1.7,
                     "hermite_simpson": 1.7, "lgr3": 2.7}


def test_every_scheme_has_a_costate_rule():
    assert set(COSTATE_RULES) == set(SCHEMES)


@pytest.mark.parametrize("form", ["explicit", "implicit"])
@pytest.mark.parametrize("scheme", list(SCHEMES))
def test_costate_converges_to_riccati_solution(scheme, form):
    Ns = (5, 10, 20)
    errs = []
    for N in Ns:
        res = solve(_lq(form), scheme, N, ipopt={"tol": 1e-12})
        t, lam = res.costate()
        errs.append(np.max(np.abs(lam[0] - exact_costate(t))))
        # The discrete sensitivity from the bound multiplier of the fixed initial state.
        assert abs(res.initial_state_sensitivity()[0] - 2 * math.tanh(1.0)) < 0.12  # BE at N = 5: 0.116
    slope = -np.polyfit(np.log(Ns), np.log(errs), 1)[0]
    assert errs[-1] < 0.05 and slope >= MIN_COSTATE_ORDER[scheme], (errs, slope)


def test_no_rule_is_a_clear_error():
    res = solve(_lq("explicit"), "trapezoidal", 4)
    res.scheme = "my_scheme"
    with pytest.raises(ValueError, match="'my_scheme' has no costate estimate; schemes with one"):
        costate_estimate(res)
