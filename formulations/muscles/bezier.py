"""Smooth segmented curves of quintic Bézier corners: the curves of OpenSim's Millard 2012
muscle, as OpenSim builds them.

Millard, Uchida, Seth & Delp (2013), *Flexing computational muscle: modeling and simulation
of musculotendon dynamics*, J. Biomech. Eng. 135(2):021005, build every curve of the
``Millard2012EquilibriumMuscle`` from C2-continuous "corners". A corner joins the point
(x0, y0) with slope dydx0 to (x1, y1) with slope dydx1 by one quintic Bézier curve
in the plane, of the control points

    (x0, y0), P0, P0, P1, P1, (x1, y1),   P0 = p0 + c (pC - p0),   P1 = p1 + c (pC - p1),

pC the intersection of the two tangent lines (the midpoint of x0 and x1 when they are
parallel) and c = 0.1 + 0.8 curviness. A curve is a chain of corners between (x0, y0)
and (x1, y1), continued linearly outside with its end slopes. The construction of each curve
from its parameters (:func:`active_force_length`, :func:`force_velocity`,
:func:`fiber_force_length`, :func:`tendon_force_length`) follows OpenSim 4.6's
``SmoothSegmentedFunctionFactory`` (opensim-core, OpenSim/Common; the published figures and
formulas carried over, the code written here); tests/test_millard2012.py checks every curve
against OpenSim's own ``calcValue`` at random points.

A Bézier curve is parametric, (x(u), y(u)) for u in [0, 1], so y at a given x needs the u
with x(u) = x. :class:`BezierCurve` finds it the way a derivative-carrying expression can: a
polynomial fit of u(x) per segment (made once, when the curve is built) as the start, then
:data:`NEWTON_STEPS` Newton steps on x(u) - x = 0. The steps converge to rounding (a residual
under 1e-15, tested) and carry the exact derivative dy/dx = y'(u) / x'(u) through automatic
differentiation. One definition serves floats, NumPy arrays and CasADi expressions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

#: Newton steps on x(u) = x after the polynomial start (3 reach rounding, measured on every
#: curve of the defaults: residual under 1e-15; one more for margin).
NEWTON_STEPS = 4
#: Degree of each segment's polynomial start u(x).
START_DEGREE = 9
#: Bernstein basis of degree 5 in the power basis: row i holds the coefficients of
#: C(5, i) u^i (1 - u)^(5 - i) for u^0 .. u^5.
_BERNSTEIN = np.array([[math.comb(5, i) * math.comb(5 - i, k - i) * (-1) ** (k - i) if k >= i else 0.0
                        for k in range(6)] for i in range(6)], dtype=float)


def scale_curviness(curviness: float) -> float:
    """OpenSim's map from a curve's curviness (0..1) to the corner's control-point share c."""
    return 0.1 + 0.8 * curviness


def corner(x0, y0, dydx0, x1, y1, dydx1, c) -> tuple[np.ndarray, np.ndarray]:
    """The six x and six y control points of one corner (module docstring); ValueError when the
    tangents make an S rather than a C (OpenSim refuses those too)."""
    if abs(dydx0 - dydx1) > math.sqrt(np.finfo(float).eps):
        xc = (y1 - y0 - x1 * dydx1 + x0 * dydx0) / (dydx0 - dydx1)
    else:
        xc = 0.5 * (x0 + x1)
    yc = (xc - x1) * dydx1 + y1
    a = (xc - x0) ** 2 + (yc - y0) ** 2
    b = (xc - x1) ** 2 + (yc - y1) ** 2
    d = (x1 - x0) ** 2 + (y1 - y0) ** 2
    if not (d > a and d > b):
        raise ValueError(f"corner from ({x0:g}, {y0:g}) slope {dydx0:g} to ({x1:g}, {y1:g}) slope {dydx1:g}: "
                         f"the tangents do not meet between the points (an S, not a C shape)")
    p0 = (x0 + c * (xc - x0), y0 + c * (yc - y0))
    p1 = (x1 + c * (xc - x1), y1 + c * (yc - y1))
    return (np.array([x0, p0[0], p0[0], p1[0], p1[0], x1]), np.array([y0, p0[1], p0[1], p1[1], p1[1], y1]))


@dataclass(frozen=True, eq=False)
class Segment:
    """One Bézier segment in the power basis: x(u) = sum cx[k] u^k, y(u) likewise, their
    derivatives ``dcx``, ``dcy``; its x range ``lo``..``hi`` and y at its end ``y_hi``; ``start``,
    the Chebyshev coefficients of u(x) over the range (the Newton steps' start)."""

    cx: np.ndarray
    cy: np.ndarray
    dcx: np.ndarray
    dcy: np.ndarray
    lo: float
    hi: float
    y_hi: float
    start: np.ndarray


