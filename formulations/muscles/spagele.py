"""The muscle model of Spägele (1998) as stated by Stelzer & von Stryk (paper 002).

Source: M. Stelzer, O. von Stryk, *Efficient forward dynamics simulation and
optimization of human body dynamics*, ZAMM (preprint), section 3.2 (paper 002 in
``../shared/papers``):

- calcium dynamics, eq. 6:  dgamma/dt = b2 (b3 u - gamma), 1/s;
- activation-force relation, eq. 7:  f_AD = (b1 gamma)^3 / (1 + (b1 gamma)^3);
- force-velocity, eq. 4 (v_max < 0, shortening v < 0):
  v <= 0: (1 - v / v_max) / (1 + v / (v_max c3));
  v > 0:  (1 - 1.33 v / (v_max c4)) / (1 - v / (v_max c4));
- tension-length, eq. 5:  exp(-(1/c1) (1 - l / (1.1 l0))^3) for l <= 1.1 l0, else
  exp(-(1/c2) (l / (1.1 l0) - 1)^3);
- parallel elastic element and damping, eq. 10:
  F_PEE = k1 (exp(k2 (l - k3)) - 1) + k4 (exp(k5 (l - k6)) - 1),  F_DE = k0 v;
- total force, eq. 11:  F = F_max f_AD f_TL f_FV + F_PEE + F_DE.

The tendon is rigid: l and v are the path length and velocity (paper 002 eq. 8).
The paper's text gives c4 = -(0.33/2) c3 / (1 + c3); its parameter table (Fig. 5)
does not follow that formula, and we use the table. With the table's c4 the
force-velocity curve is continuous but its slope jumps at v = 0 (as published).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from ..support.validation import check_finite_fields


@dataclass(frozen=True)
class SpageleMuscle:
    """One muscle of the Spägele model (a :class:`~formulations.muscles.base.MuscleModel`).

    Attributes (units as in paper 002 Fig. 5)
    ----------
    b1, b2, b3 : float
        Activation constants: b1 (dimensionless), b2 (1/s), b3 (dimensionless).
    k0 : float
        Damping, N s/m.
    k1, k4 : float
        Parallel elastic amplitudes, N.
    k2, k5 : float
        Parallel elastic exponents, 1/m.
    k3, k6 : float
        Parallel elastic reference lengths, m.
    c1, c2 : float
        Tension-length widths (shortening, lengthening side).
    c3, c4 : float
        Force-velocity shape (shortening, lengthening side).
    rest_length : float
        l0^M, m (the tension-length peak is at 1.1 l0).
    max_velocity : float
        v_max^M, m/s, negative (shortening).
    max_isometric_force : float
        F_max^iso, N.
    """

    name: str
    b1: float
    b2: float
    b3: float
    k0: float
    k1: float
    k2: float
    k3: float
    k4: float
    k5: float
    k6: float
    c1: float
    c2: float
    c3: float
    c4: float
    rest_length: float
    max_velocity: float
    max_isometric_force: float

    def __post_init__(self):
        check_finite_fields(self, positive=("b1", "b2", "c1", "c2", "c3", "c4", "rest_length",
                                            "max_isometric_force"),
                            nonnegative=("b3", "k0"))
        if not self.max_velocity < 0:
            raise ValueError(f"SpageleMuscle({self.name!r}): 'max_velocity' is the shortening "
                             f"velocity and must be negative (paper 002 Fig. 5), got "
                             f"{self.max_velocity!r}.")

    state_names = ("calcium",)

    def force_velocity(self, velocity):
        """f_FV of eq. 4 (v in m/s, shortening negative)."""
        vm, c3, c4 = self.max_velocity, self.c3, self.c4
        shortening = (1 - velocity / vm) / (1 + velocity / (vm * c3))
        lengthening = (1 - 1.33 * velocity / (vm * c4)) / (1 - velocity / (vm * c4))
        return ca.if_else(velocity <= 0, shortening, lengthening)

    def tension_length(self, length):
        """f_TL of eq. 5 (l in m)."""
        x = length / (1.1 * self.rest_length)
        return ca.if_else(x <= 1, ca.exp(-(1 - x) ** 3 / self.c1), ca.exp(-(x - 1) ** 3 / self.c2))

    def activation_force(self, calcium):
        """f_AD of eq. 7."""
        y = (self.b1 * calcium) ** 3
        return y / (1 + y)

    def parallel_elastic(self, length):
        """F_PEE of eq. 10, N."""
        return (self.k1 * (ca.exp(self.k2 * (length - self.k3)) - 1)
                + self.k4 * (ca.exp(self.k5 * (length - self.k6)) - 1))

    def damping(self, velocity):
        """F_DE of eq. 10, N."""
        return self.k0 * velocity

    def force(self, states, length, velocity):
        """Total force of eq. 11, N."""
        return (self.max_isometric_force * self.activation_force(states[0])
                * self.tension_length(length) * self.force_velocity(velocity)
                + self.parallel_elastic(length) + self.damping(velocity))

    def state_derivative(self, states, excitation, length, velocity):
        return [self.b2 * (self.b3 * excitation - states[0])]

    def residual(self, states, state_derivatives, excitation, length, velocity):
        return [state_derivatives[0] - self.b2 * (self.b3 * excitation - states[0])]

    def equilibrium_states(self, activation: float, length: float) -> list[float]:
        """Steady calcium level; ``activation`` is gamma itself (b3 u at steady state)."""
        if not 0.0 <= activation <= 1.0:
            raise ValueError(f"activation must be in [0, 1], got {activation!r}")
        return [float(activation)]
