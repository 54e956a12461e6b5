"""MuJoCo's own muscle model, as MuJoCo computes it, with exact derivatives.

Source: MuJoCo's documentation (Modeling > Muscles) and its engine functions
``mju_muscleGain``, ``mju_muscleBias`` and ``mju_muscleDynamics`` (exposed by the
``mujoco`` Python package, against which ``tests/test_mujoco_muscle.py`` checks every
curve here on random inputs). A ``<muscle>`` actuator on a tendon has

- the actuator length ``len = gear * tendon length`` and velocity ``vel = gear * tendon
  velocity``; the optimal length ``L0 = (lengthrange1 - lengthrange0) / (range1 - range0)``,
  the normalised length ``L = range0 + (len - lengthrange0) / L0`` and velocity
  ``V = vel / (L0 vmax)``;
- the active force-length curve FL(L): four quadratic pieces through (lmin, 0),
  (a, 1/2), (1, 1), (b, 1/2), (lmax, 0) with a = (lmin + 1)/2, b = (1 + lmax)/2, zero
  outside [lmin, lmax];
- the force-velocity curve FV(V): 0 below V = -1, (V + 1)^2 up to 0,
  fvmax - (y - V)^2 / y up to y = fvmax - 1, fvmax beyond;
- the passive curve FP(L): 0 up to 1, fpmax x^2 / 2 with x = (L - 1)/(b - 1) up to b,
  fpmax (1/2 + (L - b)/(b - 1)) beyond (so fpmax is reached at b, not at lmax as the
  docs once said);
- the actuator force ``act * gain + bias`` with gain = -F0 FL FV and bias = -F0 FP, F0
  the ``force`` attribute or, where it is negative, ``scale / acc0``;
- the activation dynamics of Millard et al. (2013) ``adot = (u - act) / tau`` with u
  the control clamped to ``ctrlrange`` (where ``ctrllimited``) and then to [0, 1], tau_act' = tau_act (0.5 + 1.5 act_c), tau_deact' = tau_deact /
  (0.5 + 1.5 act_c), act_c = act clipped to [0, 1], and tau = tau_act' where u > act,
  tau_deact' otherwise; with ``tausmooth`` w > 0 the switch is smooth:
  tau = tau_deact' + (tau_act' - tau_deact') s((u - act)/w + 1/2), s MuJoCo's quintic
  sigmoid (0 below 0, 1 above 1, 6x^5 - 15x^4 + 10x^3 between).

The tendon is rigid (MuJoCo's muscles have no tendon compliance and no pennation): the
only state is the activation, and the force along the tendon is the tension
``gear F0 (act FL FV + FP)``. Every piece is a CasADi ``if_else`` of the same
expressions MuJoCo evaluates, so the explicit and implicit forms, their Jacobians and C
kernels integrate the user's own muscle; the curves are C1 (their second derivatives
jump at the joins, as MuJoCo's do), and the hard activation switch (tausmooth = 0) has a
kink in adot at u = act.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from ..support.validation import check_finite_fields


def quintic_sigmoid(x):
    """MuJoCo's ``mju_sigmoid``: 0 for x <= 0, 1 for x >= 1, 6x^5 - 15x^4 + 10x^3 between (the
    polynomial of Simbody's ``Function::Step`` too)."""
    inner = x * x * x * (x * (6 * x - 15) + 10)
    return ca.if_else(x <= 0, 0, ca.if_else(x >= 1, 1, inner))


