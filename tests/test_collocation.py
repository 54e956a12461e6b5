"""Direct collocation layer: every scheme in both forms against closed-form optimal controls."""

import math

import casadi as ca
import numpy as np
import pytest

from mskbench.formulations.collocation import SCHEMES, InitialGuess, OptimalControlProblem, solve, transcribe


def _double_integrator(form: str) -> OptimalControlProblem:
    """min int_0^1 u^2, x'' = u, rest to rest over a unit distance: u* = 6 - 12 t, J* = 12."""
    x, u, p, xd = ca.MX.sym("x", 2), ca.MX.sym("u"), ca.MX.sym("p", 0), ca.MX.sym("xd", 2)
    rhs = ca.vertcat(x[1], u)
    dyn = (ca.Function("f", [x, u, p], [rhs]) if form == "explicit"
           else ca.Function("f", [x, xd, u, p], [xd - rhs]))
    return OptimalControlProblem(
        "double_integrator", form, ("position", "velocity"), ("force",), dyn,
        ca.Function("L", [x, u, p], [u ** 2]), 0.0, 1.0, initial_lower=[0, 0],
        initial_upper=[0, 0], final_lower=[1, 0], final_upper=[1, 0])


def _lq(form: str, T: float = 1.0) -> OptimalControlProblem:
    """min int_0^T x^2 + u^2, x' = u, x(0) = 1 (the same problem the costate study runs)."""
    from mskbench.bench.studies.optimality import lq_problem

    return lq_problem(form, T)


@pytest.mark.parametrize("form", ["explicit", "implicit"])
@pytest.mark.parametrize("scheme", list(SCHEMES))
def test_double_integrator_objective(scheme, form):
    res = solve(_double_integrator(form), scheme, 20)
    assert res.status == "ok", res.message
    # Hermite-Simpson and LGR3 are exact for a cubic state; the others converge to 12.
    tol = 1e-6 if scheme in ("hermite_simpson", "lgr3") else 0.2
    assert abs(res.objective - 12.0) < tol
    if scheme in ("hermite_simpson", "lgr3", "midpoint"):
        assert np.max(np.abs(res.U[0] - (6 - 12 * res.tu))) < (1e-6 if scheme != "midpoint" else 0.05)


#: Observed order of the objective error on the LQ problem, at least (measured here:
#: trapezoidal 1.89, backward_euler 1.00, midpoint 2.00, hermite_simpson 4.00, lgr3 4.99 over N = 4, 8, 16).
MIN_OBJECTIVE_ORDER = {"trapezoidal": 1.8, "backward_euler": 0.9, "midpoint": 1.8,
                       "hermite_simpson": 3.5, "lgr3": 4.5}


@pytest.mark.parametrize("form", ["explicit", "implicit"])
@pytest.mark.parametrize("scheme", list(SCHEMES))
def test_lq_observed_order(scheme, form):
    ocp = _lq(form)
    Ns = (4, 8, 16)
    errs = []
    for N in Ns:
        res = solve(ocp, scheme, N, ipopt={"tol": 1e-12})
        assert res.status == "ok", res.message
        errs.append(abs(res.objective - math.tanh(1.0)))
        t = res.tx
        assert np.max(np.abs(res.X[0] - np.cosh(1.0 - t) / np.cosh(1.0))) < 0.1
    errs = np.maximum(errs, 1e-14)
    slope = -np.polyfit(np.log(Ns), np.log(errs), 1)[0]
    assert slope >= MIN_OBJECTIVE_ORDER[scheme], (scheme, errs, slope)


def test_layout_and_sizes():
    ocp = _double_integrator("implicit")
    tr = transcribe(ocp, "lgr3", 5)
    assert tr.shapes["w"]["X"] == (2, 16) and tr.shapes["w"]["U"] == (1, 15)
    assert tr.shapes["w"]["XD"] == (2, 15)
    assert tr.lbw.size == 2 * 16 + 15 + 2 * 15
    assert tr.shapes["g"]["defects"] == (2, 15) and tr.shapes["g"]["residual"] == (2, 15)
    parts = tr.unpack(np.arange(tr.lbw.size, dtype=float))
    assert parts["X"][1, 0] == 1.0 and parts["U"][0, 0] == 32.0


