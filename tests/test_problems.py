"""The problem definitions: paper 002's conventions, the hanging equilibrium, the
compliant variant's fiber/tendon split, single_mtu's path."""

import math

import casadi as ca
import numpy as np
import pytest
from scipy.optimize import fsolve

from mskbench.formulations import cached_form, get_problem
from mskbench.formulations.problems import kick, kick_compliant
from mskbench.reference import stiff_reference


def _grid(bounds, n=13):
    g = np.meshgrid(*[np.linspace(lo, hi, n) for lo, hi in bounds])
    return list(zip(*[a.ravel() for a in g]))


def test_eq14_first_line_is_muscle_1():
    # Printed as "l_2" in paper 002; it is muscle 1 (iliopsoas-like, l0 = 0.258 m).
    assert float(kick.PATHS[0].length([0.0, 0.0])) == pytest.approx(0.287)
    assert float(kick.PATHS[1].length([0.0, 0.0])) == pytest.approx(0.300)


def test_moment_arm_signs_follow_virtual_work():
    q = ca.SX.sym("q", 2)
    for i, path in enumerate(kick.PATHS):
        dl = ca.Function("dl", [q], [ca.jacobian(path.length(q), q)])
        arms = ca.Function("r", [q], [ca.vertcat(*path.moment_arms(q))])
        for point in _grid(kick.COORDINATE_BOUNDS):
            d = np.asarray(dl(point)).ravel()
            r = np.asarray(arms(point)).ravel()
            for j in range(2):
                if r[j] != 0:
                    assert np.sign(r[j]) == -np.sign(d[j]), (i + 1, j, point)


def test_passive_torques_restore_and_dissipate():
    q, qd = ca.SX.sym("q", 2), ca.SX.sym("qd", 2)
    tau = ca.vertcat(*kick.passive_torque(q, qd))
    K = ca.Function("K", [q, qd], [ca.jacobian(tau, q)])
    D = ca.Function("D", [q, qd], [ca.jacobian(tau, qd)])
    for point in _grid(kick.COORDINATE_BOUNDS):
        assert np.all(np.diag(np.asarray(K(point, [0, 0]))) < 0), point
        assert np.all(np.diag(np.asarray(D(point, [0, 0]))) < 0), point


def _passive_equilibrium(problem):
    ex = cached_form(problem.name, "explicit")
    x0 = np.array(problem.initial_state(kick.INITIAL_COORDINATES, activation=0.0))
    n = problem.n_dof
    u = np.zeros(problem.n_muscles)

    def acc(q):
        x = problem.initial_state(q, activation=0.0)
        return ex.state_derivative(x, u)[n:2 * n]

    q_eq = fsolve(acc, x0[:n], xtol=1e-13)
    x_eq = problem.initial_state(q_eq, activation=0.0)
    return q_eq, x_eq, ex


def test_kick_hangs_at_a_stable_equilibrium():
    p = get_problem("kick")
    q_eq, x_eq, ex = _passive_equilibrium(p)
    # Hip and knee close to straight, knee within the box (no hyperextension beyond -0.05).
    assert -0.05 < q_eq[0] < 0.15 and -0.05 < q_eq[1] < 0.15, q_eq
    assert np.max(np.abs(ex.state_derivative(x_eq, np.zeros(5)))) < 1e-9
    # Linearised mechanics about it are stable (calcium states decay on their own).
    A = np.asarray(ex.jacobian(x_eq, np.zeros(5))[1].full())
    assert np.all(np.linalg.eigvals(A).real < 0)


def test_kick_passive_leg_settles_there():
    p = get_problem("kick")
    q_eq, _, ex = _passive_equilibrium(p)
    sc = p.scenario()
    from dataclasses import replace
    from mskbench.formulations.model.scenario import ExcitationSchedule
    rest = replace(sc, name="rest", duration=15.0,
                   excitation=ExcitationSchedule((0.0,), ((0.0,) * 5,)))
    ref = stiff_reference(ex, rest, rtol=1e-8, atol=1e-8)
    assert ref.success
    np.testing.assert_allclose(ref.x[-1, :2], q_eq, atol=2e-3)


def test_kick_compliant_split_and_ranges():
    for sm, m, path in zip(kick.MUSCLES, kick_compliant.MUSCLES, kick.PATHS):
        opt = 1.1 * sm.rest_length
        assert m.optimal_fiber_length * math.cos(m.pennation_angle_at_optimal) + \
            m.tendon_slack_length == pytest.approx(opt, rel=1e-12)
        assert m.max_isometric_force == sm.max_isometric_force
        lo, hi = kick_compliant.path_length_range(path)
        for L in (lo, hi):  # rigid-tendon pass: fibers stay within 0.5-1.5 l_opt
            along = (L - m.tendon_slack_length) / m.optimal_fiber_length
            assert 0.5 - 1e-9 <= along <= 1.5 + 1e-9
        ratio, _ = kick_compliant.GAIT2392_TENDON_RATIO[m.name]
        if m.name not in ("muscle1", "muscle4"):
            assert m.tendon_slack_length / m.optimal_fiber_length == pytest.approx(ratio)


def test_kick_compliant_default_scenario_keeps_guard_inactive():
    p = get_problem("kick_compliant")
    ref = stiff_reference(cached_form("kick_compliant", "explicit"), p.scenario(), rtol=1e-7,
                          atol=1e-7)
    assert ref.success and ref.guarded_points == 0


def test_kick_compliant_shares_kick_definition():
    a, b = get_problem("kick"), get_problem("kick_compliant")
    assert a.skeleton is b.skeleton and a.passive_torque is b.passive_torque
    assert [x.path for x in a.actuators] == [x.path for x in b.actuators]


def test_single_mtu_moment_arm_by_virtual_work():
    p = get_problem("single_mtu")
    q = ca.SX.sym("q", 1)
    _, _, R = p.path_kinematics(q, ca.SX.zeros(1))
    assert float(ca.Function("R", [q], [R])(0.7)) == pytest.approx(0.03)


def test_initial_state_validates_input():
    p = get_problem("kick")
    with pytest.raises(ValueError, match="coordinates"):
        p.initial_state([0.1])
    with pytest.raises(ValueError, match="activation"):
        p.initial_state([0.1, 0.1], activation=1.5)