@dataclass(frozen=True)
class MuJoCoMuscle:
    """One MuJoCo ``<muscle>`` actuator on a tendon (a :class:`~.base.MuscleModel`).

    Attributes
    ----------
    name : str
    max_isometric_force : float
        F0, N: MuJoCo's ``force``, or ``scale / acc0`` where that is negative.
    range : tuple of 2 floats
        Operating range of the normalised length (MuJoCo's ``range``, default 0.75 1.05).
    length_range : tuple of 2 floats
        The actuator's length range, m (MuJoCo's ``lengthrange``, computed at compile time).
    lmin, lmax : float
        Ends of the active force-length curve (normalised).
    vmax : float
        Shortening velocity at which force drops to zero, in L0 per second.
    fpmax : float
        Passive force at b = (1 + lmax)/2, in F0.
    fvmax : float
        Force at saturated lengthening, in F0.
    tau_activation, tau_deactivation : float
        s (MuJoCo's ``timeconst``).
    tausmooth : float
        Width of the smooth activation/deactivation switch (0: hard switch).
    gear : float
        The actuator's gear on its tendon (1 for almost every model).
    ctrlrange : tuple of 2 floats or None
        The control range MuJoCo clamps the excitation to first (``ctrllimited``; MyoSuite's
        muscles: 0.001 to 1), None where the control is not limited.
    """

    name: str
    max_isometric_force: float
    range: tuple
    length_range: tuple
    lmin: float = 0.5
    lmax: float = 1.6
    vmax: float = 1.5
    fpmax: float = 1.3
    fvmax: float = 1.2
    tau_activation: float = 0.01
    tau_deactivation: float = 0.04
    tausmooth: float = 0.0
    gear: float = 1.0
    ctrlrange: tuple | None = None

    def __post_init__(self):
        check_finite_fields(self, positive=("max_isometric_force", "vmax", "tau_activation",
                                            "tau_deactivation", "gear"),
                            nonnegative=("fpmax", "tausmooth"))
        r0, r1 = self.range
        lr0, lr1 = self.length_range
        where = f"MuJoCoMuscle({self.name!r})"
        if not r1 > r0:
            raise ValueError(f"{where}: range {self.range!r} must have range[1] > range[0]")
        if not lr1 > lr0:
            raise ValueError(f"{where}: length_range {self.length_range!r} must have "
                             f"length_range[1] > length_range[0] (give the muscle a lengthrange)")
        if not (self.lmin < 1 < self.lmax):
            raise ValueError(f"{where}: lmin {self.lmin!r} and lmax {self.lmax!r} must satisfy "
                             f"lmin < 1 < lmax")
        if not self.fvmax > 1:
            raise ValueError(f"{where}: fvmax {self.fvmax!r} must be > 1")

    # -- normalisation ----------------------------------------------------------------
    @property
    def optimal_length(self) -> float:
        """L0 = (lengthrange1 - lengthrange0) / (range1 - range0), m of actuator length."""
        return (self.length_range[1] - self.length_range[0]) / (self.range[1] - self.range[0])

    @property
    def optimal_fiber_length(self) -> float:
        """L0 in m of tendon length (what the reports call the optimal fiber length)."""
        return self.optimal_length / self.gear

    #: MuJoCo's muscles have no tendon: the whole path is "fiber".
    tendon_slack_length = 0.0
    rigid_tendon = True

    def normalised_length(self, length):
        """L of MuJoCo at tendon length ``length``, m."""
        return self.range[0] + (self.gear * length - self.length_range[0]) / self.optimal_length

    def normalised_velocity(self, velocity):
        """V of MuJoCo at tendon velocity ``velocity``, m/s."""
        return self.gear * velocity / (self.optimal_length * self.vmax)

    # -- curves (mju_muscleGain / mju_muscleBias) -------------------------------------
    def active_force_length(self, L):
        lmin, lmax = self.lmin, self.lmax
        a, b = 0.5 * (lmin + 1), 0.5 * (1 + lmax)
        rising = 0.5 * ((L - lmin) / (a - lmin)) ** 2
        top_lo = 1 - 0.5 * ((1 - L) / (1 - a)) ** 2
        top_hi = 1 - 0.5 * ((L - 1) / (b - 1)) ** 2
        falling = 0.5 * ((lmax - L) / (lmax - b)) ** 2
        inside = ca.if_else(L <= a, rising, ca.if_else(L <= 1, top_lo, ca.if_else(L <= b, top_hi, falling)))
        return ca.if_else(ca.logic_or(L < lmin, L > lmax), 0, inside)

    def force_velocity(self, V):
        y = self.fvmax - 1
        return ca.if_else(V <= -1, 0, ca.if_else(V <= 0, (V + 1) ** 2,
                                                 ca.if_else(V <= y, self.fvmax - (y - V) ** 2 / y, self.fvmax)))

    def passive_force_length(self, L):
        b = 0.5 * (1 + self.lmax)
        x = (L - 1) / (b - 1)
        return self.fpmax * ca.if_else(L <= 1, 0, ca.if_else(L <= b, 0.5 * x * x, 0.5 + (L - b) / (b - 1)))

    # -- activation (mju_muscleDynamics) ---------------------------------------------
    def activation_derivative(self, excitation, activation):
        u = excitation
        if self.ctrlrange is not None:  # mj_fwdActuation clamps the control first
            u = ca.fmin(ca.fmax(u, self.ctrlrange[0]), self.ctrlrange[1])
        u = ca.fmin(ca.fmax(u, 0), 1)
        a_c = ca.fmin(ca.fmax(activation, 0), 1)
        tau_act = self.tau_activation * (0.5 + 1.5 * a_c)
        tau_deact = self.tau_deactivation / (0.5 + 1.5 * a_c)
        d = u - activation
        if self.tausmooth > 0:
            tau = tau_deact + (tau_act - tau_deact) * quintic_sigmoid(d / self.tausmooth + 0.5)
        else:
            tau = ca.if_else(d > 0, tau_act, tau_deact)
        return d / tau

    # -- MuscleModel --------------------------------------------------------------------
    @property
    def state_names(self) -> tuple[str, ...]:
        return ("activation",)

    def actuator_force(self, activation, length, velocity):
        """MuJoCo's actuator force ``act gain + bias`` (negative when pulling), N."""
        L, V = self.normalised_length(length), self.normalised_velocity(velocity)
        F0 = self.max_isometric_force
        return -F0 * self.active_force_length(L) * self.force_velocity(V) * activation \
            - F0 * self.passive_force_length(L)

    def force(self, states, length, velocity):
        """Tension along the tendon, N (``-gear`` times the actuator force)."""
        return -self.gear * self.actuator_force(states[0], length, velocity)

    def state_derivative(self, states, excitation, length, velocity):
        return [self.activation_derivative(excitation, states[0])]

    def state_derivative_checked(self, states, excitation, length, velocity):
        return self.state_derivative(states, excitation, length, velocity), 0

    def residual(self, states, state_derivatives, excitation, length, velocity):
        return [state_derivatives[0] - self.activation_derivative(excitation, states[0])]

    def equilibrium_states(self, activation: float, length: float) -> list[float]:
        if not 0.0 <= activation <= 1.0:
            raise ValueError(f"activation must be in [0, 1], got {activation!r}")
        return [activation]

    def mujoco_parameters(self) -> dict:
        """The parameters as MuJoCo names them (for reports and the import record)."""
        return {"force": self.max_isometric_force, "range": list(self.range),
                "lengthrange": list(self.length_range), "lmin": self.lmin, "lmax": self.lmax,
                "vmax": self.vmax, "fpmax": self.fpmax, "fvmax": self.fvmax,
                "timeconst": [self.tau_activation, self.tau_deactivation],
                "tausmooth": self.tausmooth, "gear": self.gear,
                "ctrlrange": list(self.ctrlrange) if self.ctrlrange is not None else None}


