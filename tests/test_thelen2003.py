"""OpenSim's Thelen2003Muscle (formulations/muscles/thelen2003.py) against OpenSim 4.6's own
evaluation at random states: activation and fibre-length derivatives and tendon force, for
the defaults, a pennated muscle, gait2392's parameter style and changed curve shapes; the
implicit residual zero at the explicit derivatives; bad parameters refused.

OpenSim runs in a subprocess (it cannot share a process with casadi).
"""

import math

import casadi as ca
import numpy as np
import pytest
from mskbench.formulations.muscles.thelen2003 import ThelenMuscle
from mskbench.formulations.opensim.curves import opensim_curve_values

#: snake-case field -> OpenSim property
PROPERTY = {"fmax_tendon_strain": "FmaxTendonStrain", "fmax_muscle_strain": "FmaxMuscleStrain",
            "kshape_active": "KshapeActive", "kshape_passive": "KshapePassive", "af": "Af", "flen": "Flen",
            "fv_linear_extrap_threshold": "fv_linear_extrap_threshold",
            "activation_time_constant": "activation_time_constant",
            "deactivation_time_constant": "deactivation_time_constant", "minimum_activation": "minimum_activation",
            "max_contraction_velocity": "max_contraction_velocity", "min_control": "min_control"}

MUSCLES = {
    "default": dict(),
    "pennated": dict(pennation_angle_at_optimal=0.4),
    # subject01.osim's style: FmaxTendonStrain 0.033, Flen 1.8, damping none (Thelen has none)
    "gait2392": dict(pennation_angle_at_optimal=0.14, fmax_tendon_strain=0.033, flen=1.8, af=0.3,
                     activation_time_constant=0.01, deactivation_time_constant=0.04),
    "shapes": dict(pennation_angle_at_optimal=0.2, kshape_active=0.3, kshape_passive=4.0, fmax_muscle_strain=0.5,
                   fv_linear_extrap_threshold=0.9, minimum_activation=0.02, min_control=0.02,
                   max_contraction_velocity=8.0),
}


def _samples(rng, muscle, n=80):
    """Random (a, l_M / l_opt, u, L, dL/dt): fibres 0.3-1.7 l_opt (some at the shortest),
    tendons from slack to 8 % strain, activations and excitations over [0, 1] with the bounds;
    lengthening speeds that drive every piece of the force-velocity relation."""
    a = np.concatenate([rng.uniform(0, 1, n - 4), [0.0, 1.0, 0.005, 0.5]])
    lm = np.concatenate([rng.uniform(0.3, 1.7, n - 2), [muscle.min_fiber_length / muscle.optimal_fiber_length] * 2])
    u = rng.uniform(0, 1, n)
    h = muscle.height / muscle.optimal_fiber_length
    along = np.sqrt(np.maximum(lm ** 2 - h ** 2, 1e-6)) * muscle.optimal_fiber_length
    L = along + muscle.tendon_slack_length * (1 + rng.uniform(-0.01, 0.08, n))
    return np.column_stack([a, lm, u, L, rng.uniform(-0.5, 0.5, n)])


