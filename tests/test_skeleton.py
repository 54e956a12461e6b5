"""Planar chain equations of motion: closed-form double pendulum and energy conservation."""

import math

import numpy as np
import pytest

from mskbench.bench.methods import RK4
from mskbench.formulations.problems.kick import SKELETON, SHANK, THIGH
from mskbench.formulations.skeletons.planar import PlanarChain, Segment


def closed_form_mass_matrix(q):
    """Double pendulum with relative angles theta1 = q1, theta2 = q1 - q2 (textbook T)."""
    m2, l1, z2 = SHANK.mass, THIGH.length, SHANK.com_distance
    I1, I2 = THIGH.inertia, SHANK.inertia  # about hip and knee
    c = m2 * l1 * z2 * math.cos(q[1])       # cos(theta1 - theta2)
    # T = 1/2 (I1 + m2 l1^2) w1^2 + c w1 w2 + 1/2 I2 w2^2, w1 = qd1, w2 = qd1 - qd2.
    A = np.array([[I1 + m2 * l1 ** 2, c], [c, I2]])
    P = np.array([[1.0, 0.0], [1.0, -1.0]])  # (w1, w2) = P qd
    return P.T @ A @ P


@pytest.mark.parametrize("q", [(0.0, 0.0), (0.3, 0.8), (1.2, -0.05), (-0.4, 1.5)])
def test_mass_matrix_closed_form(q):
    M = np.asarray(SKELETON.mass_matrix(q))
    np.testing.assert_allclose(M, closed_form_mass_matrix(q), rtol=1e-13, atol=1e-13)
    assert np.all(np.linalg.eigvalsh(M) > 0)


def test_gravity_torque_closed_form():
    q = (0.4, 0.9)
    g = 9.81
    th1, th2 = q[0], q[0] - q[1]
    dV1 = g * (THIGH.mass * THIGH.com_distance + SHANK.mass * THIGH.length) * math.sin(th1) \
        + g * SHANK.mass * SHANK.com_distance * math.sin(th2)
    dV2 = -g * SHANK.mass * SHANK.com_distance * math.sin(th2)
    np.testing.assert_allclose(np.asarray(SKELETON.gravity_torque(q)).ravel(), [dV1, dV2], rtol=1e-13)


class _FreeChainForm:
    kind = "explicit"

    def __init__(self, chain):
        self.chain = chain

    def state_derivative(self, x, u):
        n = self.chain.n_dof
        q, qd = x[:n], x[n:]
        qdd = np.linalg.solve(np.asarray(self.chain.mass_matrix(q)),
                              -np.asarray(self.chain.bias(q, qd)).ravel())
        return np.concatenate([qd, qdd])


def test_energy_is_conserved_without_forces():
    chain = PlanarChain((THIGH, SHANK, Segment("foot", 1.0, 0.02, 0.05, 0.2)),
                        ("a", "b", "c"), (1.0, -1.0, 1.0))
    form = _FreeChainForm(chain)
    x = np.array([1.0, 0.5, -0.3, 0.0, 2.0, -1.0])
    E0 = sum(float(e) for e in chain.energy(x[:3], x[3:]))
    from mskbench.bench.methods import simulate
    from mskbench.formulations.model.scenario import ExcitationSchedule, Scenario

    # A form of our own without CasADi functions: the compiled backend falls back to the VM.
    sc = Scenario("free", "", 0.01, tuple(x), ExcitationSchedule((0.0,), ((0.0,),)))
    res = simulate(form, "rk4", sc, 1e-3, backend="compiled")
    assert res.status == "ok" and res.backend == "vm" and "no CasADi" in res.extra["backend_note"]
    rk4 = RK4(form)
    state, _ = rk4.init(0.0, x, lambda t: np.zeros(0))
    for k in range(2000):
        x, state, res = rk4.step(k * 1e-4, x, 1e-4, lambda t: np.zeros(0), state)
        assert res.success
    E1 = sum(float(e) for e in chain.energy(x[:3], x[3:]))
    assert abs(E1 - E0) < 1e-8 * max(1.0, abs(E0))


def test_bad_segment_rejected():
    with pytest.raises(ValueError, match="about the proximal joint"):
        Segment("s", mass=2.0, inertia=0.01, com_distance=0.3, length=0.5)
    with pytest.raises(ValueError, match="mass"):
        Segment("s", mass=float("nan"), inertia=0.1, com_distance=0.1, length=0.5)