def _horner(coefficients, u):
    out = coefficients[-1]
    for a in coefficients[-2::-1]:
        out = out * u + a
    return out


@dataclass(frozen=True)
class BezierCurve:
    """A chain of quintic Bézier segments (module docstring), linear outside [x0, x1].

    ``xs``, ``ys``: (n_segments, 6) control points; ``ends``: ((x0, y0, dydx0), (x1, y1, dydx1)),
    the curve's ends and the slopes of its linear continuations. ``name`` names it in messages.
    """

    name: str
    xs: tuple
    ys: tuple
    ends: tuple

    @classmethod
    def of_corners(cls, name: str, corners, ends) -> BezierCurve:
        xs = tuple(tuple(float(v) for v in c[0]) for c in corners)
        ys = tuple(tuple(float(v) for v in c[1]) for c in corners)
        return cls(name, xs, ys, tuple(tuple(float(v) for v in e) for e in ends))

    @cached_property
    def segments(self) -> tuple:
        """Per segment a :class:`Segment`: x(u), y(u) and their derivatives in the power basis,
        its x range and the start of its u(x) solve."""
        out = []
        for X, Y in zip(self.xs, self.ys):
            cx, cy = np.asarray(X) @ _BERNSTEIN, np.asarray(Y) @ _BERNSTEIN
            u = 0.5 - 0.5 * np.cos(np.linspace(0.0, math.pi, 200))
            x = _horner(cx, u)
            if np.any(np.diff(x) <= 0):
                raise ValueError(f"curve {self.name!r}: a segment's x(u) is not increasing; its control points "
                                 f"are not a function of x")
            lo, hi = float(X[0]), float(X[5])
            start = np.polynomial.chebyshev.chebfit(2 * (x - lo) / (hi - lo) - 1, u, START_DEGREE)
            poly = np.polynomial.polynomial
            out.append(Segment(cx, cy, poly.polyder(cx), poly.polyder(cy), lo, hi, float(Y[5]), start))
        return tuple(out)

    @staticmethod
    def _u(seg, x):
        """The u of segment ``seg`` with x(u) = x: the polynomial start, then the Newton steps."""
        t = 2 * (x - seg.lo) / (seg.hi - seg.lo) - 1
        # the Chebyshev series by its recurrence (floats, arrays and CasADi alike)
        b1 = b2 = 0 * x
        for a in seg.start[:0:-1]:
            b1, b2 = 2 * t * b1 - b2 + a, b1
        u = t * b1 - b2 + seg.start[0]
        for _ in range(NEWTON_STEPS):
            u = u - (_horner(seg.cx, u) - x) / _horner(seg.dcx, u)
        return u

    def _on_segment(self, seg, x):
        return _horner(seg.cy, self._u(seg, x))

    def __call__(self, x):
        """y(x) for a float, a NumPy array or a CasADi expression."""
        (x0, y0, s0), (x1, y1, s1) = self.ends
        if isinstance(x, (ca.SX, ca.MX, ca.DM)):
            out = y1 + s1 * (x - x1)
            for seg in reversed(self.segments):  # the segment whose x range holds x; below x0 the line
                out = ca.if_else(x < seg.hi, self._on_segment(seg, x), out)
            return ca.if_else(x < x0, y0 + s0 * (x - x0), out)
        xa = np.asarray(x, float)
        out = np.where(xa < x0, y0 + s0 * (xa - x0), y1 + s1 * (xa - x1))
        for seg in self.segments:
            inside = (xa >= seg.lo) & (xa <= seg.hi) & (xa >= x0) & (xa <= x1)
            if np.any(inside):
                out = np.where(inside, self._on_segment(seg, np.clip(xa, seg.lo, seg.hi)), out)
        return float(out) if np.ndim(x) == 0 else out

    def derivative(self, x):
        """dy/dx (floats and arrays: y'(u) / x'(u) at the solved u; CasADi: differentiate the call)."""
        if isinstance(x, (ca.SX, ca.MX)):
            return ca.jacobian(self(x), x)
        xa = np.atleast_1d(np.asarray(x, float))
        s = ca.SX.sym("x")
        f = ca.Function("d", [s], [ca.jacobian(self(s), s)])
        out = np.array([float(f(v)) for v in xa])
        return float(out[0]) if np.ndim(x) == 0 else out

    def newton_residual(self, x) -> float:
        """The largest |x(u) - x| left after the Newton steps at the points ``x`` (on the
        segments): the check that the solve reached rounding."""
        worst = 0.0
        for seg in self.segments:
            xa = np.asarray(x, float)
            xa = xa[(xa >= seg.lo) & (xa <= seg.hi)]
            if xa.size:
                worst = max(worst, float(np.max(np.abs(_horner(seg.cx, self._u(seg, xa)) - xa))))
        return worst


