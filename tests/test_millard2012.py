"""The Millard 2012 muscle's curves (formulations/muscles/bezier.py) against OpenSim 4.6's own
``calcValue`` and ``calcDerivative``, to 1e-10, at their defaults and at random parameter
sets, over their whole domain and the linear continuations beyond it.

OpenSim runs in a subprocess (it cannot share a process with casadi).
"""

import casadi as ca
import numpy as np
import pytest
from mskbench.formulations.muscles import bezier as B
from mskbench.formulations.opensim.curves import opensim_curve_values

BUILDERS = {"active_force_length": B.active_force_length, "force_velocity": B.force_velocity,
            "fiber_force_length": B.fiber_force_length, "tendon_force_length": B.tendon_force_length}
DOMAINS = {"active_force_length": (0.2, 2.1), "force_velocity": (-1.3, 1.3), "fiber_force_length": (0.9, 2.0),
           "tendon_force_length": (0.98, 1.08)}


def _random_parameters(rng) -> dict:
    """A parameter set of every curve within the ranges OpenSim accepts."""
    return {
        "active_force_length": {"min_norm_active_fiber_length": rng.uniform(0.35, 0.5),
                                "transition_norm_fiber_length": rng.uniform(0.65, 0.8),
                                "max_norm_active_fiber_length": rng.uniform(1.6, 1.9),
                                "shallow_ascending_slope": rng.uniform(0.5, 1.0),
                                "minimum_value": rng.uniform(0.0, 0.1)},
        "force_velocity": {"concentric_slope_at_vmax": rng.uniform(0.0, 0.05),
                           "concentric_slope_near_vmax": rng.uniform(0.15, 0.3),
                           "isometric_slope": rng.uniform(4.0, 6.0),
                           "eccentric_slope_at_vmax": rng.uniform(0.0, 0.05),
                           "eccentric_slope_near_vmax": rng.uniform(0.1, 0.2),
                           "max_eccentric_velocity_force_multiplier": rng.uniform(1.3, 1.8),
                           "concentric_curviness": rng.uniform(0.3, 0.9), "eccentric_curviness": rng.uniform(0.3, 0.9)},
        # the optional parameters left out: OpenSim derives them (stiffnesses, curviness)
        "fiber_force_length": {"strain_at_zero_force": rng.uniform(-0.05, 0.05),
                               "strain_at_one_norm_force": rng.uniform(0.5, 0.8)},
        "tendon_force_length": {"strain_at_one_norm_force": rng.uniform(0.03, 0.06)},
    }


def _points(rng, key):
    lo, hi = DOMAINS[key]
    return np.concatenate([np.linspace(lo, hi, 120), rng.uniform(lo, hi, 80)])


@pytest.mark.parametrize("seed", [None, 1, 2])
def test_curves_equal_opensims_own(seed):
    """Values and slopes equal OpenSim's to 1e-10 (default parameters, then two random sets
    with the optional ones derived by OpenSim, whose values in use it reports)."""
    rng = np.random.default_rng(seed or 0)
    params = {k: {} for k in BUILDERS} if seed is None else _random_parameters(rng)
    points = {k: _points(rng, k) for k in BUILDERS}
    reply = opensim_curve_values({"millard": params, "points": {k: v.tolist() for k, v in points.items()}})
    s = ca.SX.sym("x")
    worst = {}
    for key, build in BUILDERS.items():
        curve = build(**reply[key]["in_use"]) if reply[key]["in_use"] else build()
        x = points[key]
        value, slope = np.asarray(reply[key]["value"]), np.asarray(reply[key]["derivative"])
        symbolic = ca.Function("f", [s], [curve(s), ca.jacobian(curve(s), s)])
        sym = np.array([[float(v) for v in symbolic(p)] for p in x])
        worst[key] = (float(np.max(np.abs(curve(x) - value))), float(np.max(np.abs(sym[:, 0] - value))),
                      float(np.max(np.abs(sym[:, 1] - slope)) / max(1.0, np.max(np.abs(slope)))))
    print(worst)
    assert all(max(w) < 1e-10 for w in worst.values()), worst


def test_newton_reaches_rounding_and_bad_parameters_are_refused():
    """The u(x) solve leaves a residual at rounding on every default curve; parameters that make
    no curve are refused naming what is wrong."""
    for build in BUILDERS.values():
        c = build()
        lo, hi = c.ends[0][0], c.ends[1][0]
        assert c.newton_residual(np.linspace(lo, hi, 5001)) < 1e-14, c.name
    with pytest.raises(ValueError, match="min_norm_active_fiber_length"):
        B.active_force_length(min_norm_active_fiber_length=0.8)
    with pytest.raises(ValueError, match="S, not a C"):
        B.corner(0.0, 0.0, 1.0, 1.0, 1.0, 2.0, 0.5)


