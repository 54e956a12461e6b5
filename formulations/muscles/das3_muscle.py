"""DAS3's muscle: a Hill-type muscle with a projected contractile state and first-order
activation, as paper 000 ran it.

Specification: ``build/das3_mex_template.c`` of the DAS3 project (dasproject/DAS3,
Apache-2.0, commit d6f2ff0), functions ``MuscleDynamics`` and the activation part of
``mexFunction``; parameters as ``das3_readosim.m`` reads them from the OpenSim model.
The code is written anew; the equations and constants are the template's.

States (per muscle): ``s``, the contractile element's length projected on the tendon,
Lce cos(p), normalised to Lceopt; and ``activation`` a. With pennation (popt >= 0.01
rad) the constant-volume rule Lce sin(p) = sin(popt) gives Lce = sqrt(s^2 + sin^2 popt),
cos p = s / Lce; below it Lce = s. The force imbalance (normalised to Fmax) is

    g = F4(L - s Lceopt) - (a F1(Lce) F2(Lcedot) + F3(Lce)) cos p - 0.001 sdot = 0

with F1 = exp(-((Lce - 1) / 0.56)^2); F2 Hill's hyperbola (a/Fmax = 0.25, Vmax in
Lceopt/s) when shortening and Katz's eccentric branch (1.5 Fmax at most, continuous
slope through c3) when lengthening, Lcedot = sdot cos p; F3 = 10 N/m linear plus
kPEE (Lce - PEEslack)^2 beyond slack (kPEE = 1 / 0.56^2); F4 = 10 N/m linear plus
kSEE x^2 beyond slack (kSEE = 1 / (0.04 SEEslack)^2, x in m). The 0.001 sdot damping
keeps dg/dsdot away from zero, so sdot is defined at every state, a = 0 included.
Activation: adot = (u / Tact + (1 - u) / Tdeact) (u - a). Force = Fmax F4.

The explicit form's sdot solves g = 0 exactly: on each branch of F2, g = 0 is a quadratic
in Lcedot with one root on that branch (see :meth:`DAS3Muscle._fiber_velocity`), taken by
the cancellation-free formula — the value paper 000's Newton iteration converges to.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca

from ..support.validation import check_finite_fields

WIDTH = 0.56        # width of the CE force-length curve, Lceopt
GMAX = 1.5          # maximum eccentric force, Fmax
UMAX = 0.04         # SEE strain at Fmax
KREL = 1.0          # PEE force (Fmax) at an elongation of WIDTH Lceopt
HILL_A = 0.25       # Hill's a / Fmax
DAMPING = 0.001     # F5: Fmax per Lceopt/s of projected CE velocity
LINEAR_N_PER_M = 10.0  # the small linear stiffness of PEE and SEE at every length, N/m
PENNATION_MIN = 0.01   # rad: below it the muscle is treated as parallel-fibred


def _if(cond, a, b):
    if isinstance(cond, (bool, int, float)) and not isinstance(cond, ca.SX):
        return a if cond else b
    return ca.if_else(cond, a, b)


@dataclass(frozen=True)
class DAS3Muscle:
    """One DAS3 muscle element (see module docstring).

    Attributes
    ----------
    name : str
    fmax : float, N
    lceopt : float, m
    lslack : float, m (SEEslack)
    pennopt : float, rad
    vmax : float, Lceopt/s
    tact, tdeact : float, s
    peeslack : float, Lceopt
    """

    name: str
    fmax: float
    lceopt: float
    lslack: float
    pennopt: float
    vmax: float
    tact: float
    tdeact: float
    peeslack: float

    state_names = ("s", "activation")

    def __post_init__(self):
        check_finite_fields(self, positive=("fmax", "lceopt", "lslack", "vmax", "tact", "tdeact"),
                            nonnegative=("pennopt",))

    # derived constants (template: Initialize)
    @property
    def c3(self) -> float:
        return self.vmax * HILL_A * (GMAX - 1.0) / (HILL_A + 1.0)

    @property
    def ksee(self) -> float:
        return 1.0 / (UMAX * UMAX * self.lslack * self.lslack)

    @property
    def kpee(self) -> float:
        return KREL / (WIDTH * WIDTH)

    # pieces
    def _geometry(self, s):
        if self.pennopt < PENNATION_MIN:
            return s, 1.0
        b = math.sin(self.pennopt)
        lce = ca.sqrt(s * s + b * b) if not isinstance(s, float) else math.sqrt(s * s + b * b)
        return lce, s / lce

    def _f1(self, lce):
        x = (lce - 1.0) / WIDTH
        return ca.exp(-x * x)

    def _f2(self, v):
        conc = (self.vmax + v) / (self.vmax - v / HILL_A)
        ecc = (GMAX * v + self.c3) / (v + self.c3)
        return _if(v < 0, conc, ecc)

    def _f3(self, lce):
        k1 = LINEAR_N_PER_M / self.fmax * self.lceopt
        x = lce - self.peeslack
        return k1 * x + _if(x > 0, self.kpee * x * x, 0.0)

    def _f4(self, s, length):
        k1 = LINEAR_N_PER_M / self.fmax
        x = length - s * self.lceopt - self.lslack
        return k1 * x + _if(x > 0, self.ksee * x * x, 0.0)

    def imbalance(self, a, s, sdot, length):
        """g(a, s, sdot, L), dimensionless (Fmax): zero on consistent states."""
        lce, cosp = self._geometry(s)
        return (self._f4(s, length) - (a * self._f1(lce) * self._f2(sdot * cosp) + self._f3(lce)) * cosp
                - DAMPING * sdot)

    def _fiber_velocity(self, a, s, length):
        """sdot with g(a, s, sdot, L) = 0. With c = cos p, v = Lcedot = c sdot, g = 0 reads
        k F2(v) + e v = R for k = a F1 c, e = 0.001 / c and R = F4 - F3 c. Where c > 0 (every
        physical state) the left side increases with v; where c < 0 (a pennated fibre driven
        past perpendicular to its tendon, s < 0: outside the model's physics but on its
        equations) it decreases, and multiplying by sign(c) gives the same form with k, e
        >= 0. So v < 0 exactly when R' < k' (primes: times sign(c)), and on each branch
        multiplying out F2's denominator (positive there) gives a quadratic
        alpha v^2 + beta v + gamma = 0 whose product of roots gamma / alpha <= 0: the root of
        the branch's sign, taken by the cancellation-free formula."""
        lce, cosp = self._geometry(s)
        sign = ca.sign(cosp) if not isinstance(cosp, float) else 1.0
        k = a * self._f1(lce) * cosp * sign
        e = DAMPING / (cosp * sign)
        R = (self._f4(s, length) - self._f3(lce) * cosp) * sign
        V, A, c = self.vmax, HILL_A, self.c3
        # shortening: (e/A) v^2 - (k + e V + R/A) v + (R - k) V = 0, the negative root
        al, be, ga = e / A, -(k + e * V + R / A), (R - k) * V
        D = ca.sqrt(be * be - 4 * al * ga)
        v_conc = _if(be >= 0, (-be - D) / (2 * al), 2 * ga / (D - be))
        # lengthening: e v^2 + (k GMAX + e c - R) v + c (k - R) = 0, the non-negative root
        al, be, ga = e, k * GMAX + e * c - R, c * (k - R)
        D = ca.sqrt(be * be - 4 * al * ga)
        v_ecc = _if(be <= 0, (-be + D) / (2 * al), -2 * ga / (be + D))
        return _if(R < k, v_conc, v_ecc) / cosp

    # MuscleModel contract
    def state_derivative(self, states, excitation, length, velocity):
        s, a = states
        rate = excitation / self.tact + (1 - excitation) / self.tdeact
        return [self._fiber_velocity(a, s, length), rate * (excitation - a)]

    def residual(self, states, state_derivatives, excitation, length, velocity):
        s, a = states
        sdot, adot = state_derivatives
        rate = excitation / self.tact + (1 - excitation) / self.tdeact
        return [self.imbalance(a, s, sdot, length), adot - rate * (excitation - a)]

    def force(self, states, length, velocity):
        return self.fmax * self._f4(states[0], length)

    def equilibrium_states(self, activation: float, length: float) -> list[float]:
        """[s, a] with g(a, s, 0, L) = 0 (bracketed root in s)."""
        from scipy.optimize import brentq

        def g(s):
            return float(self.imbalance(activation, s, 0.0, length))

        hi = max((length - self.lslack) / self.lceopt + 1.0, 2.0)
        lo = 1e-3
        if g(lo) * g(hi) > 0:  # no sign change: the path is outside every plausible length
            raise ValueError(f"DAS3Muscle({self.name!r}): no fibre length balances the tendon at "
                             f"path length {length:.4f} m and activation {activation:g}")
        return [brentq(g, lo, hi, xtol=1e-14, rtol=1e-14), float(activation)]
