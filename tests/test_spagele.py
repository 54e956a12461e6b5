"""Spägele muscle (paper 002 eqs. 4-7, 10, 11): landmarks and an independent evaluation."""

import numpy as np
import pytest

from mskbench.formulations.problems.kick import MUSCLES


@pytest.fixture
def m4():
    return MUSCLES[3]  # the only muscle with both PEE terms and damping


def test_force_velocity_landmarks(m4):
    assert float(m4.force_velocity(0.0)) == 1.0
    assert float(m4.force_velocity(m4.max_velocity)) == pytest.approx(0.0, abs=1e-15)
    assert float(m4.force_velocity(1e6)) == pytest.approx(1.33, rel=1e-4)  # eccentric plateau
    # Continuous at v = 0 (slope jumps with Fig. 5's c4; see module docstring).
    assert float(m4.force_velocity(1e-9)) == pytest.approx(float(m4.force_velocity(-1e-9)), abs=1e-7)


def test_tension_length_and_activation(m4):
    l0 = m4.rest_length
    assert float(m4.tension_length(1.1 * l0)) == 1.0
    assert float(m4.tension_length(0.9 * l0)) < 1.0 and float(m4.tension_length(1.3 * l0)) < 1.0
    assert float(m4.activation_force(0.0)) == 0.0
    g = 0.3
    assert float(m4.activation_force(g)) == pytest.approx((7.23 * g) ** 3 / (1 + (7.23 * g) ** 3))


def test_total_force_eq_11_independent(m4):
    g, l, v = 0.4, 0.50, -0.3
    fv = (1 - v / -1.8) / (1 + v / (-1.8 * 0.5))
    x = l / (1.1 * 0.486)
    ftl = np.exp(-(1 - x) ** 3 / 0.017) if x <= 1 else np.exp(-(x - 1) ** 3 / 0.015)
    fad = (7.23 * g) ** 3 / (1 + (7.23 * g) ** 3)
    pee = 64.7 * (np.exp(23.95 * (l - 0.48)) - 1) + 0.0068 * (np.exp(239.8 * (l - 0.53)) - 1)
    expect = 1500.0 * fad * ftl * fv + pee + 378.0 * v
    assert float(m4.force([g], l, v)) == pytest.approx(expect, rel=1e-13)


def test_calcium_dynamics_eq_6(m4):
    assert m4.state_derivative([0.2], 0.7, 0.5, 0.0)[0] == pytest.approx(7.46 * (0.7 - 0.2))
    assert m4.residual([0.2], [7.46 * 0.5], 0.7, 0.5, 0.0)[0] == pytest.approx(0.0, abs=1e-14)


def test_positive_max_velocity_rejected(m4):
    from dataclasses import replace
    with pytest.raises(ValueError, match="max_velocity"):
        replace(m4, max_velocity=1.6)
