"""The two parts OpenSim's equilibrium muscles share, as OpenSim 4.6 evaluates them.

``Millard2012EquilibriumMuscle`` (:mod:`~formulations.muscles.millard2012`) and
``Thelen2003Muscle`` (:mod:`~formulations.muscles.thelen2003`) are built from the same two
sub-models (opensim-core ``OpenSim/Actuators/MuscleFirstOrderActivationDynamicModel.cpp`` and
``MuscleFixedWidthPennationModel.cpp``; the equations carried over, the code written here):

- first-order activation: a_c = clamp(a, a_min, 1), tau = tau_a (0.5 + 1.5 a_c) when u > a_c,
  else tau_d / (0.5 + 1.5 a_c), da/dt = (u - a_c) / tau, the excitation u clamped to the
  muscle's ``min_control`` .. ``max_control``;
- pennation at fixed width h = l_opt sin(alpha_opt): sin(phi) = h / l_M with phi at most
  ``maximum_pennation_angle``, and the model's shortest fibre h / sin(phi_max) (0 for an
  unpennated muscle; Millard's muscle sets its own floor).

Each function takes CasADi expressions or floats.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np


def clamped_activation(a, minimum_activation: float):
    """a clamped to [a_min, 1], the activation the force uses."""
    return ca.fmin(ca.fmax(a, minimum_activation), 1.0)


def activation_derivative(excitation, activation, *, activation_time_constant: float,
                          deactivation_time_constant: float, minimum_activation: float,
                          min_control: float, max_control: float):
    """da/dt of MuscleFirstOrderActivationDynamicModel (module docstring)."""
    u = ca.fmin(ca.fmax(excitation, min_control), max_control)
    a = clamped_activation(activation, minimum_activation)
    z = 0.5 + 1.5 * a
    tau = ca.if_else(u > a, activation_time_constant * z, deactivation_time_constant / z)
    return (u - a) / tau


def is_pennated(pennation_angle_at_optimal: float) -> bool:
    return pennation_angle_at_optimal > np.finfo(float).eps


def pennation_min_fiber_length(optimal_fiber_length: float, pennation_angle_at_optimal: float,
                               maximum_pennation_angle: float) -> float:
    """The fixed-width model's shortest fibre h / sin(phi_max), m (module docstring)."""
    return optimal_fiber_length * math.sin(pennation_angle_at_optimal) / math.sin(maximum_pennation_angle)


def cos_pennation(lM, height: float, maximum_pennation_angle: float, pennated: bool):
    """cos(phi) at fibre length ``lM`` (m, clamped at the shortest fibre by the caller)."""
    if not pennated:
        return 1.0 + 0 * lM
    s = height / lM
    smax = math.sin(maximum_pennation_angle)
    return ca.if_else(s < smax, ca.sqrt(1 - ca.fmin(s, smax) ** 2), math.cos(maximum_pennation_angle))