def _samples(rng, muscle, n=60):
    """Random (a, l_M / l_opt, u, L, dL/dt): fibres over the curves' range, tendons from slack to
    7 % strain, activations and excitations over [0, 1] with some at the bounds."""
    a = np.concatenate([rng.uniform(0, 1, n - 4), [0.0, 1.0, 0.005, 0.5]])
    lm = rng.uniform(0.35, 1.7, n)
    u = rng.uniform(0, 1, n)
    h = muscle.height / muscle.optimal_fiber_length
    along = np.sqrt(np.maximum(lm ** 2 - h ** 2, 1e-6)) * muscle.optimal_fiber_length
    L = along + muscle.tendon_slack_length * (1 + rng.uniform(-0.01, 0.07, n))
    return np.column_stack([a, lm, u, L, rng.uniform(-0.5, 0.5, n)])


MUSCLES = {
    "default": dict(),
    "pennated": dict(pennation_angle_at_optimal=0.35),
    "classic": dict(pennation_angle_at_optimal=0.2, fiber_damping=0.0),
    "rigid": dict(pennation_angle_at_optimal=0.25, ignore_tendon_compliance=True),
    "curves": dict(pennation_angle_at_optimal=0.1, fiber_damping=0.05, activation_time_constant=0.02,
                   curves={"active_force_length": {"min_norm_active_fiber_length": 0.4, "shallow_ascending_slope": 0.7},
                           "force_velocity": {"max_eccentric_velocity_force_multiplier": 1.6, "isometric_slope": 4.5},
                           "fiber_force_length": {"strain_at_one_norm_force": 0.6},
                           "tendon_force_length": {"strain_at_one_norm_force": 0.04}}),
}


@pytest.mark.parametrize("kind", list(MUSCLES))
def test_millard_muscle_equals_opensims_at_random_states(kind):
    """Activation and fibre-length derivatives and tendon force equal OpenSim's
    Millard2012EquilibriumMuscle (on a slider whose coordinate is the path length) at random
    states: the damped default, pennated, the classic undamped model, a rigid tendon and
    changed curves (OpenSim's fibre-velocity Newton stops at 1e-10 F_max, so velocities
    agree to that over the equilibrium's slope)."""
    from mskbench.formulations.muscles.millard2012 import MillardCurves, MillardMuscle

    spec = dict(MUSCLES[kind])
    curves = spec.pop("curves", {})
    m = MillardMuscle("probe", 800.0, 0.09, 0.21, curves=MillardCurves.of(**curves), **spec)
    S = _samples(np.random.default_rng(len(kind)), m)
    req = {"max_isometric_force": 800.0, "optimal_fiber_length": 0.09, "tendon_slack_length": 0.21,
           "pennation_angle_at_optimal": m.pennation_angle_at_optimal, "fiber_damping": m.fiber_damping,
           "activation_time_constant": m.activation_time_constant,
           "ignore_tendon_compliance": m.ignore_tendon_compliance, "curves": curves}
    theirs = opensim_curve_values({"millard_muscle": req, "samples": S.tolist()})
    assert theirs["min_fiber_length"] == pytest.approx(m.min_fiber_length, rel=1e-14)
    x, e, L, Ld = ca.SX.sym("x", len(m.state_names)), ca.SX.sym("e"), ca.SX.sym("L"), ca.SX.sym("Ld")
    states = [x[i] for i in range(x.numel())]
    d, bad = m.state_derivative_checked(states, e, L, Ld)
    f = ca.Function("f", [x, e, L, Ld], [ca.vertcat(*d), m.force(states, L, Ld), bad])
    worst = {"adot": 0.0, "fiber_velocity": 0.0, "tendon_force": 0.0}
    for k, (a, lm, u, length, speed) in enumerate(S):
        xd, force, unconverged = f([a, lm][:x.numel()], u, length, speed)
        assert float(unconverged) == 0
        worst["adot"] = max(worst["adot"], abs(float(xd[0]) - theirs["activation_derivative"][k]))
        worst["tendon_force"] = max(worst["tendon_force"], abs(float(force) - theirs["tendon_force"][k]) / 800.0)
        if x.numel() > 1:
            v = float(xd[1]) * 0.09
            worst["fiber_velocity"] = max(worst["fiber_velocity"],
                                          abs(v - theirs["fiber_length_derivative"][k]) / (0.09 * 10))
    print(kind, worst)
    assert worst["adot"] < 1e-10 and worst["tendon_force"] < 1e-10 and worst["fiber_velocity"] < 1e-9, worst