def test_failure_is_a_result():
    # Contradictory boundary conditions within a bounded control: infeasible, not an exception.
    ocp = _double_integrator("explicit")
    bad = OptimalControlProblem(ocp.name, ocp.form, ocp.state_names, ocp.control_names, ocp.dynamics,
                                ocp.integrand, 0.0, 1.0, control_lower=[-1], control_upper=[1],
                                initial_lower=[0, 0], initial_upper=[0, 0], final_lower=[10, 0],
                                final_upper=[10, 0])
    res = solve(bad, "trapezoidal", 10)
    assert res.status == "not_converged" and not res.success
    assert "Infeasible" in res.return_status or "Restoration" in res.return_status, res.return_status


def test_bad_input():
    ocp = _double_integrator("explicit")
    with pytest.raises(ValueError, match="unknown transcription 'rk45'.*lgr3"):
        solve(ocp, "rk45", 10)
    with pytest.raises(ValueError, match="n_intervals"):
        transcribe(ocp, "lgr3", 0)
    with pytest.raises(ValueError, match="lower bounds exceed upper bounds.*position"):
        OptimalControlProblem("x", "explicit", ("position", "velocity"), ("force",), ocp.dynamics,
                              ocp.integrand, 0, 1, state_lower=[1, 0], state_upper=[0, 1])
    with pytest.raises(ValueError, match="initial guess.*expected 2"):
        solve(ocp, "lgr3", 4, guess=InitialGuess.constant([0.0], [0.0]))


def test_time_limit_is_a_timeout_result():
    res = solve(_lq("implicit"), "lgr3", 400, time_limit=1e-6)
    assert res.status == "timeout" and "WallTime" in res.return_status, res.return_status


@pytest.mark.parametrize("scheme", ["midpoint", "trapezoidal", "lgr3"])
def test_boundary_constraint_links_the_ends(scheme):
    """A boundary function ties the last state to the first: a double integrator that must
    travel 1 m with the same velocity at both ends, from x(0) = 0, spends no effort (u = 0,
    v = 1 throughout); without the boundary the start (v = 0) would already be optimal."""
    x, u, p = ca.MX.sym("x", 2), ca.MX.sym("u"), ca.MX.sym("p", 0)
    dyn = ca.Function("f", [x, u, p], [ca.vertcat(x[1], u)])
    x0, x1 = ca.MX.sym("x0", 2), ca.MX.sym("x1", 2)
    ocp = OptimalControlProblem(
        "periodic", "explicit", ("position", "velocity"), ("force",), dyn,
        ca.Function("L", [x, u, p], [u ** 2]), 0.0, 1.0, initial_lower=[0, -5], initial_upper=[0, 5],
        boundary=ca.Function("b", [x0, x1], [x1 - x0 - ca.DM([1.0, 0.0])]))
    assert ocp.n_boundary == 2
    res = solve(ocp, scheme, 10)
    assert res.status == "ok", res.message
    assert res.X[0, -1] == pytest.approx(1.0, abs=1e-7)
    assert np.allclose(res.X[1], 1.0, atol=1e-6) and abs(res.objective) < 1e-8
    assert res.multipliers["boundary"].shape == (2,)
    with pytest.raises(ValueError, match="boundary must take"):
        OptimalControlProblem("bad", "explicit", ("position", "velocity"), ("force",), dyn,
                              ca.Function("L", [x, u, p], [u ** 2]), 0.0, 1.0,
                              boundary=ca.Function("b", [x0], [x0]))


def test_a_warm_start_resumes_from_a_solution_and_its_multipliers():
    """warm_from: a solve resumed from its own solution and multipliers is done in a few
    iterations at the same objective; one from a problem of another size, or with a solver
    not built for warm starts, is refused naming the fix."""
    from mskbench.formulations.collocation import CollocationSolver
    from mskbench.formulations.collocation.transcribe import WARM_START
    from mskbench.formulations.ocp import kick_time_optimal as K

    ocp = K.build("explicit")
    cold = CollocationSolver(ocp, "backward_euler", 20)
    first = cold.solve(K.linear_guess(ocp))
    assert first.success and first.iterations > 20
    again = CollocationSolver(ocp, "backward_euler", 20, ipopt=WARM_START).solve(warm_from=first)
    assert again.success and again.iterations <= 5, again.iterations
    assert again.objective == pytest.approx(first.objective, rel=1e-6)
    with pytest.raises(ValueError, match="warm_start_init_point"):
        cold.solve(warm_from=first)
    with pytest.raises(ValueError, match="same scheme and mesh"):
        CollocationSolver(ocp, "backward_euler", 21, ipopt=WARM_START).solve(warm_from=first)
