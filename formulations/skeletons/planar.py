"""Planar open-chain skeletons (hinge joints, serial or tree) and their equations of motion.

A :class:`PlanarChain` is data: segments (mass, inertia about the proximal joint,
centre-of-mass distance, length), joint names and signs, gravity, and optionally each
segment's parent and where on the parent its joint sits. Its equations of
motion ``M(q) qdd + b(q, qd) = tau`` are derived once, symbolically, from the
Lagrangian with CasADi (no hand-typed mass matrix), so every form built from a
problem shares them.

Conventions
-----------
- The plane is (x, y) with gravity along -y.
- Absolute segment angle theta_k = sum_{j<=k} sign_j q_j, measured counterclockwise
  from the downward vertical: at q = 0 every segment hangs straight down.
- By default segment k's proximal joint sits at the distal end of segment k-1 (the
  first at the origin). ``parents[k]`` (-1 = ground) and ``joint_locations[k]`` (a point
  (along, across) in the parent's frame, or in the ground frame for parent -1) make a
  tree. A segment's centre of mass lies ``com_distance`` along its axis.
- A point (along, across) of segment k is p_joint + along e(theta) + across n(theta) with
  e = (sin theta, -cos theta) along the segment and n = (cos theta, sin theta).
- ``sign_j = -1`` makes a positive coordinate rotate the segment clockwise relative to
  its parent (e.g. knee flexion when hip flexion is counterclockwise).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import casadi as ca

from ..support.validation import check_finite_fields


@dataclass(frozen=True)
class Segment:
    """One rigid segment of a planar chain.

    Attributes
    ----------
    name : str
    mass : float
        kg.
    inertia : float
        Moment of inertia about the proximal joint, kg m^2 (must be >= mass com_distance^2).
    com_distance : float
        Distance from the proximal joint to the centre of mass along the segment, m.
    length : float
        Distance from the proximal to the distal joint, m.
    """

    name: str
    mass: float
    inertia: float
    com_distance: float
    length: float

    def __post_init__(self):
        check_finite_fields(self, positive=("mass", "inertia", "length"), nonnegative=("com_distance",))
        if self.inertia < self.mass * self.com_distance ** 2 * (1 - 1e-12):
            raise ValueError(
                f"Segment({self.name!r}): inertia about the joint {self.inertia} kg m^2 is below "
                f"mass * com_distance^2 = {self.mass * self.com_distance ** 2:.6g}; the inertia "
                f"must be given about the proximal joint, not about the centre of mass.")

    @property
    def inertia_about_com(self) -> float:
        return self.inertia - self.mass * self.com_distance ** 2


@dataclass(frozen=True)
class PlanarChain:
    """A planar chain of hinge-jointed segments (see module docstring for conventions)."""

    segments: tuple[Segment, ...]
    joint_names: tuple[str, ...]
    joint_signs: tuple[float, ...]
    gravity: float = 9.81
    parents: tuple[int, ...] | None = None
    joint_locations: tuple | None = None

    def __post_init__(self):
        n = len(self.segments)
        if self.parents is not None:
            if len(self.parents) != n or any(not (-1 <= p < k) for k, p in enumerate(self.parents)):
                raise ValueError(f"PlanarChain: parents must list, per segment, -1 (ground) or an "
                                 f"earlier segment's index; got {self.parents!r}")
        if self.joint_locations is not None and len(self.joint_locations) != n:
            raise ValueError(f"PlanarChain: joint_locations needs one entry per segment "
                             f"(None or (along, across)); got {len(self.joint_locations)}")
        n = len(self.segments)
        if n == 0 or len(self.joint_names) != n or len(self.joint_signs) != n:
            raise ValueError(f"PlanarChain: need one joint name and sign per segment; got "
                             f"{n} segments, {len(self.joint_names)} names, "
                             f"{len(self.joint_signs)} signs.")
        if any(s not in (1, -1, 1.0, -1.0) for s in self.joint_signs):
            raise ValueError(f"PlanarChain: joint_signs must be +1 or -1, got {self.joint_signs!r}.")
        if not (math.isfinite(self.gravity) and self.gravity >= 0):
            raise ValueError(f"PlanarChain: gravity must be a finite number >= 0 (m/s^2, along -y), "
                             f"got {self.gravity!r}.")

    @property
    def n_dof(self) -> int:
        return len(self.segments)

    def parent(self, k: int) -> int:
        return k - 1 if self.parents is None else self.parents[k]

    def absolute_angles(self, q):
        """Absolute segment angles theta_k from the downward vertical, rad."""
        angles = []
        for k in range(self.n_dof):
            p = self.parent(k)
            base = 0 if p < 0 else angles[p]
            angles.append(base + self.joint_signs[k] * q[k])
        return angles

    def joint_positions(self, q, angles=None):
        """Proximal joint position of every segment, m."""
        angles = self.absolute_angles(q) if angles is None else angles
        out = []
        for k, seg in enumerate(self.segments):
            p = self.parent(k)
            loc = None if self.joint_locations is None else self.joint_locations[k]
            if p < 0:
                out.append((0, 0) if loc is None else (loc[0], loc[1]))
            else:
                along, across = (self.segments[p].length, 0.0) if loc is None else loc
                out.append(self._on(out[p], angles[p], along, across))
        return out

    @staticmethod
    def _on(origin, theta, along, across):
        ex, ey = ca.sin(theta), -ca.cos(theta)
        return (origin[0] + along * ex - across * ey, origin[1] + along * ey + across * ex)

    def point(self, q, segment: int, along: float, across: float = 0.0):
        """Ground-frame position (x, y) of a point fixed on ``segment``, m."""
        angles = self.absolute_angles(q)
        return self._on(self.joint_positions(q, angles)[segment], angles[segment], along, across)

    def points(self, q):
        """Joint positions (proximal, then each segment's distal end) and centres of mass, m.

        Returns
        -------
        joints : list of (x, y): the proximal joints, then the last segment's distal end
        coms : list of (x, y), length n_dof
        """
        angles = self.absolute_angles(q)
        prox = self.joint_positions(q, angles)
        coms = [self._on(prox[k], angles[k], seg.com_distance, 0.0)
                for k, seg in enumerate(self.segments)]
        tip = self._on(prox[-1], angles[-1], self.segments[-1].length, 0.0)
        return list(prox) + [tip], coms

    @cached_property
    def _functions(self):
        n = self.n_dof
        q, qd = ca.SX.sym("q", n), ca.SX.sym("qd", n)
        _, coms = self.points(q)
        angles = self.absolute_angles(q)
        T, V = 0, 0
        for seg, (cx, cy), th in zip(self.segments, coms, angles):
            vc = ca.jtimes(ca.vertcat(cx, cy), q, qd)
            thd = ca.jtimes(th, q, qd)
            T += 0.5 * seg.mass * ca.dot(vc, vc) + 0.5 * seg.inertia_about_com * thd ** 2
            V += seg.mass * self.gravity * cy
        M = ca.hessian(T, qd)[0]
        bias = ca.jtimes(M @ qd, q, qd) - ca.gradient(T, q) + ca.gradient(V, q)
        gravity = ca.gradient(V, q)
        return (ca.Function("mass_matrix", [q], [ca.simplify(M)], ["q"], ["M"]),
                ca.Function("bias", [q, qd], [bias], ["q", "qd"], ["bias"]),
                ca.Function("gravity_torque", [q], [gravity], ["q"], ["G"]),
                ca.Function("energy", [q, qd], [T, V], ["q", "qd"], ["T", "V"]))

    def mass_matrix(self, q):
        """M(q), kg m^2, shape (n_dof, n_dof)."""
        return self._functions[0](q)

    def bias(self, q, qd):
        """Coriolis, centrifugal and gravity terms b(q, qd) = C(q, qd) qd + G(q), N m."""
        return self._functions[1](q, qd)

    def gravity_torque(self, q):
        """G(q) = dV/dq, N m."""
        return self._functions[2](q)

    def energy(self, q, qd):
        """Kinetic and potential energy (T, V), J."""
        return self._functions[3](q, qd)
