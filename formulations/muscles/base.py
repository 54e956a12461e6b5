"""The contract every muscle model follows.

A muscle model is a frozen parameter set plus CasADi-differentiable functions.
The functions accept CasADi ``SX``/``MX``/``DM`` expressions or plain floats and
return expressions of the same kind, so one definition serves the explicit form,
the implicit form, the Jacobians and the numerical checks.

Every muscle in a problem is driven through :class:`MuscleModel`:

1. ``state_names`` lists the muscle's own states (``activation``,
   ``fiber_length_norm``, ``calcium`` ...), in the order they appear in the
   problem's state vector.
2. ``state_derivative(states, excitation, length, velocity)`` returns the
   explicit derivatives of those states (explicit ODE form).
3. ``residual(states, state_derivatives, excitation, length, velocity)``
   returns the implicit residuals, zero when the derivatives are consistent
   (implicit DAE form). The number of residuals equals the number of states.
4. ``force(states, length, velocity)`` returns the force the muscle exerts
   along its path in N (tendon force for a compliant tendon).
5. ``equilibrium_states(activation, length)`` returns numeric states consistent
   with the given activation and path length at zero velocity (for initial
   conditions).

``length`` and ``velocity`` are the path length in m and its time derivative in
m/s as computed from the skeleton's coordinates.
"""

from __future__ import annotations

from typing import Protocol, Sequence, runtime_checkable


@runtime_checkable
class MuscleModel(Protocol):
    """Interface of one muscle-tendon unit as a problem uses it (see module docstring)."""

    name: str

    @property
    def state_names(self) -> tuple[str, ...]: ...

    def state_derivative(self, states: Sequence, excitation, length, velocity) -> list: ...

    def residual(self, states: Sequence, state_derivatives: Sequence, excitation, length,
                 velocity) -> list: ...

    def force(self, states: Sequence, length, velocity): ...

    def equilibrium_states(self, activation: float, length: float) -> list[float]: ...