@pytest.mark.parametrize("kind", list(MUSCLES))
def test_thelen_muscle_equals_opensims_at_random_states(kind):
    """Derivatives and tendon force equal OpenSim's Thelen2003Muscle on a slider to 1e-10."""
    spec = MUSCLES[kind]
    m = ThelenMuscle("probe", 900.0, 0.08, 0.25, **spec)
    S = _samples(np.random.default_rng(len(kind)), m)
    req = {"max_isometric_force": 900.0, "optimal_fiber_length": 0.08, "tendon_slack_length": 0.25,
           "pennation_angle_at_optimal": m.pennation_angle_at_optimal,
           "properties": {PROPERTY[k]: v for k, v in spec.items() if k in PROPERTY}}
    theirs = opensim_curve_values({"thelen_muscle": req, "samples": S.tolist()})
    assert theirs["min_fiber_length"] == pytest.approx(m.min_fiber_length, rel=1e-14)
    x, e, L, Ld, xd_sym = ca.SX.sym("x", 2), ca.SX.sym("e"), ca.SX.sym("L"), ca.SX.sym("Ld"), ca.SX.sym("xd", 2)
    states = [x[0], x[1]]
    d = m.state_derivative(states, e, L, Ld)
    f = ca.Function("f", [x, e, L, Ld], [ca.vertcat(*d), m.force(states, L, Ld)])
    r = ca.Function("r", [x, xd_sym, e, L, Ld], [ca.vertcat(*m.residual(states, [xd_sym[0], xd_sym[1]], e, L, Ld))])
    worst = {"adot": 0.0, "fiber_velocity": 0.0, "tendon_force": 0.0, "residual": 0.0}
    for k, (a, lm, u, length, speed) in enumerate(S):
        xd, force = f([a, lm], u, length, speed)
        worst["adot"] = max(worst["adot"], abs(float(xd[0]) - theirs["activation_derivative"][k]))
        worst["tendon_force"] = max(worst["tendon_force"], abs(float(force) - theirs["tendon_force"][k]) / 900.0)
        v = float(xd[1]) * 0.08
        worst["fiber_velocity"] = max(worst["fiber_velocity"],
                                      abs(v - theirs["fiber_length_derivative"][k]) / (0.08 * m.max_contraction_velocity))
        worst["residual"] = max(worst["residual"], float(ca.norm_inf(r([a, lm], xd, u, length, speed))))
    print(kind, worst)
    assert max(worst.values()) < 1e-10, worst


def test_every_piece_of_the_force_velocity_relation_is_inverted():
    """force_of_velocity inverts velocity_of_force on all four pieces (the two continuations
    included), and is continuous where the pieces meet."""
    m = ThelenMuscle("probe", 1.0, 0.1, 0.2, flen=1.6)
    a, fal = 0.6, 0.8
    afl = a * fal
    F = np.concatenate([np.linspace(-0.3, 0, 20), np.linspace(0, afl, 40)[1:],
                        np.linspace(afl, 1.2 * afl * m.flen, 60)[1:]])
    v = np.array([float(m.velocity_of_force(a, fal, x)) for x in F])
    back = np.array([float(m.force_of_velocity(a, fal, y)) for y in v])
    assert np.all(np.diff(v) > 0)
    assert np.max(np.abs(back - F)) < 1e-12
    F1 = m.fv_linear_extrap_threshold * afl * m.flen
    for x in (0.0, afl, F1):
        assert float(m.velocity_of_force(a, fal, x - 1e-9)) == pytest.approx(float(m.velocity_of_force(a, fal, x + 1e-9)),
                                                                          abs=1e-7)


def test_bad_parameters_are_refused_naming_them():
    with pytest.raises(ValueError, match="Flen must be greater than 1"):
        ThelenMuscle("m", 1.0, 0.1, 0.2, flen=0.9)
    with pytest.raises(ValueError, match="fv_linear_extrap_threshold"):
        ThelenMuscle("m", 1.0, 0.1, 0.2, flen=1.4, fv_linear_extrap_threshold=0.5)
    with pytest.raises(ValueError, match="minimum_activation"):
        ThelenMuscle("m", 1.0, 0.1, 0.2, minimum_activation=0.001)
    with pytest.raises(ValueError, match="min_control"):
        ThelenMuscle("m", 1.0, 0.1, 0.2, minimum_activation=0.05, min_control=0.01)
    with pytest.raises(ValueError, match="fmax_tendon_strain"):
        ThelenMuscle("m", 1.0, 0.1, 0.2, fmax_tendon_strain=-0.1)
    with pytest.raises(ValueError, match="maximum_pennation_angle"):
        ThelenMuscle("m", 1.0, 0.1, 0.2, pennation_angle_at_optimal=1.5, maximum_pennation_angle=math.acos(0.1))


def test_equilibrium_balances_the_forces():
    m = ThelenMuscle("probe", 900.0, 0.08, 0.25, pennation_angle_at_optimal=0.2)
    a, ln = m.equilibrium_states(0.4, 0.34)
    xd = m.state_derivative([a, ln], 0.4, 0.34, 0.0)
    assert abs(float(xd[1])) < 1e-10
