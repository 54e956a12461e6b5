"""Explicit and implicit forms of every problem: consistency and exact Jacobians."""

import casadi as ca
import numpy as np
import pytest

from conftest import random_state
from mskbench.formulations import PROBLEMS, build_form, cached_form, get_problem

N_POINTS = 25


@pytest.mark.parametrize("name", list(PROBLEMS))
def test_explicit_zeroes_implicit_residual(name, rng):
    p = get_problem(name)
    ex, im = cached_form(name, "explicit"), cached_form(name, "implicit")
    worst, used = 0.0, 0
    for _ in range(4 * N_POINTS):
        x = random_state(p, rng)
        u = rng.uniform(0, 1, p.n_muscles)
        if float(ex.guard(x)) > 0:
            continue  # explicit guard active: the two forms differ there by design
        xd = ex.state_derivative(x, u)
        r = np.asarray(im.residual(x, xd, u)).ravel()
        # relative to the size of each row's own terms (|df/dxdot| |xdot|): far from
        # equilibrium (fast fibers, large accelerations) those terms reach 1e2-1e4
        _, _, B, _ = im.residual_jacobians(x, xd, u)
        worst = max(worst, float(np.max(np.abs(r) / (1.0 + np.abs(B) @ np.abs(xd)))))
        used += 1
        if used == N_POINTS:
            break
    assert used == N_POINTS, f"only {used} unguarded points found"
    print(f"{name}: worst |f(x, F(x,u), u)| / (1 + |df/dxdot| |F|) = {worst:.3g} over {used} points")
    assert worst < 1e-10


def _central_fd(fun, x0, h=1e-6):
    f0 = np.asarray(fun(x0)).ravel()
    J = np.zeros((f0.size, x0.size))
    for j in range(x0.size):
        e = np.zeros_like(x0)
        e[j] = h * max(1.0, abs(x0[j]))
        J[:, j] = (np.asarray(fun(x0 + e)).ravel() - np.asarray(fun(x0 - e)).ravel()) / (2 * e[j])
    return J


def _rel_err(J, Jfd):
    return float(np.max(np.abs(J - Jfd) / (1.0 + np.abs(Jfd))))


def _fd_err(J, fun, x0, steps=(1e-3, 1e-4, 1e-5)):
    """Error of J against Richardson-extrapolated central differences, (4 D(h/2) - D(h)) / 3
    (truncation O(h^4): steep tendon and passive curves leave central differences alone at
    1e-6), at the best of a few steps."""
    return min(_rel_err(J, (4 * _central_fd(fun, x0, h=h / 2) - _central_fd(fun, x0, h=h)) / 3)
               for h in steps)


@pytest.mark.parametrize("name", list(PROBLEMS))
def test_implicit_jacobians_match_finite_differences(name, rng):
    p = get_problem(name)
    im, ex = cached_form(name, "implicit"), cached_form(name, "explicit")
    worst = 0.0
    for _ in range(5):
        x = random_state(p, rng)
        u = rng.uniform(0.05, 0.95, p.n_muscles)
        xd = ex.state_derivative(x, u) + rng.normal(0, 0.1, p.n_states)
        _, dfdx, dfdxd, dfdu = (np.asarray(v.full()) for v in im.jacobians(x, xd, u))
        for J, fun, at in ((dfdx, lambda v: im.residual(v, xd, u), x),
                           (dfdxd, lambda v: im.residual(x, v, u), xd),
                           (dfdu, lambda v: im.residual(x, xd, v), u)):
            worst = max(worst, _fd_err(J, fun, at))
    print(f"{name}: implicit Jacobians, worst |J - J_fd| / (1 + |J_fd|) = {worst:.3g}")
    assert worst < 1e-6


@pytest.mark.parametrize("name", list(PROBLEMS))
def test_explicit_jacobians_match_finite_differences(name, rng):
    p = get_problem(name)
    ex = cached_form(name, "explicit")
    worst = 0.0
    for _ in range(5):
        x = random_state(p, rng)
        if float(ex.guard(x)) > 0:
            continue
        u = rng.uniform(0.05, 0.95, p.n_muscles)
        _, dFdx, dFdu = (np.asarray(v.full()) for v in ex.jacobian(x, u))
        worst = max(worst, _fd_err(dFdx, lambda v: ex.rhs(v, u), x),
                    _fd_err(dFdu, lambda v: ex.rhs(x, v), u))
    print(f"{name}: explicit Jacobians, worst rel error = {worst:.3g}")
    assert worst < 1e-5


@pytest.mark.parametrize("name", list(PROBLEMS))
def test_sparsity_patterns_exposed(name):
    p = get_problem(name)
    im = cached_form(name, "implicit")
    n = p.n_states
    for key, shape in (("df_dx", (n, n)), ("df_dxdot", (n, n)), ("df_du", (n, p.n_muscles))):
        sp = im.sparsity[key]
        assert (sp.size1(), sp.size2()) == shape
        assert sp.nnz() < shape[0] * shape[1]  # genuinely sparse
    # df/dxdot: identity on q, mass matrix on qd, and each muscle state only its own.
    dense = np.asarray(ca.DM.ones(im.sparsity["df_dxdot"]).full()) != 0
    k = p.n_dof
    np.testing.assert_array_equal(dense[:k, :k], np.eye(k, dtype=bool))
    assert not dense[2 * k:, :2 * k].any()


def test_unknown_form_rejected():
    with pytest.raises(ValueError, match="valid forms: explicit, implicit"):
        build_form(get_problem("kick"), "mujoco_native")


def test_unknown_problem_rejected():
    with pytest.raises(ValueError, match="valid problems: kick, kick_compliant, single_mtu"):
        get_problem("kicks")
