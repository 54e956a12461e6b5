"""Joint couplings eliminated: a rigid-body tree in independent coordinates.

MuJoCo models couple joints with ``mjEQ_JOINT`` equalities, a polynomial of another
joint (MuJoCo's convention: y - y0 = c0 + c1 (x - x0) + ... + c4 (x - x0)^4, x0 and y0
the reference positions ``qpos0``; without a second joint, y - y0 = c0). We eliminate
them: the independent coordinates q_r are the hinge and slide joints that no coupling
determines, and the full positions are q = phi(q_r), velocities J q_r' with
J = dphi/dq_r, accelerations J q_r'' + J' q_r'. The equations of motion in q_r are the
tree's projected by J^T (Kane's method, or Lagrange on the constrained manifold):

    J^T [ID(phi, J q_r', J q_r'' + J' q_r') - passive(phi, J q_r')] = tau_r,

so the reduced mass matrix J^T M J is symmetric positive definite and the system stays an
ODE (index 0): every form and method applies unchanged. We chose elimination over keeping
the couplings as algebraic constraints because that would make the implicit form an
index-3 DAE (position constraints), which the fixed-step methods here do not handle and
which MuJoCo itself only enforces softly. Ball and free joints cannot be independent
coordinates of the forms (their positions are quaternions): weld them first.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca

from .tree import RigidBodyTree


@dataclass(frozen=True)
class Coupling:
    """Joint ``dependent`` = ref_d + c0 + c1 (q_i - ref_i) + ... (``independent`` None: c0),
    MuJoCo's polynomial; or, with ``function``, joint ``dependent`` = function(q_i) (its
    position itself, not relative to a reference; ``function(0.0)`` when there is no
    independent joint), OpenSim's transform-axis functions and coupler constraints.

    ``dependent_id`` and ``independent_id`` are the joints' ids in the MuJoCo model the
    coupling was read from (-1: none; not part of the coupling's value)."""

    dependent: str
    independent: str | None
    coefficients: tuple = ()
    dependent_id: int = field(default=-1, compare=False, repr=False)
    independent_id: int = field(default=-1, compare=False, repr=False)
    function: object = field(default=None, compare=False, repr=False)


def couplings_from_mujoco(model, *, refuse_others: bool = True) -> tuple:
    """Every active joint coupling (``mjEQ_JOINT``) of the MjModel ``model`` as a
    :class:`Coupling` (MuJoCo's polynomial, engine_core_constraint.c: y - y0 = c0 + c1 d + ...
    + c4 d^4, d = x - x0, x0 and y0 from ``qpos0``): the one place MuJoCo's couplings are read.

    Raises ``ValueError`` naming any other active equality (weld, connect, ...) when
    ``refuse_others``: only joint couplings can be eliminated into independent coordinates."""
    import mujoco

    def name(j):
        return mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) if j >= 0 else None

    out = []
    for e in range(model.neq):
        if not model.eq_active0[e]:
            continue
        kind = mujoco.mjtEq(model.eq_type[e])
        if kind != mujoco.mjtEq.mjEQ_JOINT:
            if refuse_others:
                raise ValueError(f"equality {e} is {kind.name}; only joint couplings (mjEQ_JOINT) "
                                 f"can be eliminated into independent coordinates")
            continue
        j1, j2 = int(model.eq_obj1id[e]), int(model.eq_obj2id[e])
        out.append(Coupling(name(j1), name(j2), tuple(float(c) for c in model.eq_data[e, :5]),
                            dependent_id=j1, independent_id=j2))
    return tuple(out)


def coupling_violations(model, qpos, couplings) -> list:
    """[(dependent joint, 'rotation' or 'translation', |q_d - where its coupling puts it|
    (rad or m))] of each of ``couplings`` (:func:`couplings_from_mujoco`) at MuJoCo's
    ``qpos``: how far MuJoCo's soft constraint lets the coupled joint give way (our forms
    hold it exactly)."""
    import mujoco

    out = []
    for c in couplings:
        a = int(model.jnt_qposadr[c.dependent_id])
        d = 0.0
        if c.independent_id >= 0:
            b = int(model.jnt_qposadr[c.independent_id])
            d = float(qpos[b] - model.qpos0[b])
        target = model.qpos0[a] + sum(k * d ** n for n, k in enumerate(c.coefficients))
        kind = "translation" if int(model.jnt_type[c.dependent_id]) == int(mujoco.mjtJoint.mjJNT_SLIDE) else "rotation"
        out.append((c.dependent, kind, abs(float(qpos[a] - target))))
    return out


