"""Certified references: the two solvers agree on every built-in scenario, a loosened
solver is caught, the disk cache reuses what is the same and never what was edited, and
users' own CasADi models are accepted."""

import subprocess
import sys
from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from formulations import PROBLEMS, build_form, cached_form, get_problem
from formulations.forms import explicit_from_expressions, implicit_from_expressions
from formulations.problems import single_mtu
from formulations.problems.base import Actuator, Problem
from formulations.scenario import ExcitationSchedule, Scenario
from reference import ReferenceCache, ReferenceSettings, certified_reference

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


@pytest.mark.parametrize("problem", ["kick", "kick_compliant", "single_mtu"])
def test_idas_on_the_implicit_form_agrees(problem):
    """IDAS certifies against Radau, and the implicit-only path (IDAS primary) lands within
    1e-8 relative of the explicit path's reference (kick included: its force-velocity kink
    cost IDAS 5.4e-6 deg before the state derivatives left its error test)."""
    p = get_problem(problem)
    ex, im = cached_form(problem, "explicit"), cached_form(problem, "implicit")
    ref = certified_reference(p.scenario(), explicit=ex, implicit=im, settings=ReferenceSettings(secondary="idas"))
    assert ref.secondary == "idas" and ref.certified, ref.message
    only = certified_reference(p.scenario(), implicit=im)
    assert only.primary == "idas" and only.certified, only.message
    idx = list(ex.angle_indices)
    scale = np.max(np.abs(ref.x[:, idx]), axis=0)
    rel = np.max(np.abs(only.x[:, idx] - ref.x[:, idx]) / scale)
    print(f"{problem}: implicit-only vs explicit path, max relative difference {rel:.2e}")
    assert rel <= 1e-8


def test_uncertified_reference_is_flagged_on_every_error(tmp_path):
    from bench.runner import Case, RunContext, execute_case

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
    code = ("from formulations import get_problem, cached_form; from reference import "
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
    with pytest.raises(ValueError, match="xdot must have the shape"):
        explicit_from_expressions(ca.SX.sym("x", 2), ca.SX.sym("u", 1), ca.SX.sym("y", 3))


def test_certification_scales_with_states_of_order_1e3():
    """A user model whose 'angle' is of order 3000: both solvers agree to about 1e-9 relative
    (4.6e-6 absolute, measured), which the relative part of the criterion accepts and a
    purely absolute 1e-8 would not."""
    import casadi as ca

    from formulations.forms import explicit_from_expressions, implicit_from_expressions
    from formulations.scenario import ExcitationSchedule, Scenario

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
