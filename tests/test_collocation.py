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


def _free_duration_problem(form: str, phase: bool = True, T: float | None = None) -> OptimalControlProblem:
    """Travel at mean speed v = 1 in a window T, tracking the velocity profile
    r(phi) = 1 + sin(2 pi phi) given in phase, x' = s, s' = a, s periodic:
    min mean_T [(s - r)^2 + W a^2] + C T. Free T (``T`` None) with the data in phase, the mean
    as the problem's ``average_cost`` and the distance a boundary of t_final; a fixed T the
    same problem written by hand in time (data r(t / T), the integrand divided by T, the
    distance a constant)."""
    x, a, p, xd = ca.MX.sym("x", 2), ca.MX.sym("a"), ca.MX.sym("p", 1), ca.MX.sym("xd", 2)
    rhs = ca.vertcat(x[1], a)
    dyn = (ca.Function("f", [x, a, p], [rhs]) if form == "explicit"
           else ca.Function("f", [x, xd, a, p], [xd - rhs]))
    x0, x1, tf = ca.MX.sym("x0", 2), ca.MX.sym("x1", 2), ca.MX.sym("tf")
    L = (x[1] - p) ** 2 + FREE_W * a ** 2
    common = {"initial_lower": [0, -5], "initial_upper": [0, 5],
              "terminal_cost": ca.Function("c", [x1, tf], [FREE_C * tf])}
    if T is None:
        return OptimalControlProblem(
            "free_duration", form, ("position", "velocity"), ("acceleration",), dyn, ca.Function("L", [x, a, p], [L]),
            0.0, 1.5, data=lambda phi: (1 + np.sin(2 * np.pi * np.asarray(phi)))[None, :], n_data=1,
            data_clock="phase" if phase else "time", free_final_time=(0.5, 5.0), average_cost=True,
            boundary=ca.Function("b", [x0, x1, tf], [x1 - x0 - ca.vertcat(tf, 0)]), **common)
    return OptimalControlProblem(
        "fixed_duration", form, ("position", "velocity"), ("acceleration",), dyn, ca.Function("L", [x, a, p], [L / T]),
        0.0, T, data=lambda t: (1 + np.sin(2 * np.pi * np.asarray(t) / T))[None, :], n_data=1,
        boundary=ca.Function("b", [x0, x1], [x1 - x0 - ca.DM([T, 0])]), **common)


FREE_W, FREE_C = 0.05, 0.1


def _free_duration_optimum() -> tuple[float, float]:
    """The closed-form optimum: the DC of s fixed at v by the distance, the sine mode
    answered by s = v + B sin(w t), B = 1 / (1 + W w^2), w = 2 pi / T; its mean cost
    (1/2) W w^2 / (1 + W w^2), plus C T, minimised over T."""
    from scipy.optimize import minimize_scalar

    def J(T):
        ww = FREE_W * (2 * np.pi / T) ** 2
        return 0.5 * ww / (1 + ww) + FREE_C * T

    r = minimize_scalar(J, bounds=(0.5, 5.0), method="bounded", options={"xatol": 1e-10})
    return float(r.x), float(r.fun)


@pytest.mark.parametrize("form", ["explicit", "implicit"])
def test_a_free_duration_with_data_in_phase_reaches_the_closed_form_optimum(form):
    """A free final time with time-varying data (in phase), a mean cost and a boundary of the
    final time: the duration and cost the closed form gives (T* 2.120, J* 0.3646, within
    the scheme's error at 40 LGR intervals), and a fixed-duration solve at T* written by hand
    in time reaches the same cost and trajectory."""
    T_star, J_star = _free_duration_optimum()
    res = solve(_free_duration_problem(form), "lgr3", 40)
    assert res.status == "ok", res.message
    assert res.tf == pytest.approx(T_star, rel=1e-4) and res.objective == pytest.approx(J_star, rel=1e-6)
    fixed = solve(_free_duration_problem(form, T=res.tf), "lgr3", 40)
    assert fixed.status == "ok" and fixed.objective == pytest.approx(res.objective, rel=1e-8)
    assert np.allclose(fixed.X, res.X, atol=1e-6)
    # the sine mode's amplitude B = 1 / (1 + W w^2)
    B = 1 / (1 + FREE_W * (2 * np.pi / T_star) ** 2)
    assert np.ptp(res.X[1]) / 2 == pytest.approx(B, rel=1e-3)


def test_a_free_duration_on_the_stage_ordered_transcription_matches():
    """FATROP on the stage-ordered layout carries the free final time to the boundary and
    the phase data: the same optimum as IPOPT on the same scheme."""
    from mskbench.formulations.collocation import CollocationSolver

    ocp = _free_duration_problem("implicit")
    ref = solve(ocp, "midpoint", 30)
    res = CollocationSolver(ocp, "midpoint", 30, solver="fatrop-stages").solve()
    assert ref.status == "ok" and res.status == "ok", (ref.message, res.message)
    # the cost is flat in T near its optimum (FATROP: T within 1e-5, the objective within 1e-8)
    assert res.tf == pytest.approx(ref.tf, rel=1e-5) and res.objective == pytest.approx(ref.objective, rel=1e-8)


def test_a_free_duration_with_data_in_time_is_refused():
    with pytest.raises(ValueError, match="data_clock='phase'"):
        _free_duration_problem("explicit", phase=False)
    ocp = _free_duration_problem("explicit")
    with pytest.raises(ValueError, match="free_final_time must be"):
        OptimalControlProblem("bad", "explicit", ocp.state_names, ocp.control_names, ocp.dynamics,
                              ocp.integrand, 0.0, 1.0, free_final_time=(-1.0, 2.0))
    with pytest.raises(ValueError, match="data_clock must be"):
        OptimalControlProblem("bad", "explicit", ocp.state_names, ocp.control_names, ocp.dynamics,
                              ocp.integrand, 0.0, 1.0, data_clock="percent")