# --- the Millard 2012 muscle's curves, built from their OpenSim properties -----------------

def active_force_length(min_norm_active_fiber_length=0.47 - 0.0259, transition_norm_fiber_length=0.73,
                        max_norm_active_fiber_length=1.8123, shallow_ascending_slope=0.8616,
                        minimum_value=0.1) -> BezierCurve:
    """OpenSim's ``ActiveForceLengthCurve`` (its property names and defaults): five corners
    through the ascending limb, the shallow plateau, the optimum (1, 1) and the descending limb,
    ``minimum_value`` beyond both ends (curviness 1; the shoulder half-width 0.05 x2, x2 = 1)."""
    x0, x1, x2, x3 = (min_norm_active_fiber_length, transition_norm_fiber_length, 1.0,
                      max_norm_active_fiber_length)
    ylow, slope, c = minimum_value, shallow_ascending_slope, scale_curviness(1.0)
    if not (0 <= x0 < x1 < x2 < x3):
        raise ValueError(f"active force-length curve: need 0 <= min_norm_active_fiber_length < "
                         f"transition_norm_fiber_length < 1 < max_norm_active_fiber_length, got {x0}, {x1}, {x3}")
    dx = 0.05 * x2
    xs = x2 - dx
    y1 = 1 - slope * (xs - x1)
    d01 = 1.25 * y1 / (x1 - x0)
    x01, y01 = x0 + 0.5 * (x1 - x0), 0.5 * y1
    x1s, y1s = x1 + 0.5 * (xs - x1), y1 + 0.5 * (1 - y1)
    x23, y23 = (x2 + dx) + 0.5 * (x3 - (x2 + dx)), 0.5
    d23 = -1.0 / ((x3 - dx) - (x2 + dx))
    corners = [corner(x0, ylow, 0.0, x01, y01, d01, c), corner(x01, y01, d01, x1s, y1s, slope, c),
               corner(x1s, y1s, slope, x2, 1.0, 0.0, c), corner(x2, 1.0, 0.0, x23, y23, d23, c),
               corner(x23, y23, d23, x3, ylow, 0.0, c)]
    return BezierCurve.of_corners("active_force_length", corners, ((x0, ylow, 0.0), (x3, ylow, 0.0)))


def force_velocity(concentric_slope_at_vmax=0.0, concentric_slope_near_vmax=0.25, isometric_slope=5.0,
                   eccentric_slope_at_vmax=0.0, eccentric_slope_near_vmax=0.15,
                   max_eccentric_velocity_force_multiplier=1.4, concentric_curviness=0.6,
                   eccentric_curviness=0.9) -> BezierCurve:
    """OpenSim's ``ForceVelocityCurve``: four corners through (-1, 0), (-0.9, .), (0, 1),
    (0.9, .) and (1, fmax_ecc) of the normalised fibre velocity (negative shortening)."""
    cc, ce = scale_curviness(concentric_curviness), scale_curviness(eccentric_curviness)
    fe = max_eccentric_velocity_force_multiplier
    y_nc = 0.5 * concentric_slope_near_vmax * 0.1 + 0.5 * concentric_slope_at_vmax * 0.1
    y_ne = fe + 0.5 * eccentric_slope_near_vmax * -0.1 + 0.5 * eccentric_slope_at_vmax * -0.1
    corners = [corner(-1.0, 0.0, concentric_slope_at_vmax, -0.9, y_nc, concentric_slope_near_vmax, cc),
               corner(-0.9, y_nc, concentric_slope_near_vmax, 0.0, 1.0, isometric_slope, cc),
               corner(0.0, 1.0, isometric_slope, 0.9, y_ne, eccentric_slope_near_vmax, ce),
               corner(0.9, y_ne, eccentric_slope_near_vmax, 1.0, fe, eccentric_slope_at_vmax, ce)]
    return BezierCurve.of_corners("force_velocity", corners,
                                  ((-1.0, 0.0, concentric_slope_at_vmax), (1.0, fe, eccentric_slope_at_vmax)))


