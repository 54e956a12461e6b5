"""Adaptive solvers as benchmarked methods: accuracy against a closed-form solution,
their evaluation counts, failures recorded as statuses, bad input refused."""

import casadi as ca
import numpy as np
import pytest

from mskbench.bench.methods.adaptive import ADAPTIVE_METHODS, solve_adaptive
from mskbench.formulations.forms.builders import explicit_from_expressions, implicit_from_expressions
from mskbench.formulations.model.scenario import ExcitationSchedule, Scenario
from test_known_solutions import SCENARIO, exact, oscillator_forms


@pytest.mark.parametrize("method", list(ADAPTIVE_METHODS))
def test_adaptive_method_converges_in_its_tolerance(method):
    ex, im = oscillator_forms()
    form = ex if ADAPTIVE_METHODS[method].form_kind == "explicit" else im
    errors = []
    for rtol in (1e-4, 1e-8):
        res = solve_adaptive(form, SCENARIO, method, rtol)
        assert res.status == "ok", res.message
        errors.append(float(np.max(np.abs(res.x[:, 0] - exact(res.t)))))
        st = res.stats
        assert st["n_steps"] > 0 and st["n_rhs"] >= st["n_steps"]
        if ADAPTIVE_METHODS[method].library == "scipy":
            assert 0 < st["min_step_s"] <= SCENARIO.duration and st["n_rejected"] is None
        else:
            assert st["n_rejected"] >= 0 and st["min_step_s"] is None
    print(f"{method}: max errors {errors}")
    assert errors[1] < 1e-5 and errors[1] < errors[0] / 10


@pytest.mark.parametrize("method", ["scipy_radau", "cvodes_bdf", "idas"])
def test_a_solution_that_blows_up_is_a_recorded_failure(method):
    """x' = x^2, x(0) = 1 blows up at t = 1 s: the solver stops, with a status."""
    x, xd, u = ca.SX.sym("x", 1), ca.SX.sym("xd", 1), ca.SX.sym("u", 1)
    form = (explicit_from_expressions(x, u, x ** 2, name="blowup") if method != "idas"
            else implicit_from_expressions(x, xd, u, xd - x ** 2, name="blowup"))
    sc = Scenario("blowup", "", 2.0, (1.0,), ExcitationSchedule((0.0,), ((0.0,),)))
    res = solve_adaptive(form, sc, method, 1e-6, time_limit=30.0)
    assert res.status == "not_converged" and res.message, (res.status, res.message)


def test_bad_input_is_refused_naming_the_choices():
    ex, im = oscillator_forms()
    with pytest.raises(ValueError, match="valid: cvodes_bdf"):
        solve_adaptive(ex, SCENARIO, "rk45", 1e-6)
    with pytest.raises(ValueError, match="needs the implicit form"):
        solve_adaptive(ex, SCENARIO, "idas", 1e-6)
    with pytest.raises(ValueError, match="rtol"):
        solve_adaptive(ex, SCENARIO, "cvodes_bdf", -1.0)


def test_jacobian_spectrum_of_the_oscillator_is_its_closed_form():
    """x'' + 2 zeta omega x' + omega^2 x = ...: lambda = -zeta omega +- i omega sqrt(1 - zeta^2),
    |lambda| = omega, explicit Euler stable for h <= 2 zeta / omega."""
    from mskbench.bench.studies.stiffness import jacobian_spectrum
    from test_known_solutions import OMEGA, ZETA

    ex, _ = oscillator_forms()
    t = np.linspace(0.0, SCENARIO.duration, 5)
    spec = jacobian_spectrum(ex, SCENARIO, t, np.zeros((t.size, 2)))
    assert spec["eig_max_abs"] == pytest.approx(OMEGA, rel=1e-12)
    assert spec["eig_min_real"] == pytest.approx(-ZETA * OMEGA, rel=1e-12)
    assert spec["euler_step_bound_s"] == pytest.approx(2 * ZETA / OMEGA, rel=1e-12)
    assert spec["stiffness_ratio"] == pytest.approx(1.0)


