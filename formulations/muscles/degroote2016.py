"""De Groote et al. (2016) Hill-type muscle-tendon unit, as published.

Source: F. De Groote, A. L. Kinney, A. V. Rao, B. J. Fregly (2016), *Evaluation of
direct collocation optimal control problem formulations for solving the muscle
redundancy problem*, Ann. Biomed. Eng. 44(10):2922-2936 (paper 001 in
``../shared/papers``), eqs. 1-7, and its online supplement for the curves:

- tendon force-length  f_t(lT) = c1 exp(kT (lT - c2)) - c3 (+ shift), c1 = 0.2,
  c2 = 0.995, c3 = 0.25, kT = 35. For kT != 35 the authors' code adds
  ``shift = c1 (exp(35 (1 - c2)) - exp(kT (1 - c2)))`` so that f_t(1) does not depend
  on kT (the "kT shift").
- active force-length: sum of three Gaussian-like terms
  b1i exp(-0.5 (lM - b2i)^2 / (b3i + b4i lM)^2) with the supplement's 3-decimal
  constants (the supplement prints the denominator unsquared; the authors' code and
  OpenSim square it, which is what makes it Gaussian-like; we square it).
- passive force-length: (exp(kPE (lM - 1) / e0) - 1) / (exp(kPE) - 1), kPE = 4, e0 = 0.6.
- force-velocity: f_v(v) = d1 ln(d2 v + d3 + sqrt((d2 v + d3)^2 + 1)) + d4 (an asinh),
  d1 = -0.318, d2 = -8.149, d3 = -0.374, d4 = 0.886; its inverse
  v = (sinh((f_v - d4) / d1) - d3) / d2. v is normalised by v_max = 10 l_opt / s.
- activation dynamics eqs. 1-2 with b = 0.1, tau_a = 0.015 s, tau_d = 0.060 s.
- pennation eqs. 5-7 (constant fiber width l_opt sin(alpha_opt)).

All quantities are normalised: lengths by l_opt (fiber) or l_s (tendon), forces by
F_max, velocities by v_max. Units of the parameter set are SI (N, m, rad, s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import casadi as ca

from ..support.validation import check_finite_fields


@dataclass(frozen=True)
class DeGrooteCurves:
    """Constants of one member of the De Groote 2016 curve family (dimensionless).

    Attributes
    ----------
    b1, b2, b3, b4 : tuple of 3 floats
        Active force-length Gaussian-like terms (amplitude, centre, width, width slope).
    kPE, e0 : float
        Passive force-length exponential shape and strain at one normalised force.
    passive_zero_length : float
        Normalised fiber length at which the passive curve is zero (1.0 as published;
        OpenSim uses 0.2).
    c1, c2, c3 : float
        Tendon force-length constants.
    tendon_stiffness : float
        Default kT.
    tendon_shift : bool
        Whether the kT shift keeps f_t(1) independent of kT (published code: yes).
    d1, d2, d3, d4 : float
        Force-velocity constants.
    tau_activation, tau_deactivation : float
        Activation and deactivation time constants, s.
    activation_smoothing : float
        The b of eq. 1 (transition smoothness).
    """

    name: str
    b1: tuple[float, float, float]
    b2: tuple[float, float, float]
    b3: tuple[float, float, float]
    b4: tuple[float, float, float]
    kPE: float
    e0: float
    passive_zero_length: float
    c1: float
    c2: float
    c3: float
    tendon_stiffness: float
    tendon_shift: bool
    d1: float
    d2: float
    d3: float
    d4: float
    tau_activation: float
    tau_deactivation: float
    activation_smoothing: float

    def __post_init__(self):
        check_finite_fields(self, positive=("kPE", "e0", "c1", "tendon_stiffness",
                                            "tau_activation", "tau_deactivation"))

    # -- tendon ---------------------------------------------------------------------
    def _tendon_shift(self, kT):
        if not self.tendon_shift:
            return 0.0
        ref = 35.0  # kT of the published curve; the shift is zero there.
        return self.c1 * (math.exp(ref * (1.0 - self.c2)) - ca.exp(kT * (1.0 - self.c2)))

    def tendon_force_length(self, tendon_length_norm, tendon_stiffness=None):
        """Normalised tendon force f_t at normalised tendon length l_T / l_s."""
        kT = self.tendon_stiffness if tendon_stiffness is None else tendon_stiffness
        return (self.c1 * ca.exp(kT * (tendon_length_norm - self.c2)) - self.c3
                + self._tendon_shift(kT))

    def tendon_length_from_force(self, tendon_force_norm, tendon_stiffness=None):
        """Inverse of :meth:`tendon_force_length` (normalised length from normalised force)."""
        kT = self.tendon_stiffness if tendon_stiffness is None else tendon_stiffness
        return self.c2 + ca.log((tendon_force_norm + self.c3 - self._tendon_shift(kT))
                                / self.c1) / kT

    # -- fiber ----------------------------------------------------------------------
    def active_force_length(self, fiber_length_norm):
        """Active force-length multiplier (three Gaussian-like terms)."""
        x = fiber_length_norm
        return sum(b1 * ca.exp(-0.5 * (x - b2) ** 2 / (b3 + b4 * x) ** 2)
                   for b1, b2, b3, b4 in zip(self.b1, self.b2, self.b3, self.b4))

    def passive_force_length(self, fiber_length_norm):
        """Passive force-length multiplier; zero at ``passive_zero_length``."""
        offset = math.exp(self.kPE * (self.passive_zero_length - 1.0) / self.e0)
        return ((ca.exp(self.kPE * (fiber_length_norm - 1.0) / self.e0) - offset)
                / (math.exp(self.kPE) - offset))

    def force_velocity(self, fiber_velocity_norm):
        """Force-velocity multiplier at normalised fiber velocity (v / v_max, lengthening > 0).

        The supplement's d1 ln(y + sqrt(y^2 + 1)) + d4 is d1 asinh(y) + d4; asinh avoids the
        cancellation of the logarithm's argument for large negative y (fast shortening)."""
        y = self.d2 * fiber_velocity_norm + self.d3
        return self.d1 * ca.asinh(y) + self.d4

    def force_velocity_inverse(self, force_velocity_multiplier):
        """Normalised fiber velocity at which :meth:`force_velocity` equals the argument."""
        return (ca.sinh((force_velocity_multiplier - self.d4) / self.d1) - self.d3) / self.d2

    # -- activation -----------------------------------------------------------------
    def activation_derivative(self, excitation, activation):
        """da/dt of paper 001 eqs. 1-2, 1/s."""
        e, a = excitation, activation
        f = 0.5 * ca.tanh(self.activation_smoothing * (e - a))
        z = 0.5 + 1.5 * a
        return ((f + 0.5) / (self.tau_activation * z)
                + (-f + 0.5) * z / self.tau_deactivation) * (e - a)


