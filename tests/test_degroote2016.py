"""De Groote 2016 curves and muscle-tendon unit: values, inverses, pennation, validation.

Independent values are computed here with numpy straight from paper 001's equations
and its supplement (not through the module under test).
"""

import math

import casadi as ca
import numpy as np
import pytest

from mskbench.formulations.muscles import DEGROOTE2016_CURVES as C
from mskbench.formulations.muscles import DeGrooteMuscle


def np_active(l):
    b = [(0.815, 1.055, 0.162, 0.063), (0.433, 0.717, -0.030, 0.200), (0.100, 1.000, 0.354, 0.0)]
    return sum(b1 * np.exp(-0.5 * (l - b2) ** 2 / (b3 + b4 * l) ** 2) for b1, b2, b3, b4 in b)


def np_fv(v):
    return -0.318 * np.log(-8.149 * v - 0.374 + np.sqrt((-8.149 * v - 0.374) ** 2 + 1)) + 0.886


def np_tendon(l, kT=35.0):
    shift = 0.2 * (np.exp(35 * 0.005) - np.exp(kT * 0.005))
    return 0.2 * np.exp(kT * (l - 0.995)) - 0.25 + shift


def num(f, x):
    return np.array([float(f(float(v))) for v in np.atleast_1d(x)])


def test_curves_match_paper_formulas():
    l = np.linspace(0.3, 1.8, 151)
    np.testing.assert_allclose(num(C.active_force_length, l), np_active(l), rtol=0, atol=1e-14)
    np.testing.assert_allclose(num(C.passive_force_length, l),
                               (np.exp(4 * (l - 1) / 0.6) - 1) / (np.exp(4) - 1), atol=1e-14)
    v = np.linspace(-1, 1, 101)
    np.testing.assert_allclose(num(C.force_velocity, v), np_fv(v), atol=1e-14)
    lt = np.linspace(0.98, 1.06, 81)
    np.testing.assert_allclose(num(C.tendon_force_length, lt), np_tendon(lt), atol=1e-13)


def test_landmarks():
    # Rounded published constants: f_act(1) and f_v(0) are 1 to within the rounding.
    assert abs(float(C.active_force_length(1.0)) - 1) < 5e-3
    assert abs(float(C.force_velocity(0.0)) - 1) < 5e-3
    assert float(C.passive_force_length(1.0)) == pytest.approx(0.0, abs=1e-15)
    # Tendon: slightly negative at slack length (supplement), 1 at about 4.7 % strain.
    assert float(C.tendon_force_length(1.0)) == pytest.approx(0.2 * math.exp(0.175) - 0.25)
    assert 0.95 < float(C.tendon_force_length(1.047)) < 1.05


@pytest.mark.parametrize("kT", [20.0, 35.0, 50.0])
def test_tendon_shift_keeps_slack_force(kT):
    assert float(C.tendon_force_length(1.0, kT)) == pytest.approx(float(C.tendon_force_length(1.0, 35.0)),
                                                                  abs=1e-15)
    lt = np.linspace(0.99, 1.05, 13)
    np.testing.assert_allclose(num(lambda x: C.tendon_force_length(x, kT), lt), np_tendon(lt, kT),
                               atol=1e-13)


def test_inverses():
    v = np.linspace(-1.5, 1.5, 61)
    back = num(C.force_velocity_inverse, num(C.force_velocity, v))
    np.testing.assert_allclose(back, v, atol=1e-12)
    f = np.linspace(0.0, 2.0, 41)
    lt = num(C.tendon_length_from_force, f)
    np.testing.assert_allclose(num(C.tendon_force_length, lt), f, atol=1e-12)


