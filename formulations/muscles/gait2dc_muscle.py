"""The muscle of paper 000's gait model: a Hill-type muscle with a compliant tendon, its CE
length as a state, and first-order activation (gait2dc).

Specification: ``MuscleDynamics`` and the activation rows of ``gait2dc.c`` in
BioMAC-Sim-Toolbox (mad-lab-fau, commit 9bc6ced, Apache-2.0), the implicit descendant of
van den Bogert et al. (2011)'s model; the parameters are its sheet's
(``formulations/problems/data/gait2d_parameters.json``). The code is written anew; the
equations and constants are the file's.

States (per muscle): ``Lce``, the contractile element's length normalised to Lceopt, and
``activation`` a. The force imbalance (normalised to Fmax) is

    g = Fsee(L - Lce Lceopt) - a F1(Lce) F2(Lcedot) - 0.001 Lcedot - Fpee(Lce) = 0

with F1 = exp(-((Lce - 1) / Width)^2); F2 Hill's hyperbola (Arel, Vmax in Lceopt/s) when
shortening and the eccentric branch up to Gmax, continuous in slope through
c3 = Vmax Arel (Gmax - 1) / (Arel + 1), when lengthening; Fpee = 0.01 Lceopt (Lce - PEEslack)
plus kPEE (Lce - PEEslack)^2 beyond slack; Fsee = 0.01 x plus kSEE x^2 beyond slack, x the
tendon's elongation in m and kSEE = 1 / (umax SEEslack)^2 (the linear terms are 0.01 Fmax per
m of elongation). Activation: adot = (u - a)(c1 u + c2) with c2 = 1 / Tdeact and
c1 = 1 / Tact - c2. Force = Fmax Fsee.

The explicit form's Lcedot solves g = 0 exactly: on each branch of F2, g = 0 multiplied by
F2's (positive) denominator is a quadratic in Lcedot with one root on that branch, taken by
the cancellation-free formula (:func:`fiber_velocity`). The 0.001 damping keeps the
derivative of g in Lcedot away from zero, so Lcedot is defined at every state, a = 0
included.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from ..support.validation import check_finite_fields

DAMPING = 0.001    # Fmax per Lceopt/s of CE velocity (gait2dc.c: Fdamp)
LINEAR = 0.01      # Fmax per m of PEE and SEE elongation (gait2dc.c: the low-stiffness terms)


def _if(cond, a, b):
    if isinstance(cond, bool):
        return a if cond else b
    return ca.if_else(cond, a, b)


def fiber_velocity(k, e, R, vmax, arel, gmax, c3):
    """v with k F2(v) + e v = R (k >= 0, e > 0): v < 0 exactly when R < k. Shortening:
    (e/A) v^2 - (k + e V + R/A) v + (R - k) V = 0, its negative root; lengthening:
    e v^2 + (k G + e c3 - R) v + c3 (k - R) = 0, its non-negative root. Each quadratic's
    product of roots is <= 0 on its branch, so the root is taken without cancellation."""
    al, be, ga = e / arel, -(k + e * vmax + R / arel), (R - k) * vmax
    D = ca.sqrt(be * be - 4 * al * ga)
    v_conc = _if(be >= 0, (-be - D) / (2 * al), 2 * ga / (D - be))
    al, be, ga = e, k * gmax + e * c3 - R, c3 * (k - R)
    D = ca.sqrt(be * be - 4 * al * ga)
    v_ecc = _if(be <= 0, (-be + D) / (2 * al), -2 * ga / (be + D))
    return _if(R < k, v_conc, v_ecc)


@dataclass(frozen=True)
class Gait2dcMuscle:
    """One gait2dc muscle (see module docstring); the fields are the sheet's columns.

    Attributes
    ----------
    name : str
    fmax : float, N
    lceopt : float, m
    width : float, Lceopt (half width of the force-length curve)
    peeslack : float, Lceopt
    seeslack : float, m
    kpee : float, Fmax / Lceopt^2
    umax : float (SEE strain at Fmax)
    vmax : float, Lceopt/s
    tact, tdeact : float, s
    gmax : float, Fmax (maximal eccentric force)
    arel : float, Fmax (Hill's a)
    """

    name: str
    fmax: float
    lceopt: float
    width: float
    peeslack: float
    seeslack: float
    kpee: float
    umax: float
    vmax: float
    tact: float
    tdeact: float
    gmax: float
    arel: float

    state_names = ("Lce", "activation")

    def __post_init__(self):
        check_finite_fields(self, positive=("lceopt", "width", "seeslack", "umax", "vmax", "tact",
                                            "tdeact", "gmax", "arel"),
                            nonnegative=("fmax", "peeslack", "kpee"))
        if self.tdeact < self.tact:
            raise ValueError(f"Gait2dcMuscle({self.name!r}): tdeact {self.tdeact} s is below tact "
                             f"{self.tact} s; gait2dc's activation needs deactivation >= activation")

    # derived constants (gait2dc.c: ExtractParameters)
    @property
    def c1(self) -> float:
        return 1.0 / self.tact - 1.0 / self.tdeact

    @property
    def c2(self) -> float:
        return 1.0 / self.tdeact

    @property
    def c3(self) -> float:
        return self.vmax * self.arel * (self.gmax - 1.0) / (self.arel + 1.0)

    @property
    def ksee(self) -> float:
        return 1.0 / (self.umax * self.umax * self.seeslack * self.seeslack)

    # pieces, normalised to Fmax
    def f1(self, lce):
        x = (lce - 1.0) / self.width
        return ca.exp(-x * x)

    def f2(self, v):
        conc = (self.vmax + v) / (self.vmax - v / self.arel)
        ecc = (self.gmax * v + self.c3) / (v + self.c3)
        return _if(v < 0, conc, ecc)

    def fpee(self, lce):
        x = lce - self.peeslack
        return LINEAR * self.lceopt * x + _if(x > 0, self.kpee * x * x, 0.0)

    def fsee(self, lce, length):
        x = length - lce * self.lceopt - self.seeslack
        return LINEAR * x + _if(x > 0, self.ksee * x * x, 0.0)

    def imbalance(self, a, lce, lcedot, length):
        """g(a, Lce, Lcedot, L), Fmax: zero on consistent states."""
        return (self.fsee(lce, length) - a * self.f1(lce) * self.f2(lcedot) - DAMPING * lcedot
                - self.fpee(lce))

    def _rate(self, u):
        return self.c1 * u + self.c2

    # MuscleModel contract
    def state_derivative(self, states, excitation, length, velocity):
        lce, a = states
        k = a * self.f1(lce)
        R = self.fsee(lce, length) - self.fpee(lce)
        v = fiber_velocity(k, DAMPING, R, self.vmax, self.arel, self.gmax, self.c3)
        return [v, (excitation - a) * self._rate(excitation)]

    def residual(self, states, state_derivatives, excitation, length, velocity):
        lce, a = states
        lcedot, adot = state_derivatives
        return [self.imbalance(a, lce, lcedot, length), adot - (excitation - a) * self._rate(excitation)]

    def force(self, states, length, velocity):
        return self.fmax * self.fsee(states[0], length)

    def equilibrium_states(self, activation: float, length: float) -> list[float]:
        """[Lce, a] with g(a, Lce, 0, L) = 0 (bracketed root in Lce)."""
        from scipy.optimize import brentq

        def g(lce):
            return float(self.imbalance(activation, lce, 0.0, length))

        lo, hi = 1e-3, max((length - self.seeslack) / self.lceopt + 2.0, 3.0)
        if g(lo) * g(hi) > 0:
            raise ValueError(f"Gait2dcMuscle({self.name!r}): no CE length balances the tendon at "
                             f"path length {length:.4f} m and activation {activation:g}")
        return [brentq(g, lo, hi, xtol=1e-14, rtol=1e-14), float(activation)]
