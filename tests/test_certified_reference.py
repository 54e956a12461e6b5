"""Certified references: the two solvers agree on every built-in scenario, a loosened
solver is caught, the disk cache reuses what is the same and never what was edited, and
users' own CasADi models are accepted."""

import subprocess
import sys
from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from mskbench.formulations import PROBLEMS, build_form, cached_form, get_problem
from mskbench.formulations.forms.builders import explicit_from_expressions, implicit_from_expressions
from mskbench.formulations.problems import single_mtu
from mskbench.formulations.model.problem import Actuator, Problem
from mskbench.formulations.model.scenario import ExcitationSchedule, Scenario
from mskbench.reference import ReferenceCache, ReferenceSettings, certified_reference

# stiff_arm's 4 s test takes ~30 s to certify; its short version covers the same model.
SCENARIOS = [(p, s) for p in PROBLEMS for s in get_problem(p).scenarios
             if not (p == "stiff_arm" and s == "ramp")]


@pytest.mark.parametrize("problem,scenario", SCENARIOS)
def test_solvers_agree_on_every_builtin_scenario(problem, scenario):
    p = get_problem(problem)
    ref = certified_reference(p.scenario(scenario), explicit=cached_form(problem, "explicit"),
                              implicit=cached_form(problem, "implicit"))
    print(f"{problem}/{scenario}: {ref.message}")
    assert ref.certified, ref.message
    assert ref.agreement_rad <= 1e-8


def test_loosened_solver_is_caught_as_uncertified():
    p = get_problem("kick_compliant")
    loose = ReferenceSettings(rtol=1e-4, atol=1e-4)
    ref = certified_reference(p.scenario(), explicit=cached_form(p.name, "explicit"), settings=loose)
    assert not ref.certified and "uncertified" in ref.message
    assert ref.agreement_deg > np.degrees(loose.tolerance_rad)


@pytest.mark.parametrize("problem,scenario", [
    ("kick", None), ("kick_compliant", None), ("single_mtu", None),
    pytest.param("stiff_arm", "ramp_short", marks=pytest.mark.nightly),  # ~15 s
    pytest.param("stiff_arm", "ramp", marks=pytest.mark.nightly),        # ~90 s
    pytest.param("chain_n4_m2", None, marks=pytest.mark.nightly)])       # ~20 s
def test_implicit_only_path_matches_the_explicit_path(problem, scenario):
    """IDAS certifies against Radau, and the implicit-only reference (Radau on the Newton
    xdot, IDAS second) lands within 1e-8 relative of the explicit path's reference on every
    built-in problem. On stiff_arm's 4 s ramp IDAS fails to converge, so the implicit-only
    reference is uncertified (secondary failed) but its primary still agrees (measured
    6e-11)."""
    p = get_problem(problem)
    sc = p.scenario(scenario)
    ex, im = cached_form(problem, "explicit"), cached_form(problem, "implicit")
    ref = certified_reference(sc, explicit=ex)
    assert ref.certified, ref.message
    if scenario is None:
        both = certified_reference(sc, explicit=ex, implicit=im, settings=ReferenceSettings(secondary="idas"))
        assert both.secondary == "idas" and both.certified, both.message
    only = certified_reference(sc, implicit=im)
    assert (only.primary, only.secondary) == ("radau_newton", "idas") and only.success, only.message
    if scenario != "ramp":
        assert only.certified, only.message
    idx = list(ex.angle_indices)
    scale = np.max(np.abs(ref.x[:, idx]), axis=0)
    rel = np.max(np.abs(only.x[:, idx] - ref.x[:, idx]) / scale)
    print(f"{problem}/{sc.name}: implicit-only vs explicit path, max relative difference {rel:.2e}; "
          f"{only.message}")
    assert rel <= 1e-8


def _vdpol(y):
    return ca.vertcat(y[1], 1000 * (1 - y[0] ** 2) * y[1] - y[0])