@dataclass(frozen=True)
class CoupledTree:
    """A :class:`RigidBodyTree` in independent coordinates (see module docstring).

    Attributes
    ----------
    tree : RigidBodyTree
        Hinge and slide joints only.
    couplings : tuple of Coupling
    """

    tree: RigidBodyTree
    couplings: tuple = ()

    def __post_init__(self):
        bad = [j.name for j in self.tree.joints if j.kind not in ("hinge", "slide")]
        if bad:
            raise ValueError(f"joints {bad} are ball or free joints; the forms need hinge and "
                             f"slide joints only: weld them (weld_free_joints=True) or remove them")
        names = self.tree.joint_names
        dep = [c.dependent for c in self.couplings]
        for c in self.couplings:
            for nm in (c.dependent, c.independent):
                if nm is not None and nm not in names:
                    raise ValueError(f"coupling of {c.dependent!r}: no joint {nm!r} in the tree")
            if c.independent in dep:
                raise ValueError(f"coupling chain: {c.dependent!r} depends on {c.independent!r}, "
                                 f"itself coupled; chains of couplings are not supported")
        if len(set(dep)) != len(dep):
            raise ValueError(f"a joint is coupled twice: {sorted(d for d in dep if dep.count(d) > 1)}")

    @property
    def joint_names(self) -> tuple:
        """The independent coordinates."""
        dep = {c.dependent for c in self.couplings}
        return tuple(n for n in self.tree.joint_names if n not in dep)

    @property
    def n_dof(self) -> int:
        return len(self.joint_names)

    @property
    def independent_joints(self) -> tuple:
        names = set(self.joint_names)
        return tuple(j for j in self.tree.joints if j.name in names)

    def full_positions(self, q):
        """phi(q_r): full joint positions (tree order) from independent ones (expressions)."""
        idx = {n: i for i, n in enumerate(self.joint_names)}
        by_dep = {c.dependent: c for c in self.couplings}
        joints = {j.name: j for j in self.tree.joints}
        out = []
        for j in self.tree.joints:
            if j.name in idx:
                out.append(q[idx[j.name]])
                continue
            c = by_dep[j.name]
            if c.function is not None:
                out.append(c.function(q[idx[c.independent]] if c.independent is not None else 0.0))
                continue
            val = j.ref + c.coefficients[0]
            if c.independent is not None:
                x = q[idx[c.independent]] - joints[c.independent].ref
                for k, ck in enumerate(c.coefficients[1:], start=1):
                    if ck:
                        val = val + ck * x ** k
            out.append(val)
        return ca.vertcat(*out)

    def _full(self, q, qd, qdd):
        phi = self.full_positions(q)
        J = ca.jacobian(phi, q)
        v = J @ qd
        a = J @ qdd + ca.jtimes(v, q, qd)  # J qdd + J' qd
        return phi, J, v, a

    def inverse_dynamics(self, q, qd, qdd):
        """J^T ID(phi, J qd, J qdd + J' qd) (armature included)."""
        phi, J, v, a = self._full(q, qd, qdd)
        return J.T @ self.tree.inverse_dynamics(phi, v, a)

    @property
    def has_analytic_derivatives(self) -> bool:
        return self.tree.has_analytic_derivatives

    def full_motion(self, q, qd, qdd):
        """(phi, J qd, J qdd + J' qd): the full tree's positions, velocities, accelerations."""
        phi, _, v, a = self._full(q, qd, qdd)
        return phi, v, a

    def inverse_dynamics_derivatives(self, q, qd, qdd, tree=None):
        """(ID, dID/dq, dID/dqd, M) in the independent coordinates: the tree's analytic
        derivatives (:meth:`RigidBodyTree.inverse_dynamics_derivatives`, or ``tree``:
        a callable of the same signature) through the couplings by the chain rule,
        J^T (D_q J + D_v dv/dq + M da/dq) + dJ^T/dq tau, the couplings' own small parts
        (v = J qd, a = J qdd + J' qd) by AD."""
        phi, J, v, a = self._full(q, qd, qdd)
        tau, Dq, Dv, M = (tree or self.tree.inverse_dynamics_derivatives)(phi, v, a)
        t = ca.SX.sym("tau", tau.shape[0])
        # tau dense: a joint that no force reaches (held, its subtree carrying no mass) is a
        # structural zero of the tree's inverse dynamics, and substitute needs t's pattern
        dJt = ca.substitute(ca.jacobian(J.T @ t, q), t, ca.densify(tau))
        dq = J.T @ (Dq @ J + Dv @ ca.jacobian(v, q) + M @ ca.jacobian(a, q)) + dJt
        dqd = J.T @ (Dv @ J + M @ ca.jacobian(a, qd))
        return J.T @ tau, dq, dqd, J.T @ M @ J

    def mass_matrix(self, q):
        qdd = ca.SX.sym("qdd", self.n_dof)
        tau = self.inverse_dynamics(q, ca.SX.zeros(self.n_dof), qdd)
        return ca.substitute(ca.jacobian(tau, qdd), qdd, ca.SX.zeros(self.n_dof))

    def bias(self, q, qd):
        return self.inverse_dynamics(q, qd, ca.SX.zeros(self.n_dof))

    def passive_joint_forces(self, q, qd):
        """J^T (springs and dampers of every joint, dependent ones included)."""
        phi, J, v, _ = self._full(q, qd, ca.SX.zeros(self.n_dof))
        return J.T @ self.tree.passive_joint_forces(phi, v)
