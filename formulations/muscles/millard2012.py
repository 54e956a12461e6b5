"""OpenSim's ``Millard2012EquilibriumMuscle``, as OpenSim 4.6 evaluates it.

Millard, Uchida, Seth & Delp (2013), J. Biomech. Eng. 135(2):021005: a Hill-type
muscle-tendon unit with C2-continuous Bézier curves (:mod:`formulations.muscles.bezier`),
the states activation and fibre length, and OpenSim's choices around them (opensim-core
``OpenSim/Actuators/Millard2012EquilibriumMuscle.cpp``,
``MuscleFirstOrderActivationDynamicModel.cpp``, ``MuscleFixedWidthPennationModel.cpp``; the
equations carried over, the code written here; tests/test_millard2012.py checks the state
derivatives and the tendon force against OpenSim's own at random states):

- activation: a_c = clamp(a, a_min, 1), tau = tau_a (0.5 + 1.5 a_c) when u > a_c, else
  tau_d / (0.5 + 1.5 a_c), da/dt = (u - a_c) / tau; the force uses a_c (``minimum_activation``
  0.01 by default). The excitation u is clamped to the muscle's ``min_control`` ..
  ``max_control`` (0 .. 1 here by default; a Millard muscle in a file has 0.01 .. 1). OpenSim
  requires min_control >= minimum_activation but leaves the clamp to its controllers: below
  a_min its activation state would fall without bound while the force stays at a_min's;
- pennation at fixed width h = l_opt sin(alpha_opt): sin(phi) = h / l_M, phi at most
  ``maximum_pennation_angle`` (acos 0.1); the fibre never shorter than l_min = max(the
  active-force-length curve's lowest length l_opt x0, h / sin(phi_max) for a pennated
  muscle, else 0.01 l_opt); at l_min and shortening the fibre is clamped (velocity 0, f_v 1);
- the equilibrium f_T(l_T) = cos(phi) (a_c f_L(l_M) f_V(v) + f_PE(l_M) + beta v), v the fibre
  velocity in l_opt v_max, beta = ``fiber_damping`` (0.1 by default; 0 gives OpenSim's
  undamped model through the inverse force-velocity curve, exact here too);
- ``ignore_tendon_compliance``: a rigid tendon of the slack length, the fibre found from the
  path (activation the only state).

The explicit form solves the equilibrium for v. Both a f_L f_V(v) + beta v and the right-hand
side are known at the fibre's length, and f_V is a chain of Bézier segments
(x(u), y(u)), so on each segment the equation is P y(u) + beta x(u) = g in its parameter u, a
quintic in u. The segment whose ends bracket the root holds it (the left side increases
with v). Bisection steps and then Newton steps solve it, all as plain expressions, so the
explicit form has exact derivatives and compiles to C like every other muscle. OpenSim's
own damped solve is Newton in v to 1e-10 F_max, and its undamped one is the inverse curve.
Both give the same root.
"""

from __future__ import annotations

import inspect
import math
from dataclasses import dataclass, field
from functools import cached_property

import casadi as ca
import numpy as np

from ..support.validation import check_finite_fields
from . import bezier as B
from . import opensim_parts as P

#: Bisection halvings and Newton steps of the segment-wise velocity solve (module docstring):
#: 6 halvings leave an interval of 1/64 of a segment, then 5 Newton steps reach rounding
#: (a residual under 1e-13 F_max, tested at random states against OpenSim).
BISECTIONS = 6
NEWTON_STEPS = 5
#: OpenSim's MIN_NONZERO_DAMPING_COEFFICIENT: a smaller fiber_damping is taken as none.
MIN_DAMPING = 0.001
#: SimTK::SignificantReal for doubles, eps^(7/8): the smallest fibre length OpenSim allows.
SIGNIFICANT_REAL = float(np.finfo(float).eps) ** 0.875


def _defaults(fn) -> dict:
    """A curve builder's default parameters (OpenSim's property defaults)."""
    return {k: v.default for k, v in inspect.signature(fn).parameters.items()}


@dataclass(frozen=True)
class MillardCurves:
    """The four curves' parameters as OpenSim's properties (each a dict of its curve's
    property names, OpenSim's defaults for those missing), and the passive curves built from
    them."""

    active_force_length: tuple = ()
    force_velocity: tuple = ()
    fiber_force_length: tuple = ()
    tendon_force_length: tuple = ()

    @classmethod
    def of(cls, **curves) -> MillardCurves:
        """From dicts: ``MillardCurves.of(tendon_force_length={"strain_at_one_norm_force": 0.1})``."""
        unknown = set(curves) - {"active_force_length", "force_velocity", "fiber_force_length",
                                 "tendon_force_length"}
        if unknown:
            raise ValueError(f"MillardCurves: unknown curves {sorted(unknown)}")
        return cls(**{k: tuple(sorted((str(n), float(v)) for n, v in dict(p).items())) for k, p in curves.items()})

    # the active force-length and force-velocity curves in use are the muscle's own
    # (MillardMuscle.fl, .fv: OpenSim updates their parameters)
    @cached_property
    def fpe(self) -> B.BezierCurve:
        return B.fiber_force_length(**dict(self.fiber_force_length))

    @cached_property
    def ft(self) -> B.BezierCurve:
        return B.tendon_force_length(**dict(self.tendon_force_length))


