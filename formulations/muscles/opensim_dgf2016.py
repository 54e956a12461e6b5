"""The De Groote 2016 curve family with OpenSim 4.6's adjusted constants.

OpenSim's ``DeGrooteFregly2016Muscle`` (opensim-core ``OpenSim/Actuators/
DeGrooteFregly2016Muscle.h``, OpenSim 4.6) differs from the published curves
(:mod:`formulations.muscles.degroote2016`) on purpose:

- active force-length: full-precision constants from the authors' released code
  (simtk.org optcntrlmuscle), with b11 = 0.8150671134243542 so that f_act(1) = 1;
- force-velocity: d1 = -0.3211346127989808, d4 = 0.8825327733249912 so that
  f_v(-1) = 0 and f_v(0) = 1 (d2, d3 as published);
- tendon: c2 = 1.0 and c3 = 0.2 (published 0.995 and 0.25), so f_t(1) = 0, no kT shift;
  kT from the tendon strain at one normalised force (default 0.049):
  kT = ln((1 + c3) / c1) / (1 + strain - c2) = ln 6 / 0.049 = 36.57;
- passive force-length: shifted to pass through zero at l_M = 0.2 l_opt
  (``m_minNormFiberLength``) instead of 1.0;
- activation dynamics: same form, b = 0.1, tau_a = 0.015 s, tau_d = 0.060 s. (OpenSim 4.6
  keeps tau_a and tau_d in function-local statics, so the first muscle evaluated in a
  process fixes them for all; our implementation has no such coupling.)

Use it so that comparisons with OpenSim Moco solve the same problem.
"""

from __future__ import annotations

import math

from .degroote2016 import DeGrooteCurves, DeGrooteMuscle

#: Tendon strain at one normalised force, OpenSim's default property value.
OPENSIM_TENDON_STRAIN_AT_ONE_NORM_FORCE = 0.049


def opensim_tendon_stiffness(strain: float = OPENSIM_TENDON_STRAIN_AT_ONE_NORM_FORCE) -> float:
    """kT that OpenSim derives from ``tendon_strain_at_one_norm_force``."""
    c1, c2, c3 = 0.2, 1.0, 0.2
    return math.log((1.0 + c3) / c1) / (1.0 + strain - c2)


OPENSIM_DGF2016_CURVES = DeGrooteCurves(
    name="opensim_dgf2016",
    b1=(0.8150671134243542, 0.433004984392647, 0.1),
    b2=(1.055033428970575, 0.716775413397760, 1.0),
    b3=(0.162384573599574, -0.029947116970696, 0.353553390593274),
    b4=(0.063303448465465, 0.200356847296188, 0.0),
    kPE=4.0, e0=0.6, passive_zero_length=0.2,
    c1=0.2, c2=1.0, c3=0.2, tendon_stiffness=opensim_tendon_stiffness(), tendon_shift=False,
    d1=-0.3211346127989808, d2=-8.149, d3=-0.374, d4=0.8825327733249912,
    tau_activation=0.015, tau_deactivation=0.060, activation_smoothing=0.1,
)


def opensim_muscle(name: str, max_isometric_force: float, optimal_fiber_length: float,
                   tendon_slack_length: float, pennation_angle_at_optimal: float = 0.0,
                   max_contraction_velocity: float = 10.0,
                   tendon_strain_at_one_norm_force: float = OPENSIM_TENDON_STRAIN_AT_ONE_NORM_FORCE,
                   rigid_tendon: bool = False) -> DeGrooteMuscle:
    """A :class:`DeGrooteMuscle` with OpenSim's curves, parameterised as OpenSim's properties."""
    return DeGrooteMuscle(
        name=name, max_isometric_force=max_isometric_force,
        optimal_fiber_length=optimal_fiber_length, tendon_slack_length=tendon_slack_length,
        pennation_angle_at_optimal=pennation_angle_at_optimal,
        max_contraction_velocity=max_contraction_velocity,
        tendon_stiffness=opensim_tendon_stiffness(tendon_strain_at_one_norm_force),
        rigid_tendon=rigid_tendon, curves=OPENSIM_DGF2016_CURVES)