#: The published curve set (paper 001 and its supplement).
DEGROOTE2016_CURVES = DeGrooteCurves(
    name="degroote2016",
    b1=(0.815, 0.433, 0.100), b2=(1.055, 0.717, 1.000),
    b3=(0.162, -0.030, 0.354), b4=(0.063, 0.200, 0.000),
    kPE=4.0, e0=0.6, passive_zero_length=1.0,
    c1=0.200, c2=0.995, c3=0.250, tendon_stiffness=35.0, tendon_shift=True,
    d1=-0.318, d2=-8.149, d3=-0.374, d4=0.886,
    tau_activation=0.015, tau_deactivation=0.060, activation_smoothing=0.1,
)


@dataclass(frozen=True)
class DeGrooteMuscle:
    """One muscle-tendon unit with De Groote 2016 curves (a :class:`MuscleModel`).

    Attributes
    ----------
    name : str
    max_isometric_force : float
        F_max, N.
    optimal_fiber_length : float
        l_opt, m.
    tendon_slack_length : float
        l_s, m.
    pennation_angle_at_optimal : float
        alpha_opt, rad.
    max_contraction_velocity : float
        v_max in optimal fiber lengths per second (10 in paper 001).
    tendon_stiffness : float or None
        kT; ``None`` takes the curve set's default (35 published).
    rigid_tendon : bool
        If true the tendon is inextensible (length l_s); the only state is activation.
    curves : DeGrooteCurves
        The curve constants (published by default).
    activation_guard : float
        Explicit form only: the product a * f_act is floored at this value before the
        force-velocity curve is inverted (paper 000 section 2.2's singularity at zero
        activation; paper 001 bounds activation at 0.01 for the same reason). Where the
        floor is active the explicit form no longer equals the implicit one.
    velocity_clip : float
        Explicit form only: the normalised fiber velocity is limited to
        +-``velocity_clip`` by clipping the force-velocity multiplier before inversion
        (the sinh inverse overflows otherwise).
    fiber_damping : float
        beta, normalised fiber damping: the fiber force gains F_max beta v/v_max (OpenSim's
        ``fiber_damping`` property). With beta > 0 the force equilibrium has a unique fiber
        velocity at any activation, zero included, so the explicit form needs no guard: it
        solves a f_act f_v(v) + beta v = F_T / cos(alpha) - f_pas by a monotone Newton
        iteration written as plain expressions (:meth:`damped_fiber_velocity`; it generates
        C and its Jacobians are exact derivatives of the converged iteration) and stays
        equal to the implicit form everywhere.

    States are ``("activation", "fiber_length_norm")`` for a compliant tendon
    (formulations 2/4 of paper 001, the state choice of paper 000) and
    ``("activation",)`` for a rigid tendon.
    """

    name: str
    max_isometric_force: float
    optimal_fiber_length: float
    tendon_slack_length: float
    pennation_angle_at_optimal: float = 0.0
    max_contraction_velocity: float = 10.0
    tendon_stiffness: float | None = None
    rigid_tendon: bool = False
    curves: DeGrooteCurves = field(default=DEGROOTE2016_CURVES)
    activation_guard: float = 0.01
    velocity_clip: float = 2.0
    fiber_damping: float = 0.0

    def __post_init__(self):
        check_finite_fields(self, positive=("max_isometric_force", "optimal_fiber_length",
                                            "tendon_slack_length", "max_contraction_velocity",
                                            "activation_guard", "velocity_clip"),
                            nonnegative=("pennation_angle_at_optimal", "fiber_damping"))
        if self.tendon_stiffness is not None and not (math.isfinite(self.tendon_stiffness)
                                                      and self.tendon_stiffness > 0):
            raise ValueError(f"DeGrooteMuscle({self.name!r}): parameter 'tendon_stiffness' "
                             f"must be a finite number > 0 or None, got {self.tendon_stiffness!r}.")
        if not self.pennation_angle_at_optimal < math.pi / 2:
            raise ValueError(f"DeGrooteMuscle({self.name!r}): 'pennation_angle_at_optimal' must "
                             f"be below pi/2 rad, got {self.pennation_angle_at_optimal!r}.")

    # -- geometry -------------------------------------------------------------------
    @property
    def kT(self) -> float:
        return self.curves.tendon_stiffness if self.tendon_stiffness is None else self.tendon_stiffness

    @property
    def fiber_width(self) -> float:
        """Constant fiber 'height' l_opt sin(alpha_opt) of eq. 6, m."""
        return self.optimal_fiber_length * math.sin(self.pennation_angle_at_optimal)

    @property
    def max_velocity(self) -> float:
        """v_max in m/s."""
        return self.max_contraction_velocity * self.optimal_fiber_length

    def _fiber_geometry(self, fiber_length_norm, length):
        lM = fiber_length_norm * self.optimal_fiber_length
        along = ca.sqrt(lM * lM - self.fiber_width ** 2)  # lM cos(alpha), eq. 6
        cos_alpha = along / lM
        tendon_length_norm = (length - along) / self.tendon_slack_length  # eq. 5
        return cos_alpha, tendon_length_norm

    def rigid_fiber(self, length, velocity):
        """Normalised fiber length, normalised fiber velocity and cos(alpha) for a rigid tendon."""
        along = length - self.tendon_slack_length
        lM = ca.sqrt(along * along + self.fiber_width ** 2)
        cos_alpha = along / lM
        return lM / self.optimal_fiber_length, velocity * cos_alpha / self.max_velocity, cos_alpha

    # -- MuscleModel ----------------------------------------------------------------
    @property
    def state_names(self) -> tuple[str, ...]:
        return ("activation",) if self.rigid_tendon else ("activation", "fiber_length_norm")

    def fiber_force_norm(self, activation, fiber_length_norm, fiber_velocity_norm):
        """Normalised fiber force a f_act f_v + f_pas (+ beta v) (eq. 4 over F_max)."""
        c = self.curves
        f = (activation * c.active_force_length(fiber_length_norm)
             * c.force_velocity(fiber_velocity_norm) + c.passive_force_length(fiber_length_norm))
        if self.fiber_damping:
            f = f + self.fiber_damping * fiber_velocity_norm
        return f

    #: Newton iterations of :meth:`damped_fiber_velocity` (6 reach |r| < 1e-14 from the
    #: bounding start on 400 000 random (P, g) including P = 0; 8 leave a margin).
    damped_newton_iterations = 8
    #: Residual (normalised force) above which the damped solve counts as unconverged.
    damped_residual_tolerance = 1e-10

    def damped_fiber_velocity(self, drive, target):
        """Normalised fiber velocity v with P f_v(v) + beta v = g, and its residual.

        ``drive`` is P = a f_act (floored at 0: a negative activation, which only an
        overshooting explicit step produces, acts as zero), ``target`` is
        g = F_T / cos(alpha) - f_pas. With s = asinh(d2 v + d3) the curve is
        f_v = d1 s + d4 and the equation becomes

            phi(s) = a s + b sinh(s) = c,   a = P |d1|, b = beta / |d2|,
            c = P d4 - g - beta d3 / d2,

        phi odd, increasing and convex for s > 0. The start
        s0 = sign(c) min(|c| / a, asinh(|c| / b)) (the undamped solution, or the pure-damping
        one, whichever is nearer zero) lies beyond the root, so Newton's iterates move
        monotonically towards it without overshoot: no bracketing or line search is needed.
        Returns (v, |r|) with r = P f_v(v) + beta v - g (evaluated as c - phi(s)) after
        :attr:`damped_newton_iterations` iterations.
        """
        c = self.curves
        P = ca.fmax(drive, 0.0)
        a = P * abs(c.d1)
        b = self.fiber_damping / abs(c.d2)
        rhs = P * c.d4 - target - self.fiber_damping * c.d3 / c.d2
        mag = ca.fabs(rhs)
        # The floor keeps the unused branch's derivative finite at P = 0 (where |c| / a
        # would be infinite and its derivative times the floor's zero slope NaN); below it
        # |c| / a exceeds asinh(|c| / b) by far, so the start is unchanged.
        s = ca.sign(rhs) * ca.fmin(mag / ca.fmax(a, 1e-12), ca.asinh(mag / b))
        for _ in range(self.damped_newton_iterations):
            e = ca.exp(s)
            s = s - (a * s + b * 0.5 * (e - 1.0 / e) - rhs) / (a + b * 0.5 * (e + 1.0 / e))
        sinh_s = ca.sinh(s)
        # The residual in s equals r(v) in exact arithmetic; in v it would suffer the
        # cancellation of log(y + sqrt(y^2 + 1)) at fast shortening.
        residual = ca.fabs(rhs - (a * s + b * sinh_s))
        return (sinh_s - c.d3) / c.d2, residual

    def tendon_force_norm(self, fiber_length_norm, length):
        """Normalised tendon force at a fiber length and path length (eqs. 3, 5, 6)."""
        _, lT = self._fiber_geometry(fiber_length_norm, length)
        return self.curves.tendon_force_length(lT, self.kT)

    def force(self, states, length, velocity):
        if self.rigid_tendon:
            lM, vM, cos_alpha = self.rigid_fiber(length, velocity)
            return self.max_isometric_force * cos_alpha * self.fiber_force_norm(states[0], lM, vM)
        return self.max_isometric_force * self.tendon_force_norm(states[1], length)

    def fiber_velocity_explicit(self, activation, fiber_length_norm, length):
        """Normalised fiber velocity from the force equilibrium (explicit form).

        Inverts eq. 4 with eq. 7: f_v = (F_T / cos(alpha) - f_pas) / (a f_act). The product
        a f_act is floored at ``activation_guard`` and f_v clipped to the curve's values at
        +-``velocity_clip`` (see class docstring). With fiber damping the damped
        equilibrium is solved instead (:meth:`damped_fiber_velocity`).
        """
        return self._fiber_velocity_explicit(activation, fiber_length_norm, length)[0]

    def _fiber_velocity_explicit(self, activation, fiber_length_norm, length):
        """(v, number of unconverged solves: 0 or 1) of :meth:`fiber_velocity_explicit`."""
        c = self.curves
        cos_alpha, lT = self._fiber_geometry(fiber_length_norm, length)
        FT = c.tendon_force_length(lT, self.kT)
        if self.fiber_damping:
            P = activation * c.active_force_length(fiber_length_norm)
            g = FT / cos_alpha - c.passive_force_length(fiber_length_norm)
            v, residual = self.damped_fiber_velocity(P, g)
            return v, residual > self.damped_residual_tolerance
        drive = ca.fmax(activation * c.active_force_length(fiber_length_norm), self.activation_guard)
        fv = (FT / cos_alpha - c.passive_force_length(fiber_length_norm)) / drive
        lo = c.force_velocity(-self.velocity_clip)
        hi = c.force_velocity(self.velocity_clip)
        return c.force_velocity_inverse(ca.fmin(ca.fmax(fv, lo), hi)), 0

    def state_derivative(self, states, excitation, length, velocity):
        return self.state_derivative_checked(states, excitation, length, velocity)[0]

    def state_derivative_checked(self, states, excitation, length, velocity):
        """(:meth:`state_derivative`, number of inner solves that did not converge)."""
        adot = self.curves.activation_derivative(excitation, states[0])
        if self.rigid_tendon:
            return [adot], 0
        v, unconverged = self._fiber_velocity_explicit(states[0], states[1], length)
        return [adot, v * self.max_contraction_velocity], unconverged

    def residual(self, states, state_derivatives, excitation, length, velocity):
        r_act = state_derivatives[0] - self.curves.activation_derivative(excitation, states[0])
        if self.rigid_tendon:
            return [r_act]
        a, lM = states[0], states[1]
        vM = state_derivatives[1] / self.max_contraction_velocity
        cos_alpha, lT = self._fiber_geometry(lM, length)
        r_eq = (self.curves.tendon_force_length(lT, self.kT)
                - cos_alpha * self.fiber_force_norm(a, lM, vM))  # eq. 7, normalised by F_max
        return [r_act, r_eq]

    def explicit_guard_active(self, states, length):
        """1 where the explicit form's activation floor or velocity clip changes the result."""
        if self.rigid_tendon:
            return 0.0
        c = self.curves
        a, lM = states[0], states[1]
        if self.fiber_damping:  # only a negative drive, floored at zero, changes the result
            return a * c.active_force_length(lM) < 0
        cos_alpha, lT = self._fiber_geometry(lM, length)
        prod = a * c.active_force_length(lM)
        fv = (c.tendon_force_length(lT, self.kT) / cos_alpha - c.passive_force_length(lM)) / ca.fmax(
            prod, self.activation_guard)
        return ca.logic_or(prod < self.activation_guard,
                           ca.logic_or(fv < c.force_velocity(-self.velocity_clip),
                                       fv > c.force_velocity(self.velocity_clip)))

    @cached_property
    def _equilibrium_function(self):
        a, lM, L = ca.SX.sym("a"), ca.SX.sym("lM"), ca.SX.sym("L")
        cos_alpha, lT = self._fiber_geometry(lM, L)
        r = self.curves.tendon_force_length(lT, self.kT) - cos_alpha * self.fiber_force_norm(a, lM, 0.0)
        return ca.Function("equilibrium", [a, lM, L], [r])

    def equilibrium_states(self, activation: float, length: float) -> list[float]:
        """States at zero fiber velocity: tendon and fiber forces in balance (eq. 7)."""
        if not 0.0 <= activation <= 1.0:
            raise ValueError(f"activation must be in [0, 1], got {activation!r}")
        if self.rigid_tendon:
            return [activation]
        from scipy.optimize import brentq

        f = lambda x: float(self._equilibrium_function(activation, x, length))  # noqa: E731
        width = self.fiber_width / self.optimal_fiber_length
        lo = max(width * 1.0001, 0.05)
        hi = max(math.sqrt(max(length - 0.9 * self.tendon_slack_length, 0.0) ** 2
                           + self.fiber_width ** 2) / self.optimal_fiber_length, lo * 2)
        while f(hi) > 0 and hi < 10:
            hi *= 1.5
        if f(lo) < 0 or f(hi) > 0:
            raise ValueError(
                f"DeGrooteMuscle({self.name!r}): no fiber-tendon equilibrium for path length "
                f"{length!r} m (tendon slack {self.tendon_slack_length} m, optimal fiber "
                f"{self.optimal_fiber_length} m); check the path length and parameters.")
        return [activation, brentq(f, lo, hi, xtol=1e-14, rtol=1e-14)]
