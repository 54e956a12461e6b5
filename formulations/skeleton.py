"""Planar open-chain skeletons (hinge joints) and their equations of motion.

A :class:`PlanarChain` is data: segments (mass, inertia about the proximal joint,
centre-of-mass distance, length), joint names and signs, gravity. Its equations of
motion ``M(q) qdd + b(q, qd) = tau`` are derived once, symbolically, from the
Lagrangian with CasADi (no hand-typed mass matrix), so every form built from a
problem shares them.

Conventions
-----------
- The plane is (x, y) with gravity along -y.
- Absolute segment angle theta_k = sum_{j<=k} sign_j q_j, measured counterclockwise
  from the downward vertical: at q = 0 every segment hangs straight down.
- Segment k's proximal joint sits at the distal end of segment k-1 (the first at the
  origin); its centre of mass lies ``com_distance`` along the segment.
- ``sign_j = -1`` makes a positive coordinate rotate the segment clockwise relative to
  its parent (e.g. knee flexion when hip flexion is counterclockwise).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import casadi as ca

from .muscles.base import check_finite_fields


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

    def __post_init__(self):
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

    def absolute_angles(self, q):
        """Absolute segment angles theta_k from the downward vertical, rad."""
        angles, theta = [], 0
        for k in range(self.n_dof):
            theta = theta + self.joint_signs[k] * q[k]
            angles.append(theta)
        return angles

    def points(self, q):
        """Joint positions (proximal, then the chain's tip) and centre-of-mass positions, m.

        Returns
        -------
        joints : list of (x, y), length n_dof + 1
        coms : list of (x, y), length n_dof
        """
        joints, coms = [(0, 0)], []
        for seg, th in zip(self.segments, self.absolute_angles(q)):
            x0, y0 = joints[-1]
            ex, ey = ca.sin(th), -ca.cos(th)
            coms.append((x0 + seg.com_distance * ex, y0 + seg.com_distance * ey))
            joints.append((x0 + seg.length * ex, y0 + seg.length * ey))
        return joints, coms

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