def _hires(y):
    return ca.vertcat(-1.71 * y[0] + 0.43 * y[1] + 8.32 * y[2] + 0.0007,
                      1.71 * y[0] - 8.75 * y[1],
                      -10.03 * y[2] + 0.43 * y[3] + 0.035 * y[4],
                      8.32 * y[1] + 1.71 * y[2] - 1.12 * y[3],
                      -1.745 * y[4] + 0.43 * y[5] + 0.43 * y[6],
                      -280 * y[5] * y[7] + 0.69 * y[3] + 1.71 * y[4] - 0.43 * y[5] + 0.69 * y[6],
                      280 * y[5] * y[7] - 1.81 * y[6],
                      -280 * y[5] * y[7] + 1.81 * y[6])


def _orego(y):
    return ca.vertcat(77.27 * (y[1] + y[0] * (1 - 8.375e-6 * y[0] - y[1])),
                      (y[2] - (1 + y[0]) * y[1]) / 77.27,
                      0.161 * (y[0] - y[2]))


def _rober(y):
    return ca.vertcat(-0.04 * y[0] + 1e4 * y[1] * y[2],
                      0.04 * y[0] - 1e4 * y[1] * y[2] - 3e7 * y[1] ** 2,
                      3e7 * y[1] ** 2)


# Stiff IVPs with published end values: F. Mazzia and C. Magherini, "Test Set for Initial
# Value Problem Solvers", release 2.4 (University of Bari, 2008), problems VDPOL, HIRES,
# OREGO and ROBER: (rhs, y0, t_end, reference grid step, atol, y(t_end)).
TEST_SET = {
    "hires": (_hires, (1, 0, 0, 0, 0, 0, 0, 0.0057), 321.8122, 0.1, 1e-10,
              (0.7371312573325668e-3, 0.1442485726316185e-3, 0.5888729740967575e-4, 0.1175651343283149e-2,
               0.2386356198831331e-2, 0.6238968252742796e-2, 0.2849998395185769e-2, 0.2850001604814231e-2)),
    "vdpol": (_vdpol, (2.0, 0.0), 2000.0, 1.0, 1e-10, (0.1706167732170469e1, -0.8928097010248125e-3)),
    "orego": (_orego, (1.0, 2.0, 3.0), 360.0, 0.1, 1e-10,
              (0.1000814870318523e1, 0.1228178521549917e4, 0.1320554942846706e3)),
    "rober": (_rober, (1.0, 0.0, 0.0), 1e11, 1e8, 1e-20,
              (0.2083340149701255e-7, 0.8333360770334713e-13, 0.9999999791665050)),
}


def test_set_forms(name):
    """(explicit form, implicit form, scenario) of test-set problem ``name`` as a user writes
    them: the implicit one with a constant non-diagonal mass matrix and a term nonlinear in
    xdot (M v + 0.1 tanh(v) is strictly monotone, so xdot = F(x) is its only root), so Newton
    iterates and IDAS sees a true implicit residual."""
    f, y0, t_end = TEST_SET[name][:3]
    n = len(y0)
    x, xd, u = ca.SX.sym("x", n), ca.SX.sym("xd", n), ca.SX.sym("u", 1)
    ode = explicit_from_expressions(x, u, f(x), name=name)
    M = ca.DM.eye(n) + 0.5 * ca.DM.ones(n, n) / n
    dae = implicit_from_expressions(x, xd, u, M @ (xd - f(x)) + 0.1 * (ca.tanh(xd) - ca.tanh(f(x))), name=name)
    return ode, dae, Scenario(name, "Test Set for IVP Solvers", t_end, y0, ExcitationSchedule((0.0,), ((0.0,),)))


test_set_forms.__test__ = False  # a helper, not a test


@pytest.mark.parametrize("name", ["hires", pytest.param("vdpol", marks=pytest.mark.nightly),
                                  pytest.param("orego", marks=pytest.mark.nightly),
                                  pytest.param("rober", marks=pytest.mark.nightly)])
