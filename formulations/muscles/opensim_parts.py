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

Each function takes CasADi expressions or floats. :class:`EquilibriumMuscle` gives both
muscle classes the methods made of these parts and their own fields.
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


class EquilibriumMuscle:
    """The methods Millard's and Thelen's muscles share: the activation model from their
    fields (``activation_time_constant``, ``deactivation_time_constant``, ``minimum_activation``,
    ``min_control``, ``max_control``) and the states at rest from their
    ``_equilibrium_function(a, l_M / l_opt, L)`` (tendon force less fibre force along it) and
    ``min_fiber_length``."""

    def clamped_activation(self, a):
        return clamped_activation(a, self.minimum_activation)

    def activation_derivative(self, excitation, activation):
        return activation_derivative(excitation, activation, activation_time_constant=self.activation_time_constant,
                                     deactivation_time_constant=self.deactivation_time_constant,
                                     minimum_activation=self.minimum_activation, min_control=self.min_control,
                                     max_control=self.max_control)

    def equilibrium_states(self, activation: float, length: float) -> list[float]:
        """States at zero fibre velocity: tendon and fibre forces in balance (activation the
        only state with a rigid tendon)."""
        if not 0.0 <= activation <= 1.0:
            raise ValueError(f"activation must be in [0, 1], got {activation!r}")
        if getattr(self, "ignore_tendon_compliance", False):
            return [activation]
        from scipy.optimize import brentq  # deferred: scipy only for initial states

        f = lambda x: float(self._equilibrium_function(activation, x, length))
        lo = self.min_fiber_length / self.optimal_fiber_length
        hi = max(length / self.optimal_fiber_length, 2 * lo)
        if f(lo) < 0:
            return [activation, lo]   # the tendon slack even with the shortest fibre: clamped
        if f(hi) > 0:
            raise ValueError(f"{type(self).__name__}({self.name!r}): no fibre-tendon equilibrium at path length "
                             f"{length!r} m (tendon slack {self.tendon_slack_length} m, optimal fibre "
                             f"{self.optimal_fiber_length} m); check the path length and parameters")
        return [activation, brentq(f, lo, hi, xtol=1e-14, rtol=1e-14)]
