"""Integrators on problems with known solutions: observed order on a driven damped
oscillator (closed form), and the stability claims of paper 000 on the stiff linear test
equation. Both problems are user-defined CasADi expressions, so this also exercises the
user-model API."""

import math

import casadi as ca
import numpy as np
import pytest

from mskbench.bench.methods import METHODS, simulate
from mskbench.formulations.forms.builders import explicit_from_expressions, implicit_from_expressions
from mskbench.formulations.model.scenario import ExcitationSchedule, Scenario

OMEGA, ZETA, T = 2 * math.pi, 0.1, 2.0  # rad/s, damping ratio, s
C = 1.0 / T                             # forcing u(t) = C t, in [0, 1] over the scenario


def oscillator_forms():
    """x'' + 2 zeta omega x' + omega^2 x = omega^2 u(t)."""
    x, xd, u = ca.SX.sym("x", 2), ca.SX.sym("xd", 2), ca.SX.sym("u", 1)
    rhs = ca.vertcat(x[1], -2 * ZETA * OMEGA * x[1] - OMEGA ** 2 * x[0] + OMEGA ** 2 * u)
    return (explicit_from_expressions(x, u, rhs, name="oscillator", angle_indices=[0]),
            implicit_from_expressions(x, xd, u, xd - rhs, name="oscillator", angle_indices=[0]))


def exact(t, x0=1.0, v0=0.0):
    """Closed form: particular solution C (t - 2 zeta / omega) plus the homogeneous part."""
    wd = OMEGA * math.sqrt(1 - ZETA ** 2)
    xp0, vp = -2 * ZETA * C / OMEGA, C
    A = x0 - xp0
    B = (v0 - vp + ZETA * OMEGA * A) / wd
    return C * (t - 2 * ZETA / OMEGA) + np.exp(-ZETA * OMEGA * t) * (A * np.cos(wd * t) + B * np.sin(wd * t))


SCENARIO = Scenario("ramp_forcing", "", T, (1.0, 0.0), ExcitationSchedule((0.0, T), ((0.0,), (1.0,))))
STEPS = {1: (0.004, 0.002, 0.001), 2: (0.02, 0.01, 0.005), 3: (0.02, 0.01, 0.005), 4: (0.04, 0.02, 0.01)}


def assert_observed_order(form, method, scenario, solution, label):
    """Regress log RMS error on log step; the slope must be within 0.3 of the declared order."""
    cls = METHODS[method]
    steps = STEPS[cls.order]
    errors = []
    for h in steps:
        res = simulate(form, method, scenario, h)
        assert res.status == "ok", res.message
        errors.append(float(np.sqrt(np.mean((res.x[:, 0] - solution(res.t)) ** 2))))
    slope = np.polyfit(np.log(steps), np.log(errors), 1)[0]
    print(f"{label} {method}: RMS errors {errors}, observed order {slope:.3f} (declared {cls.order})")
    assert abs(slope - cls.order) <= 0.3


@pytest.mark.parametrize("method", [n for n, c in METHODS.items() if c.form_kind != "mujoco"])
def test_observed_order_on_closed_form_solution(method):
    ex, im = oscillator_forms()
    form = ex if METHODS[method].form_kind == "explicit" else im
    assert_observed_order(form, method, SCENARIO, exact, "oscillator")


def test_rosenbrock1_behaves_like_backward_euler():
    _, im = oscillator_forms()
    for h in STEPS[1]:
        a = simulate(im, "rosenbrock1", SCENARIO, h)
        b = simulate(im, "backward_euler", SCENARIO, h)
        ea = np.sqrt(np.mean((a.x[:, 0] - exact(a.t)) ** 2))
        eb = np.sqrt(np.mean((b.x[:, 0] - exact(b.t)) ** 2))
        assert 0.5 < ea / eb < 2.0  # same first-order error constant, within a factor 2


LAMBDA = -1e6  # 1/s: the stiff linear test equation x' = lambda x


def dahlquist_forms():
    x, xd, u = ca.SX.sym("x", 1), ca.SX.sym("xd", 1), ca.SX.sym("u", 1)
    return (explicit_from_expressions(x, u, LAMBDA * x, name="dahlquist"),
            implicit_from_expressions(x, xd, u, xd - LAMBDA * x, name="dahlquist"))


STIFF = Scenario("decay", "", 10.0, (1.0,), ExcitationSchedule((0.0,), ((0.0,),)))


@pytest.mark.parametrize("method", [n for n, c in METHODS.items()
                                    if c.l_stable and c.form_kind == "implicit"])
def test_l_stable_methods_damp_a_huge_step(method):
    _, im = dahlquist_forms()
    res = simulate(im, method, STIFF, 1.0)  # h lambda = -1e6
    assert res.status == "ok" and np.all(np.abs(res.x[1:, 0]) < 1e-5), res.x[:3, 0]


@pytest.mark.parametrize("method", [n for n, c in METHODS.items()
                                    if c.a_stable and not c.l_stable and c.form_kind == "implicit"])
def test_a_but_not_l_stable_methods_keep_the_amplitude(method):
    """The implicit midpoint rule (R(-inf) = -1): bounded but undamped, sign flipping."""
    _, im = dahlquist_forms()
    res = simulate(im, method, STIFF, 1.0)
    amp = np.abs(res.x[:, 0])
    assert res.status == "ok" and np.all(amp <= 1.0 + 1e-12)  # bounded (A-stable)
    assert np.all(amp > 0.99)                                 # but not damped (R(-inf) = -1)
    assert np.all(np.sign(res.x[1:, 0]) != np.sign(res.x[:-1, 0]))  # sign flips every step


@pytest.mark.parametrize("method", [n for n, c in METHODS.items() if c.form_kind == "explicit"])
def test_explicit_methods_diverge_on_the_stiff_equation(method):
    ex, _ = dahlquist_forms()
    res = simulate(ex, method, STIFF, 1e-3)
    assert res.status == "unstable"


def mujoco_oscillator(tmp_path):
    """The same oscillator in MuJoCo: unit inertia, joint spring omega^2, damper
    2 zeta omega, a motor with gear omega^2, no gravity, no actuator state."""
    from mskbench.bench.validate.mjcf import load_user_mjcf

    f = tmp_path / "oscillator.xml"
    f.write_text(f"<mujoco><option gravity='0 0 0'/><worldbody><body><joint name='j' type='hinge' "
                 f"stiffness='{OMEGA ** 2!r}' damping='{2 * ZETA * OMEGA!r}'/><inertial pos='0 0 0' "
                 f"mass='1' diaginertia='1 1 1'/></body></worldbody><actuator><motor joint='j' "
                 f"gear='{OMEGA ** 2!r}' ctrllimited='true' ctrlrange='0 1'/></actuator></mujoco>")
    return load_user_mjcf(str(f))


def exact_constant(t, u=0.5, x0=1.0):
    wd = OMEGA * math.sqrt(1 - ZETA ** 2)
    A = x0 - u
    return u + np.exp(-ZETA * OMEGA * t) * (A * np.cos(wd * t) + ZETA * OMEGA * A / wd * np.sin(wd * t))


@pytest.mark.parametrize("method", [n for n, c in METHODS.items() if c.form_kind == "mujoco"])
def test_mujoco_observed_order_on_closed_form_solution(method, tmp_path):
    """Constant excitation (MuJoCo holds ctrl over a step, so a ramp would cost an order)."""
    sc = Scenario("constant", "", T, (1.0, 0.0), ExcitationSchedule((0.0,), ((0.5,),)))
    assert_observed_order(mujoco_oscillator(tmp_path), method, sc, exact_constant, "MuJoCo oscillator")
