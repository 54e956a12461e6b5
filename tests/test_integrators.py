"""Fixed-step integrators: observed order against the stiff reference, the step
contract (form refusal, bad steps) and failures recorded as statuses."""

from dataclasses import replace

import numpy as np
import pytest

from mskbench.bench.methods import METHODS, BackwardEuler, FormMismatchError, get_integrator, simulate
from mskbench.bench.sweeps import angle_errors_deg
from mskbench.formulations import cached_form, get_problem
from mskbench.formulations.model.scenario import ExcitationSchedule
from mskbench.reference import stiff_reference

# Steps per method for the order test on kick_compliant: in the asymptotic range and stable.
ORDER_STEPS = {"explicit_euler": (4e-4, 2e-4, 1e-4), "backward_euler": (4e-3, 2e-3, 1e-3),
               "rk4": (1e-3, 5e-4, 2.5e-4), "implicit_midpoint": (4e-3, 2e-3, 1e-3),
               "rosenbrock1": (4e-3, 2e-3, 1e-3), "rosenbrock1_exact_u": (4e-3, 2e-3, 1e-3),
               "linearized_midpoint": (4e-3, 2e-3, 1e-3),
               "ros2": (5e-4, 2.5e-4, 1.25e-4),
               # The 3rd/4th-order stiff methods reach their orders only at small steps on
               # this stiff problem (measured slopes, halving from 10 ms: rodas3 2.4, 2.4,
               # 2.5, 2.8, 3.1; rodas4 2.4, 2.6, 3.7, 4.0, 4.2; sdirk3 2.5, 3.1, 1.6, 2.1,
               # 2.6, 2.8, 2.9, 2.9 down to 39 us).
               "rodas3": (1.25e-3, 6.25e-4, 3.125e-4), "rodas4": (2.5e-3, 1.25e-3, 6.25e-4),
               "sdirk3": (3.125e-4, 1.5625e-4, 7.8125e-5)}
ORDER_BAND = 0.3  # observed order within +-0.3 of the declared one


@pytest.fixture(scope="module")
def smooth_case():
    """kick_compliant under constant excitation for 0.2 s: smooth, so orders are clean.
    (kick itself has the kinked force-velocity curve of paper 002 eq. 4 at v = 0, which
    lowers RK4's observed order to about 3.3.)"""
    p = get_problem("kick_compliant")
    sc = replace(p.scenario(), name="const", duration=0.2,
                 excitation=ExcitationSchedule((0.0,), ((0.3,) * p.n_muscles,)))
    ref = stiff_reference(cached_form(p.name, "explicit"), sc, rtol=1e-12, atol=1e-12)
    assert ref.success
    return p, sc, ref


@pytest.mark.parametrize("method", [n for n, c in METHODS.items() if c.form_kind != "mujoco"])
def test_observed_order_matches_declared(method, smooth_case):
    # MuJoCo's integrators are measured on a MuJoCo oscillator (test_known_solutions) and,
    # with actuator states, in test_mujoco_form (first order: MuJoCo steps them by Euler).
    p, sc, ref = smooth_case
    cls = METHODS[method]
    steps = ORDER_STEPS[method]
    errors = []
    for h in steps:
        res = simulate(cached_form(p.name, cls.form_kind), method, sc, h)
        assert res.status == "ok", res.message
        errors.append(angle_errors_deg(res, ref)[0])
    slope = np.polyfit(np.log(steps), np.log(errors), 1)[0]
    print(f"kick_compliant {method}: errors {errors} deg, observed order {slope:.3f} "
          f"(declared {cls.order})")
    assert abs(slope - cls.order) <= ORDER_BAND


def test_every_integrator_declares_order_form_and_stability():
    for name, cls in METHODS.items():
        assert cls.name == name and cls.order >= 1 and cls.form_kind in ("explicit", "implicit", "mujoco")
        assert cls.family in ("erk", "dirk", "rosenbrock", "mujoco") and cls.description
        assert not (cls.l_stable and not cls.a_stable)  # L-stability implies A-stability
    assert {n for n, c in METHODS.items() if c.l_stable} == {"backward_euler", "sdirk3", "rosenbrock1",
                                                             "rosenbrock1_exact_u", "ros2", "rodas3", "rodas4"}


def test_wrong_form_refused_with_what_would_work():
    with pytest.raises(FormMismatchError, match="needs the explicit form.*backward_euler"):
        get_integrator("rk4", cached_form("kick", "implicit"))
    for name in ("backward_euler", "implicit_midpoint", "rosenbrock1", "ros2"):
        with pytest.raises(FormMismatchError, match="explicit_euler, rk4"):
            get_integrator(name, cached_form("kick", "explicit"))


@pytest.mark.parametrize("step", [0.0, -1e-3, float("nan"), float("inf"), "0.001"])
def test_bad_step_rejected(step):
    p = get_problem("single_mtu")
    with pytest.raises(ValueError, match="step"):
        simulate(cached_form(p.name, "explicit"), "rk4", p.scenario(), step)


def test_unknown_method_rejected():
    with pytest.raises(ValueError, match="valid methods: explicit_euler, rk4, backward_euler, "
                                         "implicit_midpoint, linearized_midpoint, sdirk3, rosenbrock1, "
                                         "rosenbrock1_exact_u, ros2, rodas3, rodas4"):
        get_integrator("rk45", cached_form("kick", "explicit"))


def test_divergence_is_a_status_not_a_crash():
    p = get_problem("kick_compliant")
    res = simulate(cached_form(p.name, "explicit"), "explicit_euler", p.scenario(), 1e-2)
    assert res.status == "unstable" and "diverged" in res.message
    assert np.all(np.isfinite(res.x))  # what is kept is the part before divergence
    # The implicit method is stable at the same step.
    assert simulate(cached_form(p.name, "implicit"), "backward_euler", p.scenario(), 1e-2).status == "ok"


def test_newton_failure_is_not_converged(monkeypatch):
    from mskbench.bench.methods.newton import NewtonSettings

    monkeypatch.setattr(BackwardEuler, "newton_settings", NewtonSettings(max_iterations=1))
    p = get_problem("kick")
    res = simulate(cached_form(p.name, "implicit"), "backward_euler", p.scenario(), 1e-2)
    assert res.status == "not_converged" and "Newton" in res.message


def test_time_limit_gives_timeout():
    p = get_problem("kick")
    res = simulate(cached_form(p.name, "implicit"), "backward_euler", p.scenario(), 1e-5,
                   time_limit=0.05)
    assert res.status == "timeout" and res.n_steps < 50000


def test_newton_iterations_counted():
    p = get_problem("kick_compliant")
    res = simulate(cached_form(p.name, "implicit"), "backward_euler", p.scenario(), 1e-3)
    assert res.status == "ok" and res.n_steps <= res.newton_iterations <= 20 * res.n_steps
