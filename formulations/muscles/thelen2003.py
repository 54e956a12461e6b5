"""OpenSim's ``Thelen2003Muscle``, as OpenSim 4.6 evaluates it.

Thelen (2003), J. Biomech. Eng. 125(1):70-77, with OpenSim's changes (opensim-core
``OpenSim/Actuators/Thelen2003Muscle.cpp``; the equations carried over, the code written
here; tests/test_thelen2003.py checks the state derivatives and the tendon force against
OpenSim's own at random states). States activation and fibre length; activation dynamics and
the fixed-width pennation are OpenSim's shared parts (:mod:`~formulations.muscles.opensim_parts`).

- Active force-length: f_L(l) = exp(-(l - 1)^2 / ``KshapeActive``).
- Passive: f_PE(l) = (exp(k_PE (l - 1) / e0_M) - 1) / (exp(k_PE) - 1) for l > 1, else 0
  (k_PE = ``KshapePassive``, e0_M = ``FmaxMuscleStrain``).
- Tendon: with e0_T = ``FmaxTendonStrain``, OpenSim's exact toe end
  e_toe = 99 e0_T e^3 / (166 e^3 - 67) and slope k_lin = 0.67 / (e0_T - e_toe): f_T(x) = 0 for
  strain x <= 0, 0.33 (exp(3 x / e_toe) - 1) / (e^3 - 1) up to e_toe, then
  0.33 + k_lin (x - e_toe).
- Force-velocity, solved explicitly for the fibre velocity (Thelen's eqs. 6-7): with
  F = f_T / cos(phi) - f_PE, the drive a_c f_L and c = 0.25 + 0.75 a_c,
  v = c (F - a_c f_L) / b with b = a_c f_L + F / A_f when shortening (F <= a_c f_L), and
  b = (2 + 2 / A_f) (a_c f_L F_len - F) / (F_len - 1) when lengthening; linear continuations
  below F = 0 and above ``fv_linear_extrap_threshold`` a_c f_L F_len. v is in l_opt v_max.
- A fibre at or below the shortest length and shortening is clamped (velocity 0), as OpenSim
  does; its force is the tendon's.

The implicit form's residual is the force balance f_T - cos(phi) (a_c f_L f_V(v) + f_PE), its
a_c f_L f_V(v) the closed-form inverse of the relation above on each of its four pieces.

``ignore_tendon_compliance`` is not read: OpenSim's Thelen2003Muscle does not implement a
rigid tendon (it refuses to build a model that asks for one).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import casadi as ca

from ..support.validation import check_finite_fields
from . import opensim_parts as P


@dataclass(frozen=True)
class ThelenMuscle(P.EquilibriumMuscle):
    """One ``Thelen2003Muscle`` (a :class:`~formulations.muscles.base.MuscleModel`), its fields
    OpenSim's properties in snake case (``FmaxTendonStrain`` is ``fmax_tendon_strain``).

    States ``("activation", "fiber_length_norm")`` (l_M / l_opt).
    """

    name: str
    max_isometric_force: float
    optimal_fiber_length: float
    tendon_slack_length: float
    pennation_angle_at_optimal: float = 0.0
    max_contraction_velocity: float = 10.0
    fmax_tendon_strain: float = 0.04
    fmax_muscle_strain: float = 0.6
    kshape_active: float = 0.45
    kshape_passive: float = 5.0
    af: float = 0.25
    flen: float = 1.4
    fv_linear_extrap_threshold: float = 0.95
    maximum_pennation_angle: float = math.acos(0.1)
    activation_time_constant: float = 0.015
    deactivation_time_constant: float = 0.050
    minimum_activation: float = 0.01
    min_control: float = 0.01
    max_control: float = 1.0

    def __post_init__(self):
        check_finite_fields(self, positive=("max_isometric_force", "optimal_fiber_length", "tendon_slack_length",
                                            "max_contraction_velocity", "fmax_tendon_strain", "fmax_muscle_strain",
                                            "kshape_active", "kshape_passive", "af", "activation_time_constant",
                                            "deactivation_time_constant", "maximum_pennation_angle"),
                            nonnegative=("pennation_angle_at_optimal",))
        # OpenSim's own checks (Thelen2003Muscle::extendFinalizeFromProperties)
        problems = []
        if not self.flen > 1.0:
            problems.append(f"Flen must be greater than 1, got {self.flen!r}")
        elif not self.fv_linear_extrap_threshold > 1.0 / self.flen:
            problems.append(f"fv_linear_extrap_threshold must be greater than 1/Flen = {1 / self.flen:.4g}, got "
                            f"{self.fv_linear_extrap_threshold!r}")
        if not 0.01 <= self.minimum_activation < 1:
            problems.append(f"minimum_activation must be in [0.01, 1), got {self.minimum_activation!r}")
        elif self.min_control < self.minimum_activation:
            problems.append(f"min_control {self.min_control!r} is below minimum_activation "
                            f"{self.minimum_activation!r} (OpenSim refuses it)")
        if not self.pennation_angle_at_optimal < self.maximum_pennation_angle <= math.pi / 2:
            problems.append(f"need pennation_angle_at_optimal < maximum_pennation_angle <= pi/2, got "
                            f"{self.pennation_angle_at_optimal!r} and {self.maximum_pennation_angle!r}")
        if problems:
            raise ValueError(f"ThelenMuscle({self.name!r}): " + "; ".join(problems))

    # -- curves ---------------------------------------------------------------------------
    def fl(self, ln):
        return ca.exp(-(ln - 1) ** 2 / self.kshape_active)

    def fpe(self, ln):
        k, e0 = self.kshape_passive, self.fmax_muscle_strain
        return ca.if_else(ln > 1.0, (ca.exp(k * (ln - 1) / e0) - 1) / (math.exp(k) - 1), 0.0)

    @cached_property
    def _toe(self) -> tuple:
        """(e_toe, k_lin): the toe's end strain and the linear part's slope (module docstring)."""
        e3, e0 = math.exp(3.0), self.fmax_tendon_strain
        e_toe = 99.0 * e0 * e3 / (166.0 * e3 - 67.0)
        return e_toe, 0.67 / (e0 - e_toe)

    def ft(self, tn):
        e_toe, k_lin = self._toe
        x = tn - 1
        toe = 0.33 / (math.exp(3.0) - 1) * (ca.exp(3.0 * x / e_toe) - 1)
        return ca.if_else(x > e_toe, k_lin * (x - e_toe) + 0.33, ca.if_else(x > 0, toe, 0.0))

    def _pieces(self, afl, a):
        """(c, k, F1, v1, s0, s1): c = 0.25 + 0.75 a, the lengthening factor k, the upper
        continuation's start F1 and its velocity v1, and the continuations' slopes dv/dF at
        F = 0 (s0) and F1 (s1)."""
        c = 0.25 + 0.75 * a
        k = (2 + 2 / self.af) / (self.flen - 1)
        F1 = self.fv_linear_extrap_threshold * afl * self.flen
        b1 = k * (afl * self.flen - F1)
        v1 = c * (F1 - afl) / b1
        s0 = c * (1 + 1 / self.af) / afl
        s1 = c / b1 + c * (F1 - afl) * k / b1 ** 2
        return c, k, F1, v1, s0, s1

    def velocity_of_force(self, a, fal, F):
        """Normalised fibre velocity of Thelen's relation (``calcdlceN``) at clamped activation
        ``a``, f_L ``fal`` and active fibre force F = a f_L f_V (normalised)."""
        afl = a * fal
        c, k, F1, v1, s0, s1 = self._pieces(afl, a)
        shortening = c * (F - afl) / (afl + F / self.af)
        lengthening = c * (F - afl) / (k * (afl * self.flen - F))
        return ca.if_else(F <= 0, -c + s0 * F,
                          ca.if_else(F <= afl, shortening, ca.if_else(F < F1, lengthening, v1 + s1 * (F - F1))))

    def force_of_velocity(self, a, fal, v):
        """The inverse: a f_L f_V at normalised fibre velocity ``v``."""
        afl = a * fal
        c, k, F1, v1, s0, s1 = self._pieces(afl, a)
        return ca.if_else(v <= -c, (v + c) / s0,
                          ca.if_else(v <= 0, afl * (c + v) / (c - v / self.af),
                                     ca.if_else(v < v1, afl * (c + k * self.flen * v) / (c + k * v),
                                                F1 + (v - v1) / s1)))

    # -- geometry and activation -----------------------------------------------------------
    @property
    def height(self) -> float:
        return self.optimal_fiber_length * math.sin(self.pennation_angle_at_optimal)

    @property
    def min_fiber_length(self) -> float:
        """The pennation model's shortest fibre, m (OpenSim's ``getMinimumFiberLength``)."""
        return P.pennation_min_fiber_length(self.optimal_fiber_length, self.pennation_angle_at_optimal,
                                            self.maximum_pennation_angle)

    # -- the muscle's state ---------------------------------------------------------------
    @property
    def state_names(self) -> tuple[str, ...]:
        return ("activation", "fiber_length_norm")

    def _lengths(self, a, lM_norm, length):
        """(clamped activation, l_M m clamped, cos(phi), f_T, f_L, f_PE) at the state."""
        lM = ca.fmax(lM_norm * self.optimal_fiber_length, self.min_fiber_length)
        cos_phi = P.cos_pennation(lM, self.height, self.maximum_pennation_angle,
                                  P.is_pennated(self.pennation_angle_at_optimal))
        ln = lM / self.optimal_fiber_length
        ft = self.ft((length - lM * cos_phi) / self.tendon_slack_length)
        return self.clamped_activation(a), lM, cos_phi, ft, self.fl(ln), self.fpe(ln)

    def _clamped(self, lM_norm, v):
        return ca.logic_and(lM_norm * self.optimal_fiber_length <= self.min_fiber_length, v <= 0)

    def fiber_velocity_norm(self, states, length):
        """Normalised fibre velocity (l_opt v_max) at the state, 0 where clamped."""
        a, _, cos_phi, ft, fal, fpe = self._lengths(states[0], states[1], length)
        v = self.velocity_of_force(a, fal, ft / cos_phi - fpe)
        return ca.if_else(self._clamped(states[1], v), 0.0, v)

    def force(self, states, length, velocity):
        return self.max_isometric_force * self._lengths(states[0], states[1], length)[3]

    def state_derivative(self, states, excitation, length, velocity):
        return [self.activation_derivative(excitation, states[0]),
                self.fiber_velocity_norm(states, length) * self.max_contraction_velocity]

    def residual(self, states, state_derivatives, excitation, length, velocity):
        r_act = state_derivatives[0] - self.activation_derivative(excitation, states[0])
        v = state_derivatives[1] / self.max_contraction_velocity
        a, _, cos_phi, ft, fal, fpe = self._lengths(states[0], states[1], length)
        balance = ft - cos_phi * (self.force_of_velocity(a, fal, v) + fpe)
        return [r_act, ca.if_else(self._clamped(states[1], v), v, balance)]

    def explicit_guard_active(self, states, length):
        """Never: the velocity is explicit (a clamped fibre is OpenSim's own)."""
        return 0.0

    @cached_property
    def _equilibrium_function(self):
        a, lM, L = ca.SX.sym("a"), ca.SX.sym("lM"), ca.SX.sym("L")
        ac, _, cos_phi, ft, fal, fpe = self._lengths(a, lM, L)
        return ca.Function("equilibrium", [a, lM, L], [ft - cos_phi * (ac * fal + fpe)])
