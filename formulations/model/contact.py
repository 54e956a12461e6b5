"""Ground contact with its own states: gait2dc's deformable point contact, in implicit form.

Specification: ``contact.al`` and the contact rows of ``gait2dc.c`` in BioMAC-Sim-Toolbox
(mad-lab-fau, commit 9bc6ced, Apache-2.0; van den Bogert's gait2dc, the descendant of paper
000's gait model). Written anew; the equations and constants are the file's.

Each contact point has four states, appended after the muscles' (:class:`~formulations.model.problem.Problem`):
``x``, ``y``, the world position (m) of the point where the ground touches the foot, and
``Fx``, ``Fy``, the force (body weights) the ground applies there. The point is tied to its
rest position ``p0`` on the foot (foot frame, m) by a spring and a damper,

    R^T F = K (R^T (pg - p) - p0) + B (R^T (pgdot - pdot) + Rdot^T (pg - p))

(R, p: the foot's rotation and origin, the ankle; K the point's 2x2 stiffness, B its
damping, both per body weight), and meets the ground through two smoothed complementarity
conditions:

- normal (Fischer-Burmeister): Fy + 200 y - sqrt(Fy^2 + (200 y)^2 + lambda_y) = 0, that is
  Fy >= 0, y >= 0 and Fy y = 0 as lambda_y -> 0 (200 puts y in m on the scale of Fy in BW);
- friction: sqrt(d1^2 + lambda_x) - sqrt(d2^2 + lambda_x) - 2 Fx = 0 with
  d1,2 = c Fy (10 xdot -/+ 1) - Fx: Coulomb's law, sticking (xdot = 0, |Fx| <= c Fy) or
  sliding against the motion (Fx = -c Fy sign(xdot)), as lambda_x -> 0.

The residual is four equations per point, two of them algebraic (no state derivative):
the form is a DAE of index 1. The force acts on the foot at pg (a material point of the foot
coinciding with the contact point), so its generalised force is BW J(pg)^T F.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca

from ..support.validation import check_finite_fields

NORMAL_SCALE = 200.0    # m -> BW in the normal condition (contact.al: scale2)
FRICTION_SCALE = 10.0   # s/m: the sliding speed at which friction saturates is 0.1 m/s (scale1)
STATE_NAMES = ("x", "y", "Fx", "Fy")


@dataclass(frozen=True)
class ContactPoint:
    """One contact point (gait2dc's parameter sheet, section 3).

    Attributes
    ----------
    name : str
    body : int
        Index of the foot in the skeleton's bodies.
    x, y : float, m
        Rest position in the foot frame.
    k1, k2 : float, N/m
        Principal stiffnesses; ``angle`` (rad) turns the first from the foot's x axis.
    damping : float, N s/m
    friction : float
        Coulomb friction coefficient.
    lambda_x, lambda_y : float
        Smoothing of the friction and normal conditions (gait2dc's defaults, 1e-6).
    """

    name: str
    body: int
    x: float
    y: float
    k1: float
    k2: float
    angle: float
    damping: float
    friction: float
    lambda_x: float = 1e-6
    lambda_y: float = 1e-6

    def __post_init__(self):
        check_finite_fields(self, positive=("k1", "k2", "damping", "lambda_x", "lambda_y"),
                            nonnegative=("friction",))

    def stiffness(self, bodyweight: float):
        """K = R(a)^T diag(k1, k2) R(a) per body weight (gait2dc.c: kxx, kxy, kyy), BW/m."""
        s, c = math.sin(self.angle), math.cos(self.angle)
        k1, k2 = self.k1 / bodyweight, self.k2 / bodyweight
        return k1 * c * c + k2 * s * s, s * c * (k1 - k2), k2 * c * c + k1 * s * s


@dataclass(frozen=True)
class GroundContact:
    """Contact points on the feet of a planar skeleton (x forward, y up; see module docstring).

    Attributes
    ----------
    points : tuple of ContactPoint
    bodyweight : float, N
        The unit of the force states.
    """

    points: tuple
    bodyweight: float

    def __post_init__(self):
        if not self.points:
            raise ValueError("GroundContact: needs at least one contact point")
        if not (math.isfinite(self.bodyweight) and self.bodyweight > 0):
            raise ValueError(f"GroundContact: bodyweight must be a positive number of N, got {self.bodyweight!r}")

    @property
    def n_states(self) -> int:
        return len(STATE_NAMES) * len(self.points)

    @property
    def state_names(self) -> tuple:
        return tuple(f"{p.name}.{s}" for p in self.points for s in STATE_NAMES)

    def _frames(self, skeleton, q, qd):
        """Per point: the foot's origin p, rotation R (2x2, columns the foot axes) and their
        rates, from the skeleton's poses."""
        Rs, ps = skeleton.poses(q)
        out = []
        for pt in self.points:
            R = Rs[pt.body][:2, :2]
            p = ps[pt.body][:2]
            Rdot = ca.reshape(ca.jtimes(ca.vec(R), q, qd), 2, 2)
            out.append((p, R, ca.jtimes(p, q, qd), Rdot))
        return out

    def residual(self, skeleton, q, qd, xc, xcdot):
        """The 4 equations of every point (module docstring), in the state order."""
        out = []
        for i, (pt, (p, R, pdot, Rdot)) in enumerate(zip(self.points, self._frames(skeleton, q, qd))):
            pg, Fg = xc[4 * i:4 * i + 2], xc[4 * i + 2:4 * i + 4]
            vg = xcdot[4 * i:4 * i + 2]
            Fx, Fy = Fg[0], Fg[1]
            d1 = pt.friction * Fy * (FRICTION_SCALE * vg[0] - 1) - Fx
            d2 = pt.friction * Fy * (FRICTION_SCALE * vg[0] + 1) - Fx
            friction = ca.sqrt(d1 * d1 + pt.lambda_x) - ca.sqrt(d2 * d2 + pt.lambda_x) - 2 * Fx
            h = NORMAL_SCALE * pg[1]
            normal = Fy + h - ca.sqrt(Fy * Fy + h * h + pt.lambda_y)
            kxx, kxy, kyy = pt.stiffness(self.bodyweight)
            K = ca.vertcat(ca.horzcat(kxx, kxy), ca.horzcat(kxy, kyy))
            b = pt.damping / self.bodyweight
            deformation = R.T @ (pg - p) - ca.DM([pt.x, pt.y])
            velocity = R.T @ (vg - pdot) + Rdot.T @ (pg - p)
            spring = R.T @ Fg - K @ deformation - b * velocity
            out += [friction, normal, spring[0], spring[1]]
        return out

    def explicit(self, skeleton, q, qd, xc):
        """The contact as an explicit ODE: per point, the forces that solve the two algebraic
        conditions at (q, qd, pg) and the contact point's velocity.

        Returns (pgdot, forces, unconverged): pgdot and forces as lists of 2-vectors (m/s, BW),
        ``unconverged`` the number of friction solves whose residual exceeds 1e-9 BW.

        The normal condition gives Fy = lambda_y / (400 y) (defined for y > 0 only: the
        contact point never enters the ground, and the explicit form has no value below it).
        The spring-damper is linear in pgdot: pgdot = pdot + (F - R K e) / b - R Rdot^T (pg - p)
        (e the deformation). With that, the friction condition is one equation in Fx,
        h(Fx) = Fx - G(A + C Fx) / 2 = 0 with G(m) = sqrt((m - s)^2 + lambda_x) -
        sqrt((m + s)^2 + lambda_x), s = c Fy, which is monotone (G' in [-2, 0], C >= -1) with
        its root in [-s, s]: 50 bisections, then one Newton step, which also gives the exact
        derivative of the root by the implicit function theorem.
        """
        pgdots, forces, bad = [], [], 0
        for i, (pt, (p, R, pdot, Rdot)) in enumerate(zip(self.points, self._frames(skeleton, q, qd))):
            pg = xc[4 * i:4 * i + 2]
            kxx, kxy, kyy = pt.stiffness(self.bodyweight)
            K = ca.vertcat(ca.horzcat(kxx, kxy), ca.horzcat(kxy, kyy))
            b = pt.damping / self.bodyweight
            e = R.T @ (pg - p) - ca.DM([pt.x, pt.y])
            base = pdot - (R @ (K @ e)) / b - R @ (Rdot.T @ (pg - p))   # pgdot = base + F / b
            fy = pt.lambda_y / (2.0 * NORMAL_SCALE * pg[1])
            sl = pt.friction * fy
            vy = base[1] + fy / b
            A = sl * FRICTION_SCALE * base[0]
            C = sl * FRICTION_SCALE / b - 1.0

            def h(fx, sl=sl, A=A, C=C, lam=pt.lambda_x):
                m = A + C * fx
                return fx - 0.5 * (ca.sqrt((m - sl) ** 2 + lam) - ca.sqrt((m + sl) ** 2 + lam))

            lo, hi = -sl, sl
            for _ in range(50):
                mid = 0.5 * (lo + hi)
                positive = h(mid) > 0
                lo, hi = ca.if_else(positive, lo, mid), ca.if_else(positive, mid, hi)
            fx0 = 0.5 * (lo + hi)
            fsym = ca.SX.sym("fx")
            slope = ca.substitute(ca.jacobian(h(fsym), fsym), fsym, fx0)
            fx = fx0 - h(fx0) / slope
            bad = bad + (ca.fabs(h(fx)) > 1e-9)
            forces.append(ca.vertcat(fx, fy))
            pgdots.append(ca.vertcat(base[0] + fx / b, vy))
        return pgdots, forces, bad

    def generalized_force(self, skeleton, q, xc):
        """BW sum_i J_i(q)^T F_i, with J_i the Jacobian of the foot's material point at pg_i
        (N or N m per coordinate)."""
        Rs, ps = skeleton.poses(q)
        total = 0
        c = ca.SX.sym("c", 2)
        for i, pt in enumerate(self.points):
            R, p = Rs[pt.body][:2, :2], ps[pt.body][:2]
            pg, Fg = xc[4 * i:4 * i + 2], xc[4 * i + 2:4 * i + 4]
            J = ca.jacobian(p + R @ c, q)
            J = ca.substitute(J, c, R.T @ (pg - p))
            total = total + self.bodyweight * (J.T @ Fg)
        return total

    def rest_states(self, skeleton, q, clearance: float = 1e-3):
        """Contact states at rest for coordinates q (numbers): each point at its rest position on
        the foot, lifted to ``clearance`` m where the foot is below it, with the normal force of
        the smoothed condition at that height and no tangential force."""
        import numpy as np

        qs = ca.SX.sym("q", skeleton.n_dof)
        Rs, ps = skeleton.poses(qs)
        frames = ca.Function("frames", [qs], [v for pt in self.points
                                              for v in (ca.vec(Rs[pt.body][:2, :2]), ps[pt.body][:2])])
        values = frames(q)
        out = []
        for i, pt in enumerate(self.points):
            R = np.asarray(values[2 * i]).reshape(2, 2, order="F")
            p = np.asarray(values[2 * i + 1]).ravel()
            pg = p + R @ np.array([pt.x, pt.y])
            pg[1] = max(pg[1], clearance)
            h = NORMAL_SCALE * pg[1]
            out += [pg[0], pg[1], 0.0, pt.lambda_y / (2.0 * h)]
        return out