def test_stiff_test_set_through_the_user_model_api(name):
    """Both paths reach the published end values (mixed error |y - y_ref| / (1 + |y_ref|),
    the test set's measure at atol = rtol) to 1e-9, and the implicit-only reference lies
    within 1e-8 relative (to each state's largest magnitude) of the explicit path's
    everywhere. HIRES certifies on both paths, ROBER on the explicit one (IDAS fails at
    t = 0); on van der Pol and OREGO the BDF second opinions differ at the fast fronts, and
    each reference says so."""
    _, _, _, grid_step, atol, published = TEST_SET[name]
    ode, dae, sc = test_set_forms(name)
    settings = ReferenceSettings(grid_step=grid_step, atol=atol)
    explicit = certified_reference(sc, explicit=ode, settings=settings)
    only = certified_reference(sc, implicit=dae, settings=settings)
    published = np.array(published)
    scale = np.max(np.abs(explicit.x), axis=0)
    rel = float(np.max(np.abs(only.x - explicit.x) / scale))
    mixed = {label: float(np.max(np.abs(r.x[-1] - published) / (1 + np.abs(published))))
             for label, r in (("explicit", explicit), ("implicit-only", only))}
    print(f"{name}: end-value mixed error {mixed}; implicit-only vs explicit {rel:.2e}; "
          f"{explicit.message}; {only.message}")
    assert explicit.success and only.success and only.primary == "radau_newton"
    assert max(mixed.values()) <= 1e-9
    assert rel <= 1e-8
    if name == "hires":
        assert explicit.certified and only.certified, (explicit.message, only.message)
    if name == "rober":
        assert explicit.certified and not only.certified and "idas failed" in only.message


def test_uncertified_reference_is_flagged_on_every_error(tmp_path):
    from mskbench.bench.sweeps import Case, RunContext, execute_case

    ctx = RunContext(settings=ReferenceSettings(rtol=1e-4, atol=1e-4))
    rows, _ = execute_case(Case("kick_compliant", "explicit", "rk4", 1e-3), ctx)
    errs = [r for r in rows if r.metric == "rms_error_deg"]
    assert errs and all("uncertified" in r.message and r.params["reference_certified"] is False
                        for r in errs)


def test_cache_reuses_and_keys_on_model_scenario_settings(tmp_path):
    cache = ReferenceCache(tmp_path)
    p = get_problem("single_mtu")
    ex, im = cached_form(p.name, "explicit"), cached_form(p.name, "implicit")
    sc = p.scenario()
    a = certified_reference(sc, explicit=ex, implicit=im, cache=cache)
    b = certified_reference(sc, explicit=ex, implicit=im, cache=cache)
    assert not a.from_cache and b.from_cache and a.key == b.key
    np.testing.assert_array_equal(a.x, b.x)
    assert len(list(tmp_path.glob("*.npz"))) == 1
    # An edited model (a stronger muscle) gets another key.
    stronger = replace(single_mtu.MUSCLE, max_isometric_force=1001.0)
    p2 = Problem(p.name, p.description, p.skeleton, (Actuator(stronger, p.actuators[0].path),),
                 p.passive_torque, p.coordinate_bounds)
    k2 = cache.key(sc, ReferenceSettings(), explicit=build_form(p2, "explicit"),
                   implicit=build_form(p2, "implicit"))
    assert k2 != a.key
    # Another scenario or other settings get another key.
    sc2 = replace(sc, duration=0.9)
    assert cache.key(sc2, ReferenceSettings(), explicit=ex, implicit=im) != a.key
    assert cache.key(sc, ReferenceSettings(rtol=1e-9), explicit=ex, implicit=im) != a.key


def test_cache_key_is_stable_across_processes(tmp_path):
    code = ("from mskbench.formulations import get_problem, cached_form; from mskbench.reference import "
            "ReferenceCache, ReferenceSettings; p = get_problem('kick'); "
            "print(ReferenceCache('.').key(p.scenario(), ReferenceSettings(), "
            "explicit=cached_form('kick', 'explicit'), implicit=cached_form('kick', 'implicit')))")
    keys = {subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           check=True).stdout.strip() for _ in range(2)}
    p = get_problem("kick")
    here = ReferenceCache(".").key(p.scenario(), ReferenceSettings(),
                                   explicit=cached_form("kick", "explicit"),
                                   implicit=cached_form("kick", "implicit"))
    assert keys == {here}