@dataclass(frozen=True)
class MillardMuscle(P.EquilibriumMuscle):
    """One ``Millard2012EquilibriumMuscle`` (a :class:`~formulations.muscles.base.MuscleModel`),
    its fields OpenSim's properties of the same names (module docstring).

    States ``("activation", "fiber_length_norm")`` (l_M / l_opt), or ``("activation",)`` with
    ``ignore_tendon_compliance``.
    """

    name: str
    max_isometric_force: float
    optimal_fiber_length: float
    tendon_slack_length: float
    pennation_angle_at_optimal: float = 0.0
    max_contraction_velocity: float = 10.0
    fiber_damping: float = 0.1
    activation_time_constant: float = 0.010
    deactivation_time_constant: float = 0.040
    minimum_activation: float = 0.01
    maximum_pennation_angle: float = math.acos(0.1)
    ignore_tendon_compliance: bool = False
    min_control: float = 0.0
    max_control: float = 1.0
    curves: MillardCurves = field(default_factory=MillardCurves)

    def __post_init__(self):
        check_finite_fields(self, positive=("max_isometric_force", "optimal_fiber_length", "tendon_slack_length",
                                            "max_contraction_velocity", "activation_time_constant",
                                            "deactivation_time_constant", "maximum_pennation_angle"),
                            nonnegative=("pennation_angle_at_optimal", "fiber_damping", "minimum_activation"))
        if not self.pennation_angle_at_optimal < self.maximum_pennation_angle <= math.pi / 2:
            raise ValueError(f"MillardMuscle({self.name!r}): need pennation_angle_at_optimal < "
                             f"maximum_pennation_angle <= pi/2, got {self.pennation_angle_at_optimal!r} and "
                             f"{self.maximum_pennation_angle!r}")
        if not self.minimum_activation < 1:
            raise ValueError(f"MillardMuscle({self.name!r}): minimum_activation must be below 1, "
                             f"got {self.minimum_activation!r}")
        if self.classic and self.minimum_activation < 0.01:
            raise ValueError(f"MillardMuscle({self.name!r}): without fiber damping (classic Hill model, compliant "
                             f"tendon) minimum_activation must be at least 0.01, got {self.minimum_activation!r}: the "
                             f"fibre velocity is undefined at zero activation (OpenSim refuses it too); give "
                             f"fiber_damping >= {MIN_DAMPING} or minimum_activation >= 0.01")

    # -- OpenSim's parameter updates -----------------------------------------------------
    @property
    def classic(self) -> bool:
        """OpenSim's "classic Hill" mode: a compliant tendon without damping (damping under
        :data:`MIN_DAMPING` counts as none)."""
        return not self.ignore_tendon_compliance and self.fiber_damping < MIN_DAMPING

    @property
    def beta(self) -> float:
        """The damping in use (OpenSim sets a coefficient under :data:`MIN_DAMPING` to 0)."""
        return self.fiber_damping if self.fiber_damping >= MIN_DAMPING else 0.0

    def _fv_params(self, for_inverse: bool = False) -> dict:
        p = dict(_defaults(B.force_velocity), **dict(self.curves.force_velocity))
        if self.classic:  # finite end slopes, invertible; the inverse with half the near slopes
            for side in ("concentric", "eccentric"):
                near = p[f"{side}_slope_near_vmax"]
                at = p[f"{side}_slope_at_vmax"]
                p[f"{side}_slope_at_vmax"] = 0.5 * near if for_inverse else max(at, 0.5 * near)
        else:  # damped: flat beyond vmax
            p["concentric_slope_at_vmax"] = min(p["concentric_slope_at_vmax"], 0.0)
            p["eccentric_slope_at_vmax"] = min(p["eccentric_slope_at_vmax"], 0.0)
        return p

    @cached_property
    def fl(self) -> B.BezierCurve:
        """The active force-length curve in use: its minimum raised to 0.1 in the classic mode,
        set to 0 in the damped one (OpenSim's parameter updates)."""
        p = dict(self.curves.active_force_length)
        low = p.get("minimum_value", 0.1)
        p["minimum_value"] = max(low, 0.1) if self.classic else 0.0
        return B.active_force_length(**p)

    @cached_property
    def fv(self) -> B.BezierCurve:
        """The force-velocity curve in use (end slopes as OpenSim updates them)."""
        return B.force_velocity(**self._fv_params())

    @cached_property
    def _fv_solve(self) -> B.BezierCurve:
        """The curve the velocity is solved on: ``fv`` (damped) or OpenSim's inverse curve's
        (classic; the same curve within the near-vmax points)."""
        return B.force_velocity(**self._fv_params(for_inverse=True)) if self.classic else self.fv

    @property
    def parameter_updates(self) -> tuple:
        """What OpenSim changes in this muscle's parameters when it builds it (its log's
        "Parameter update" lines), as sentences."""
        out = []
        low = dict(self.curves.active_force_length).get("minimum_value", 0.1)
        if self.classic and low < 0.1:
            out.append(f"active force-length minimum_value {low:g} -> 0.1 (classic Hill model)")
        if not self.classic and low > 0:
            out.append(f"active force-length minimum_value {low:g} -> 0 (damped model)")
        given = dict(_defaults(B.force_velocity), **dict(self.curves.force_velocity))
        used = self._fv_params()
        for k in ("concentric_slope_at_vmax", "eccentric_slope_at_vmax"):
            if used[k] != given[k]:
                out.append(f"force-velocity {k} {given[k]:g} -> {used[k]:g}")
        if 0 < self.fiber_damping < MIN_DAMPING:
            out.append(f"fiber_damping {self.fiber_damping:g} -> 0 (under {MIN_DAMPING:g})")
        return tuple(out)

    # -- geometry ---------------------------------------------------------------------
    @property
    def height(self) -> float:
        """h = l_opt sin(alpha_opt), m (the fixed width)."""
        return self.optimal_fiber_length * math.sin(self.pennation_angle_at_optimal)

    @property
    def pennated(self) -> bool:
        return P.is_pennated(self.pennation_angle_at_optimal)

    @property
    def min_fiber_length(self) -> float:
        """l_min, m (module docstring)."""
        return max(SIGNIFICANT_REAL, self.fl.ends[0][0] * self.optimal_fiber_length, self._pennation_min)

    @property
    def _pennation_min(self) -> float:
        """The pennation model's shortest fibre, Millard's 0.01 l_opt when unpennated."""
        if self.pennated:
            return P.pennation_min_fiber_length(self.optimal_fiber_length, self.pennation_angle_at_optimal,
                                                self.maximum_pennation_angle)
        return 0.01 * self.optimal_fiber_length

    def _cos_pennation(self, lM):
        """cos(phi) at fibre length ``lM`` (m, clamped at l_min by the caller)."""
        return P.cos_pennation(lM, self.height, self.maximum_pennation_angle, self.pennated)

    # -- the velocity solve -------------------------------------------------------------
    def solve_velocity(self, drive, target):
        """Normalised fibre velocity v with P f_V(v) + beta v = g (P = ``drive`` > 0,
        g = ``target``) and the residual |P f_V(v) + beta v - g| (module docstring)."""
        beta = self.beta
        (v0, f0, s0), (v1, f1, s1) = self._fv_solve.ends
        h = lambda v, f: drive * f + beta * v - target  # noqa: E731

        def on_segment(seg):
            lo, hi = 0 * drive, 1 + 0 * drive
            for _ in range(BISECTIONS):
                mid = 0.5 * (lo + hi)
                below = h(B._horner(seg.cx, mid), B._horner(seg.cy, mid)) < 0
                lo, hi = ca.if_else(below, mid, lo), ca.if_else(below, hi, mid)
            u = 0.5 * (lo + hi)
            for _ in range(NEWTON_STEPS):
                r = h(B._horner(seg.cx, u), B._horner(seg.cy, u))
                u = ca.fmin(ca.fmax(u - r / (drive * B._horner(seg.dcy, u) + beta * B._horner(seg.dcx, u)), 0.0), 1.0)
            return B._horner(seg.cx, u)

        # beyond the curve's ends, its lines: P (f0 + s0 (v - v0)) + beta v = g
        v = (target - drive * (f1 - s1 * v1)) / (drive * s1 + beta)   # above v1
        for seg in reversed(self._fv_solve.segments):  # the segment whose end is past the root
            v = ca.if_else(h(seg.hi, seg.y_hi) > 0, on_segment(seg), v)
        v = ca.if_else(h(v0, f0) > 0, (target - drive * (f0 - s0 * v0)) / (drive * s0 + beta), v)
        residual = ca.fabs(drive * self._fv_solve(v) + beta * v - target)
        return v, residual

    # -- the muscle's state -------------------------------------------------------------
    @property
    def state_names(self) -> tuple[str, ...]:
        return ("activation",) if self.ignore_tendon_compliance else ("activation", "fiber_length_norm")

    def _compliant(self, a, lM_norm, length):
        """(l_M m clamped, cos(phi), tendon force normalised, drive P, target g) of the compliant
        muscle at fibre length ``lM_norm``."""
        c = self.curves
        lM = ca.fmax(lM_norm * self.optimal_fiber_length, self.min_fiber_length)
        cos_phi = self._cos_pennation(lM)
        ft = c.ft((length - lM * cos_phi) / self.tendon_slack_length)
        ln = lM / self.optimal_fiber_length
        return lM, cos_phi, ft, self.clamped_activation(a) * self.fl(ln), ft / cos_phi - c.fpe(ln)

    def _clamped(self, lM, v):
        return ca.logic_or(ca.logic_and(lM <= self.min_fiber_length, v <= 0), lM < self.min_fiber_length)

    def _rigid(self, length, velocity):
        """(l_M m, cos(phi), v normalised) of a rigid tendon: the fibre from the path."""
        along = length - self.tendon_slack_length
        pen_min = self._pennation_min
        lM = ca.if_else(along >= pen_min * math.cos(self.maximum_pennation_angle),
                        ca.sqrt(self.height ** 2 + along ** 2), pen_min)
        lM = ca.fmax(lM, self.min_fiber_length)
        cos_phi = self._cos_pennation(lM)
        # OpenSim's fixed-width fibre velocity: dl_M/dt = dL/dt cos(phi); 0 where the tendon,
        # the path less the (clamped) fibre, is shorter than its slack length (buckled)
        buckled = length - lM * cos_phi < self.tendon_slack_length - SIGNIFICANT_REAL
        v = ca.if_else(buckled, 0.0, velocity * cos_phi)
        return lM, cos_phi, v / (self.optimal_fiber_length * self.max_contraction_velocity)

    def fiber_velocity_norm(self, states, length):
        """(v in l_opt v_max, residual of its solve, clamped flag) of the compliant muscle."""
        lM, _, _, P, g = self._compliant(states[0], states[1], length)
        v, residual = self.solve_velocity(P, g)
        clamped = self._clamped(lM, v)
        return ca.if_else(clamped, 0.0, v), ca.if_else(clamped, 0.0, residual), clamped

    def force(self, states, length, velocity):
        c = self.curves
        if self.ignore_tendon_compliance:
            lM, cos_phi, v = self._rigid(length, velocity)
            ln = lM / self.optimal_fiber_length
            f = self.clamped_activation(states[0]) * self.fl(ln) * self.fv(v) + c.fpe(ln) + self.beta * v
            # the fibre pulls only (OpenSim saturates the damping); a clamped fibre carries nothing
            f = ca.if_else(self._clamped(lM, v), 0.0, ca.fmax(f, 0.0))
            return self.max_isometric_force * f * cos_phi
        return self.max_isometric_force * self._compliant(states[0], states[1], length)[2]

    #: The normalised force residual above which the velocity solve counts as unconverged.
    residual_tolerance = 1e-9

    def state_derivative(self, states, excitation, length, velocity):
        return self.state_derivative_checked(states, excitation, length, velocity)[0]

    def state_derivative_checked(self, states, excitation, length, velocity):
        """(:meth:`state_derivative`, 1 where the velocity solve left a residual over
        :attr:`residual_tolerance`, else 0)."""
        adot = self.activation_derivative(excitation, states[0])
        if self.ignore_tendon_compliance:
            return [adot], 0
        v, residual, _ = self.fiber_velocity_norm(states, length)
        return [adot, v * self.max_contraction_velocity], residual > self.residual_tolerance

    def residual(self, states, state_derivatives, excitation, length, velocity):
        r_act = state_derivatives[0] - self.activation_derivative(excitation, states[0])
        if self.ignore_tendon_compliance:
            return [r_act]
        c = self.curves
        v = state_derivatives[1] / self.max_contraction_velocity
        lM, cos_phi, ft, P, _ = self._compliant(states[0], states[1], length)
        ln = lM / self.optimal_fiber_length
        balance = ft - cos_phi * (P * self.fv(v) + c.fpe(ln) + self.beta * v)
        # a clamped fibre (at l_min, shortening) does not move
        return [r_act, ca.if_else(self._clamped(lM, v), v, balance)]

    def explicit_guard_active(self, states, length):
        """Never: the velocity solve has no floor or clip (a clamped fibre is OpenSim's own)."""
        return 0.0

    @cached_property
    def _equilibrium_function(self):
        a, lM, L = ca.SX.sym("a"), ca.SX.sym("lM"), ca.SX.sym("L")
        lm, cos_phi, ft, P, _ = self._compliant(a, lM, L)
        ln = lm / self.optimal_fiber_length
        return ca.Function("equilibrium", [a, lM, L], [ft - cos_phi * (P + self.curves.fpe(ln))])