def test_activation_dynamics_paper_eqs_1_2():
    for e, a in [(1.0, 0.0), (0.0, 1.0), (0.5, 0.2), (0.2, 0.5), (0.3, 0.3)]:
        f = 0.5 * np.tanh(0.1 * (e - a))
        expect = (1 / (0.015 * (0.5 + 1.5 * a)) * (f + 0.5)
                  + (0.5 + 1.5 * a) / 0.060 * (-f + 0.5)) * (e - a)
        assert float(C.activation_derivative(e, a)) == pytest.approx(expect, rel=1e-14, abs=1e-14)
    # Activation is faster than deactivation (tau_a < tau_d).
    assert float(C.activation_derivative(1.0, 0.5)) > -float(C.activation_derivative(0.0, 0.5))


def test_pennation_relations_eqs_5_to_7():
    m = DeGrooteMuscle("m", 1000.0, 0.1, 0.2, pennation_angle_at_optimal=0.3)
    lM, L = 1.1, 0.31
    cos_a, lT = m._fiber_geometry(lM, L)
    alpha = math.acos(float(cos_a))
    # eq. 6: constant fiber height; eq. 5: path = tendon + fiber along the tendon.
    assert lM * 0.1 * math.sin(alpha) == pytest.approx(0.1 * math.sin(0.3), rel=1e-14)
    assert float(lT) * 0.2 + lM * 0.1 * math.cos(alpha) == pytest.approx(L, rel=1e-14)
    # eq. 7: in equilibrium, tendon force = fiber force cos(alpha).
    a = 0.6
    _, lMeq = m.equilibrium_states(a, L)
    c, t = m._fiber_geometry(lMeq, L)
    assert float(C.tendon_force_length(t)) == pytest.approx(float(c * m.fiber_force_norm(a, lMeq, 0.0)),
                                                            abs=1e-12)


def test_rigid_tendon_force():
    m = DeGrooteMuscle("m", 1000.0, 0.1, 0.2, pennation_angle_at_optimal=0.2, rigid_tendon=True)
    assert m.state_names == ("activation",)
    L, v, a = 0.3, -0.05, 0.7
    lM = math.hypot(L - 0.2, 0.1 * math.sin(0.2))
    cos_a = (L - 0.2) / lM
    vM = v * cos_a / 1.0  # v_max = 10 l_opt/s = 1 m/s
    expect = 1000 * cos_a * (a * np_active(lM / 0.1) * np_fv(vM)
                             + (np.exp(4 * (lM / 0.1 - 1) / 0.6) - 1) / (np.exp(4) - 1))
    assert float(m.force([a], L, v)) == pytest.approx(expect, rel=1e-13)


def test_explicit_guard_is_reported():
    m = DeGrooteMuscle("m", 1000.0, 0.1, 0.2)
    _, lM = m.equilibrium_states(0.5, 0.31)
    assert float(m.explicit_guard_active([0.5, lM], 0.31)) == 0
    assert float(m.explicit_guard_active([0.001, lM], 0.31)) == 1


@pytest.mark.parametrize("field,value", [("max_isometric_force", float("nan")),
                                         ("optimal_fiber_length", -0.1),
                                         ("tendon_slack_length", float("inf")),
                                         ("pennation_angle_at_optimal", 2.0)])
def test_bad_parameters_rejected_with_their_name(field, value):
    kwargs = dict(name="bad", max_isometric_force=1000.0, optimal_fiber_length=0.1,
                  tendon_slack_length=0.2)
    kwargs[field] = value
    with pytest.raises(ValueError, match=field):
        DeGrooteMuscle(**kwargs)


def test_curves_are_casadi_differentiable():
    x = ca.SX.sym("x")
    for f in (C.active_force_length, C.passive_force_length, C.force_velocity, C.tendon_force_length):
        d = ca.Function("d", [x], [ca.jacobian(f(x), x)])
        h = 1e-6
        for v in (0.8, 1.0, 1.02):
            fd = (float(f(v + h)) - float(f(v - h))) / (2 * h)
            assert float(d(v)) == pytest.approx(fd, rel=1e-6, abs=1e-8)


