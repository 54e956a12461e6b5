"""``kick_redundancy``: a muscle redundancy problem with no external data.

Built from the ``kick_compliant`` problem (paper 002's leg with compliant De Groote
muscles): a motion is synthesised by forward simulation with known, smooth excitations
(a kick: hip flexors and knee extensor on, then hamstrings braking), its inverse
dynamics computed with the same skeleton (T_ID = M(q) qdd + b(q, qd) - tau_passive, the
torque the muscles must supply), its muscle-tendon lengths, velocities and moment arms
evaluated on the problem's paths, and the muscle parameters taken from the problem's
muscles. Solving the redundancy problem on it exercises the whole collocation path of
paper 001 in seconds; the synthesised excitations are known, so the data themselves
can be checked (the muscle torque from the simulated states equals T_ID).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from ...catalog import cached_form, get_problem
from ...problems.kick import INITIAL_COORDINATES
from ...problems.kick_compliant import TONE
from .data import RedundancyData

DURATION = 0.6  # s
SAMPLE_RATE = 100.0  # Hz
#: (muscle index, peak excitation, centre s, half width s) of the raised-cosine bursts.
BURSTS = ((0, 0.45, 0.18, 0.14), (1, 0.35, 0.25, 0.12), (2, 0.40, 0.16, 0.12),
          (3, 0.30, 0.45, 0.12), (4, 0.15, 0.42, 0.10))


def synthesized_excitation(t: float) -> np.ndarray:
    """The known excitations of the synthesised motion at time ``t``, (5,)."""
    e = np.full(5, TONE)
    for m, peak, centre, half in BURSTS:
        z = (t - centre) / half
        if abs(z) < 1.0:
            e[m] += (peak - TONE) * 0.5 * (1.0 + math.cos(math.pi * z))
    return e


def simulate_motion(n_samples: int | None = None):
    """Forward simulation of kick_compliant under :func:`synthesized_excitation`.

    Returns time (n,), states (n_states, n) and state derivatives (n_states, n).
    """
    problem = get_problem("kick_compliant")
    form = cached_form("kick_compliant", "explicit")
    x0 = problem.initial_state(INITIAL_COORDINATES, activation=TONE)
    n = n_samples or int(round(DURATION * SAMPLE_RATE)) + 1
    t = np.linspace(0.0, DURATION, n)
    sol = solve_ivp(lambda tt, x: form.state_derivative(x, synthesized_excitation(tt)),
                    (0.0, DURATION), x0, method="Radau", t_eval=t, rtol=1e-10, atol=1e-10,
                    jac=lambda tt, x: form.state_jacobian(x, synthesized_excitation(tt))[1])
    if not sol.success:  # pragma: no cover - a fixed, tested simulation
        raise RuntimeError(f"kick_redundancy synthesis failed: {sol.message}")
    xdot = np.column_stack([form.state_derivative(sol.y[:, j], synthesized_excitation(tt))
                            for j, tt in enumerate(t)])
    return t, sol.y, xdot


def build() -> RedundancyData:
    problem = get_problem("kick_compliant")
    t, X, XD = simulate_motion()
    n = problem.n_dof
    sk = problem.skeleton
    kin = problem._kinematics
    T, L, V, R = [], [], [], []
    for j in range(t.size):
        q, qd, qdd = X[:n, j], X[n:2 * n, j], XD[n:2 * n, j]
        lengths, velocities, arms, tau_p = kin(q, qd)
        T.append(np.asarray(sk.mass_matrix(q) @ qdd + sk.bias(q, qd) - tau_p).ravel())
        L.append(np.asarray(lengths).ravel())
        V.append(np.asarray(velocities).ravel())
        R.append(np.asarray(arms))  # (n_dof, M)
    muscles = [a.muscle for a in problem.actuators]
    params = {
        "max_isometric_force": np.array([m.max_isometric_force for m in muscles]),
        "optimal_fiber_length": np.array([m.optimal_fiber_length for m in muscles]),
        "tendon_slack_length": np.array([m.tendon_slack_length for m in muscles]),
        "pennation_angle_at_optimal": np.array([m.pennation_angle_at_optimal for m in muscles]),
        "max_contraction_velocity": np.array([m.max_contraction_velocity for m in muscles]),
    }
    return RedundancyData(
        name="kick_redundancy", time=t, coordinates=problem.coordinate_names,
        muscles=problem.muscle_names, joint_torque=np.array(T).T, mtu_length=np.array(L).T,
        mtu_velocity=np.array(V).T, moment_arm=np.array(R).transpose(2, 1, 0),
        parameters=params, cycle=(0.05, DURATION - 0.05), window=(0.0, DURATION),
        source={"synthesised_from": "kick_compliant", "excitations": "raised-cosine bursts",
                "sample_rate_hz": SAMPLE_RATE, "integrator": "Radau rtol=atol=1e-10"})