def _optional(curve: str, given: dict, derived: dict) -> dict:
    """OpenSim's rule for a curve's optional properties: all given, or all left out (then
    ``derived``); some of them is refused, as OpenSim refuses it."""
    missing = [k for k, v in given.items() if v is None]
    if missing and len(missing) < len(given):
        raise ValueError(f"{curve}: the optional parameters {sorted(given)} must all be given or all left out "
                         f"(OpenSim's rule), got only {sorted(set(given) - set(missing))}")
    return derived if missing else given


def fiber_force_length(strain_at_zero_force=0.0, strain_at_one_norm_force=0.7, stiffness_at_low_force=None,
                       stiffness_at_one_norm_force=None, curviness=None) -> BezierCurve:
    """OpenSim's ``FiberForceLengthCurve`` (the passive fibre): two corners from zero force at
    1 + e0 through a low-force knee to (1 + e_iso, 1). The optional parameters left out take
    OpenSim's values: stiffness 2 / (e_iso - e0) at one force, 0.2 at low force, curviness 0.75."""
    e0, e1 = strain_at_zero_force, strain_at_one_norm_force
    if not e1 > e0:
        raise ValueError(f"fiber force-length curve: strain_at_one_norm_force ({e1}) must exceed "
                         f"strain_at_zero_force ({e0})")
    p = _optional("fiber force-length curve", {"stiffness_at_low_force": stiffness_at_low_force,
                                                "stiffness_at_one_norm_force": stiffness_at_one_norm_force,
                                                "curviness": curviness},
                  {"stiffness_at_low_force": 0.2, "stiffness_at_one_norm_force": 2.0 / (e1 - e0), "curviness": 0.75})
    stiffness_at_low_force, stiffness_at_one_norm_force = p["stiffness_at_low_force"], p["stiffness_at_one_norm_force"]
    c = scale_curviness(p["curviness"])
    x_zero, x_iso = 1 + strain_at_zero_force, 1 + strain_at_one_norm_force
    k_low, k_iso = stiffness_at_low_force, stiffness_at_one_norm_force
    dx = min(0.1 / k_iso, 0.1 * (x_iso - x_zero))
    x_low = x_zero + dx
    x_foot = x_zero + 0.5 * (x_low - x_zero)
    y_low = k_low * (x_low - x_foot)
    corners = [corner(x_zero, 0.0, 0.0, x_low, y_low, k_low, c), corner(x_low, y_low, k_low, x_iso, 1.0, k_iso, c)]
    return BezierCurve.of_corners("fiber_force_length", corners, ((x_zero, 0.0, 0.0), (x_iso, 1.0, k_iso)))


def tendon_force_length(strain_at_one_norm_force=0.049, stiffness_at_one_norm_force=None,
                        norm_force_at_toe_end=None, curviness=None) -> BezierCurve:
    """OpenSim's ``TendonForceLengthCurve``: two corners from zero force at the slack length
    through the toe to where it turns linear, (x_toe, f_toe). The optional parameters left out
    take OpenSim's values: stiffness 1.375 / e_iso, toe force 2/3, curviness 0.5."""
    e_iso = strain_at_one_norm_force
    if not e_iso > 0:
        raise ValueError(f"tendon force-length curve: strain_at_one_norm_force must be > 0, got {e_iso}")
    p = _optional("tendon force-length curve", {"stiffness_at_one_norm_force": stiffness_at_one_norm_force,
                                                 "norm_force_at_toe_end": norm_force_at_toe_end,
                                                 "curviness": curviness},
                  {"stiffness_at_one_norm_force": 1.375 / e_iso, "norm_force_at_toe_end": 2.0 / 3.0, "curviness": 0.5})
    c = scale_curviness(p["curviness"])
    k_iso, f_toe = p["stiffness_at_one_norm_force"], p["norm_force_at_toe_end"]
    x_iso = 1.0 + e_iso
    x_toe = (f_toe - 1) / k_iso + x_iso
    x_foot = 1.0 + (x_toe - 1.0) / 10.0
    y_mid = 0.5 * f_toe
    x_mid = (y_mid - 1) / k_iso + x_iso
    d_mid = y_mid / (x_mid - x_foot)
    x_ctrl = x_foot + 0.5 * (x_mid - x_foot)
    y_ctrl = d_mid * (x_ctrl - x_foot)
    corners = [corner(1.0, 0.0, 0.0, x_ctrl, y_ctrl, d_mid, c), corner(x_ctrl, y_ctrl, d_mid, x_toe, f_toe, k_iso, c)]
    return BezierCurve.of_corners("tendon_force_length", corners, ((1.0, 0.0, 0.0), (x_toe, f_toe, k_iso)))