def _casadi_newton_velocity(m):
    """The fiber-velocity solve the explicit form used before (CasADi's 'newton'
    rootfinder on P f_v(v) + beta v = g from the undamped inverse), kept as an oracle."""
    v, P, g = ca.MX.sym("v"), ca.MX.sym("P"), ca.MX.sym("g")
    res = ca.Function("r", [v, ca.vertcat(P, g)], [P * m.curves.force_velocity(v) + m.fiber_damping * v - g])
    rf = ca.rootfinder("rf", "newton", res, {"abstol": 1e-13, "max_iter": 60, "error_on_fail": False})
    c = m.curves

    def solve(Pv, gv):
        fv = min(max(gv / max(Pv, 1e-3), float(c.force_velocity(-1.5))), float(c.force_velocity(1.5)))
        guess = float(c.force_velocity_inverse(fv)) if Pv > 10 * m.fiber_damping else gv / (m.fiber_damping + Pv)
        return float(rf(guess, [Pv, gv]))
    return solve


def test_damped_fiber_velocity_matches_casadi_newton():
    """The monotone Newton iteration (C-generatable, with a convergence flag) against the
    rootfinder it replaced, over drives P in [0, 1] (zero included) and targets g from
    slack to well beyond isometric; both solve the same equation, ours to |r| < 1e-12."""
    m = DeGrooteMuscle("m", 1000.0, 0.1, 0.2, fiber_damping=0.01)
    P, g = ca.SX.sym("P"), ca.SX.sym("g")
    ours = ca.Function("ours", [P, g], list(m.damped_fiber_velocity(P, g)))
    oracle = _casadi_newton_velocity(m)
    rng = np.random.default_rng(7)
    Ps = np.concatenate([[0.0, 0.0, 1e-9], rng.uniform(0, 1, 300) ** rng.choice([1, 4], 300)])
    gs = np.concatenate([[0.5, -0.05, 1.0], rng.uniform(-0.05, 1.8, 300)])
    for Pv, gv in zip(Ps, gs):
        v, r = (float(z) for z in ours(Pv, gv))
        assert r < 1e-12, (Pv, gv, r)
        vo = oracle(Pv, gv)
        assert abs(v - vo) <= 1e-9 * max(1.0, abs(vo)), (Pv, gv, v, vo)
        fv_residual = Pv * float(m.curves.force_velocity(v)) + m.fiber_damping * v - gv
        assert abs(fv_residual) < 1e-9 * max(1.0, abs(gv))


def test_damped_explicit_form_equals_implicit_and_flags_failure():
    """With fiber damping the explicit rhs solves the implicit residual (to 1e-10), its
    Jacobian is the implicit-function-theorem one, and an iteration cut short is flagged."""
    from dataclasses import replace

    from mskbench.formulations import get_problem
    from mskbench.formulations.forms.builders import build_explicit, build_implicit

    p = get_problem("stiff_arm")
    ex, im = build_explicit(p), build_implicit(p)
    rng = np.random.default_rng(11)
    from conftest import random_state

    for _ in range(20):
        x = random_state(p, rng)
        u = rng.uniform(0, 1, p.n_muscles)
        xd, bad = ex.state_derivative_checked(x, u)
        assert bad == 0
        f, A, B, _ = im.residual_jacobians(x, xd, u)
        assert np.max(np.abs(f)) < 1e-9
        _, Fx, _ = ex.state_jacobian(x, u)
        np.testing.assert_allclose(Fx, -np.linalg.solve(B, A), rtol=1e-8, atol=1e-8 * np.max(np.abs(Fx)))
    cut = replace(p, actuators=tuple(replace(a, muscle=_CutShort(**{f: getattr(a.muscle, f) for f in
                                                                   ("name", "max_isometric_force",
                                                                    "optimal_fiber_length", "tendon_slack_length",
                                                                    "pennation_angle_at_optimal", "fiber_damping")}))
                                     for a in p.actuators))
    x = random_state(p, rng)
    assert build_explicit(cut).state_derivative_checked(x, np.full(p.n_muscles, 0.5))[1] > 0


class _CutShort(DeGrooteMuscle):
    damped_newton_iterations = 0
