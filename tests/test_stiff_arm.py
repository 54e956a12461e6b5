"""stiff_arm: the passive equilibrium, and the stiffness it is built to show."""

import numpy as np

from mskbench.formulations import cached_form, get_problem
from mskbench.formulations.problems import stiff_arm


def test_passive_equilibrium_solves_f_x_0_0():
    x0, how = stiff_arm.passive_equilibrium()
    im = cached_form("stiff_arm", "implicit")
    f = np.asarray(im.residual(np.array(x0), np.zeros(len(x0)), np.zeros(5))).ravel()
    assert np.max(np.abs(f)) < 1e-9 and "pseudo-transient" in how
    sc = get_problem("stiff_arm").scenario("ramp")
    assert sc.initial_state == x0 and "passive equilibrium" in sc.description


def test_conoid_taut_and_contact_engaged_at_rest():
    x0 = np.array(stiff_arm.passive_equilibrium()[0])
    assert float(stiff_arm.conoid_length(x0[:4])) > stiff_arm.CONOID_REST - stiff_arm.TOE
    assert float(stiff_arm.contact_penetration(x0[:4])) > 0


def test_fast_mode_needs_microsecond_explicit_steps():
    x0 = np.array(stiff_arm.passive_equilibrium()[0])
    ex = cached_form("stiff_arm", "explicit")
    _, A, _ = ex.state_jacobian(x0, np.zeros(5))
    lam = np.linalg.eigvals(A)
    fastest = float(np.max(np.abs(lam.real)))
    print(f"stiff_arm: fastest eigenvalue {fastest:.3g} 1/s; RK4 bound 2.785/|lambda| = "
          f"{2.785 / fastest * 1e6:.3g} us")
    # RK4's real stability interval is 2.785/|lambda|: a few microseconds.
    assert 1e-6 < 2.785 / fastest < 1e-5
    assert np.all(lam.real < 1e-6)  # the equilibrium is stable


def test_explicit_equals_implicit_at_zero_activation():
    """Fiber damping lets the explicit form invert the force equilibrium at a = 0."""
    x0 = np.array(stiff_arm.passive_equilibrium()[0])
    x = x0.copy()
    x[2:4] = 0.0  # keep the equilibrium posture, perturb a velocity
    x[4 + 1] = 0.3
    ex, im = cached_form("stiff_arm", "explicit"), cached_form("stiff_arm", "implicit")
    assert float(ex.guard(x)) == 0
    xd = ex.state_derivative(x, np.zeros(5))
    assert np.max(np.abs(np.asarray(im.residual(x, xd, np.zeros(5))))) < 1e-9