def peak_force(model, actuator: int) -> float:
    """F0 of MuJoCo's muscle ``actuator``: its ``force``, or ``scale / acc0`` where ``force``
    is negative (mju_muscleGain)."""
    g = model.actuator_gainprm[actuator]
    return float(g[2]) if g[2] >= 0 else float(g[3]) / max(float(model.actuator_acc0[actuator]), 1e-15)


def muscle_from_mujoco(model, actuator: int, name: str | None = None) -> MuJoCoMuscle:
    """The :class:`MuJoCoMuscle` of compiled MuJoCo ``model``'s muscle ``actuator``."""
    g = model.actuator_gainprm[actuator]
    dyn = model.actuator_dynprm[actuator]
    F0 = peak_force(model, actuator)
    lr = tuple(float(v) for v in model.actuator_lengthrange[actuator])
    return MuJoCoMuscle(name=name or f"muscle{actuator}", max_isometric_force=F0,
                        range=(float(g[0]), float(g[1])), length_range=lr,
                        lmin=float(g[4]), lmax=float(g[5]), vmax=float(g[6]), fpmax=float(g[7]),
                        fvmax=float(g[8]), tau_activation=float(dyn[0]), tau_deactivation=float(dyn[1]),
                        tausmooth=float(dyn[2]), gear=float(model.actuator_gear[actuator, 0]),
                        ctrlrange=(tuple(float(v) for v in model.actuator_ctrlrange[actuator])
                                   if model.actuator_ctrllimited[actuator] else None))


__all__ = ["MuJoCoMuscle", "muscle_from_mujoco", "peak_force"]