def _oscillator():
    x, xd, u = ca.SX.sym("x", 2), ca.SX.sym("xd", 2), ca.SX.sym("u", 1)
    rhs = ca.vertcat(x[1], -4 * x[0] - 0.4 * x[1] + u)
    return (explicit_from_expressions(x, u, rhs, angle_indices=[0]),
            implicit_from_expressions(x, xd, u, xd - rhs, angle_indices=[0]))


@pytest.mark.parametrize("forms", ["explicit", "implicit", "both"])
def test_user_defined_models(forms):
    ex, im = _oscillator()
    sc = Scenario("s", "", 2.0, (1.0, 0.0), ExcitationSchedule((0.0,), ((0.5,),)))
    kw = {"explicit": {"explicit": ex}, "implicit": {"implicit": im},
          "both": {"explicit": ex, "implicit": im}}[forms]
    ref = certified_reference(sc, **kw)
    assert ref.certified, ref.message
    # Against the closed form of x'' + 0.4 x' + 4 x = 0.5, x(0) = 1, x'(0) = 0.
    t = np.linspace(0, 2, 41)
    wd, s = np.sqrt(4 - 0.04), 0.2
    xs = 0.125 + np.exp(-s * t) * (0.875 * np.cos(wd * t) + 0.875 * s / wd * np.sin(wd * t))
    np.testing.assert_allclose(ref(t)[:, 0], xs, atol=1e-8)


def test_bad_reference_input():
    ex, im = _oscillator()
    sc = Scenario("s", "", 1.0, (1.0,), ExcitationSchedule((0.0,), ((0.5,),)))
    with pytest.raises(ValueError, match="explicit= and/or implicit="):
        certified_reference(sc)
    with pytest.raises(ValueError, match="initial states"):
        certified_reference(sc, explicit=ex)
    with pytest.raises(ValueError, match="explicit= must be an explicit form"):
        certified_reference(sc, explicit=im)
    with pytest.raises(ValueError, match="grid_step"):
        ReferenceSettings(grid_step=0.0)
    ok = Scenario("s", "", 1.0, (1.0, 0.0), ExcitationSchedule((0.0,), ((0.5,),)))
    with pytest.raises(ValueError, match="primary is radau_newton; choose secondary='idas'"):
        certified_reference(ok, implicit=im, settings=ReferenceSettings(secondary="radau_newton"))
    with pytest.raises(ValueError, match="secondary solver 'cvodes' needs the explicit form"):
        certified_reference(ok, implicit=im, settings=ReferenceSettings(secondary="cvodes"))
    with pytest.raises(ValueError, match="xdot must have the shape"):
        explicit_from_expressions(ca.SX.sym("x", 2), ca.SX.sym("u", 1), ca.SX.sym("y", 3))


def test_certification_scales_with_states_of_order_1e3():
    """A user model whose 'angle' is of order 3000: both solvers agree to about 1e-9 relative
    (4.6e-6 absolute, measured), which the relative part of the criterion accepts and a
    purely absolute 1e-8 would not."""
    import casadi as ca

    from mskbench.formulations.forms.builders import explicit_from_expressions, implicit_from_expressions
    from mskbench.formulations.model.scenario import ExcitationSchedule, Scenario

    x, xd, u = ca.SX.sym("x", 2), ca.SX.sym("xd", 2), ca.SX.sym("u", 1)
    rhs = ca.vertcat(x[1], -4 * x[0] - 0.4 * x[1] + 4000 * u)
    ode = explicit_from_expressions(x, u, rhs, angle_indices=[0], name="big_states")
    dae = implicit_from_expressions(x, xd, u, xd - rhs, angle_indices=[0], name="big_states")
    sc = Scenario("s", "", 2.0, (3000.0, 0.0), ExcitationSchedule((0.0,), ((0.5,),)))
    ref = certified_reference(sc, explicit=ode, implicit=dae)
    assert ref.certified, ref.message
    absolute = certified_reference(sc, explicit=ode, implicit=dae, settings=ReferenceSettings(tolerance_rel=0.0))
    assert not absolute.certified and absolute.agreement_rad == ref.agreement_rad
    with pytest.raises(ValueError, match="tolerance_rel"):
        ReferenceSettings(tolerance_rel=-1.0)