def test_a_sundials_call_past_its_limit_is_killed_and_recorded():
    """SUNDIALS cannot be interrupted, so a limited run goes in a forked child: past the wall
    limit it is killed (timeout), an exception in it is a failure, a result comes back whole."""
    import time

    from mskbench.bench.methods.bounded import run_bounded

    start = time.monotonic()
    assert run_bounded(lambda: time.sleep(60), 1.0)[:2] == (None, "timeout")
    assert time.monotonic() - start < 10
    value, status, message = run_bounded(lambda: 1 / 0, 5.0)
    assert (value, status) == (None, "failed") and "ZeroDivisionError" in message
    value, status, _ = run_bounded(lambda: np.arange(5.0), 5.0)
    assert status == "ok" and value.tolist() == [0.0, 1.0, 2.0, 3.0, 4.0]


@pytest.mark.parametrize("name", ["orego", "vdpol"])
def test_idas_compares_as_a_method_with_cvodes_on_the_stiff_test_set(name):
    """Through the user-model API at rtol 1e-8 with 1001 outputs, IDAS on the implicit form
    finishes OREGO and VDPOL like CVODES-BDF on the explicit one: steps within 1.5x and end
    values within 1e-5 mixed error of the published ones. With the embedding's algebraic
    z = xdot in its error test, IDAS stopped here ('mxstep steps taken before reaching
    tout' on OREGO at t = 23.3 s; on VDPOL 17 575 steps against CVODES' 1808, measured)."""
    from test_certified_reference import TEST_SET, test_set_forms

    published = TEST_SET[name][5]
    ode, dae, sc = test_set_forms(name)
    grid = np.linspace(0.0, sc.duration, 1001)
    pub = np.array(published)
    got = {m: solve_adaptive(form, sc, m, 1e-8, grid=grid, time_limit=120.0)
           for m, form in (("cvodes_bdf", ode), ("idas", dae))}
    for m, r in got.items():
        assert r.status == "ok", (m, r.message)
        assert np.max(np.abs(r.x[-1] - pub) / (1 + np.abs(pub))) < 1e-5, m
    assert got["idas"].stats["n_steps"] <= 1.5 * got["cvodes_bdf"].stats["n_steps"]


@pytest.mark.parametrize("name", ["hires", "vdpol", "orego", "rober"])
def test_idas_solves_the_stiff_test_set_at_a_tight_absolute_tolerance(name):
    """Issue 43: at rtol 1e-8 and atol = rtol x 1e-6 (ROBER's and HIRES' components span 10
    and more decades), the ``idas`` method finishes where CVODES-BDF does, its end values
    within 1e-5 mixed error of the published ones. Left to IDAS's own first step it failed
    its error test at t = 0 on all four (h down to 6e-10 on VDPOL); the first step is now
    set from the state and its consistent derivative (``idas_first_step``)."""
    from test_certified_reference import TEST_SET, test_set_forms

    from mskbench.bench.methods.adaptive import idas_first_step

    ode, dae, sc = test_set_forms(name)
    grid = np.linspace(0.0, sc.duration, 201)
    pub = np.array(TEST_SET[name][5])
    for method, form in (("cvodes_bdf", ode), ("idas", dae)):
        r = solve_adaptive(form, sc, method, 1e-8, atol=1e-14, grid=grid, time_limit=120.0)
        assert r.status == "ok", (method, r.message)
        assert np.max(np.abs(r.x[-1] - pub) / (1 + np.abs(pub))) < 1e-5, (method, r.x[-1])
    x0 = np.array(sc.initial_state, float)
    h = idas_first_step(x0, x0 * 0 + 1e3, 1e-8, 1e-14, 0.0, sc.duration)
    assert 1e-14 <= h <= 1e-3 * sc.duration


def test_explicit_runge_kutta_pairs_report_their_mean_step():
    """RK23 (MATLAB's ode23 pair) at MATLAB's default tolerances: the mean step is the span
    over the steps, and the right-hand side ran compiled where a compiler runs."""
    from mskbench.bench.methods.adaptive import MATLAB_DEFAULTS

    ex, _ = oscillator_forms()
    res = solve_adaptive(ex, SCENARIO, "scipy_rk23", MATLAB_DEFAULTS["rtol"], atol=MATLAB_DEFAULTS["atol"])
    assert res.status == "ok"
    assert res.stats["mean_step_s"] == pytest.approx(SCENARIO.duration / res.stats["n_steps"])
    assert res.stats["rhs"] in ("compiled", "vm") and res.stats["n_jac"] == 0
    assert float(np.max(np.abs(res.x[:, 0] - exact(res.t)))) < 1e-2
