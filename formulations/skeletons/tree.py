"""Rigid-body trees in 3D: the skeleton of an MJCF model, as CasADi expressions.

A :class:`RigidBodyTree` is a tree of bodies, each attached to its parent by a fixed
offset and zero or more joints (``hinge``, ``slide``, ``ball``, ``free``), with MuJoCo's
conventions (so that its dynamics equal MuJoCo's ``qM`` and ``qfrc_bias``):

- a body's frame is its parent's frame times its fixed offset (``pos``, ``quat``), then
  each of its joints in order: a hinge rotates by q - q_ref about its axis through its
  anchor (both given in the frame reached so far), a slide translates by q - q_ref along
  its axis, a ball rotates by its (normalised) quaternion about its anchor, a free joint
  (a body's only joint) sets the frame to (q[0:3], q[3:7]);
- generalised velocities: a hinge's or slide's rate; a ball's angular velocity in the
  body frame; a free joint's linear velocity (world frame), then its angular velocity
  (body frame). So ``nq`` (positions) exceeds ``nv`` (velocities) by one per ball or free
  joint;
- armature adds to the diagonal of the mass matrix; gravity is an acceleration of the
  world.

Dynamics are the recursive Newton-Euler algorithm (Featherstone, *Rigid Body Dynamics
Algorithms*, 2008, ch. 5) in spatial vectors expressed in world coordinates about the
world origin: motion [omega; v_O] (v_O: the velocity of the body-fixed point at the
origin), force [n_O; f]. The axis of dof d moves with the velocity the body has before
d's joint, so its rate is that velocity crossed with the axis (for ball and free
rotations all three use the velocity before the rotation: exact, as a twist crossed with
itself vanishes). :meth:`inverse_dynamics` is O(n) expressions; :meth:`mass_matrix` is
its exact Jacobian in qdd; :meth:`bias` is it at qdd = 0 (Coriolis, centrifugal, gravity).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

JOINT_KINDS = {"hinge": (1, 1), "slide": (1, 1), "ball": (4, 3), "free": (7, 6)}  # (nq, nv)


@dataclass(frozen=True)
class Joint:
    """One joint of a body.

    Attributes
    ----------
    name : str
    kind : {"hinge", "slide", "ball", "free"}
    axis : (3,) float
        Hinge or slide axis in the frame reached so far (unit).
    pos : (3,) float
        Anchor in the body frame, m.
    ref : float
        Position of a hinge or slide at which it applies no motion (MuJoCo's qpos0), rad or m.
    armature, damping, stiffness, springref : float
        Per-dof armature (kg m^2 or kg), damping (N m s/rad), stiffness (N m/rad) and its
        reference position.
    range : (lo, hi) or None
        Position limits (hinge, slide), rad or m.
    """

    name: str
    kind: str
    axis: tuple = (0.0, 0.0, 1.0)
    pos: tuple = (0.0, 0.0, 0.0)
    ref: float = 0.0
    armature: float = 0.0
    damping: float = 0.0
    stiffness: float = 0.0
    springref: float = 0.0
    range: tuple | None = None

    def __post_init__(self):
        if self.kind not in JOINT_KINDS:
            raise ValueError(f"joint {self.name!r}: kind {self.kind!r} is not one of "
                             f"{', '.join(JOINT_KINDS)}")

    @property
    def nq(self) -> int:
        return JOINT_KINDS[self.kind][0]

    @property
    def nv(self) -> int:
        return JOINT_KINDS[self.kind][1]


@dataclass(frozen=True)
class Body:
    """One body: its parent (-1: the world), fixed offset, inertia and joints.

    Attributes
    ----------
    name : str
    parent : int
    pos : (3,) float, m;  quat : (4,) float (w, x, y, z)
        Offset from the parent's frame.
    mass : float, kg
    ipos : (3,) float, m;  iquat : (4,) float
        Centre of mass and principal axes of inertia in the body frame.
    inertia : (3,) float, kg m^2
        Principal moments of inertia about the centre of mass.
    joints : tuple of Joint
    """

    name: str
    parent: int
    pos: tuple
    quat: tuple
    mass: float
    ipos: tuple
    iquat: tuple
    inertia: tuple
    joints: tuple = ()


def quat_to_matrix(q):
    """Rotation matrix of a quaternion (w, x, y, z), normalised first (CasADi or numbers)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    n = w * w + x * x + y * y + z * z
    s = 2.0 / n
    return ca.vertcat(
        ca.horzcat(1 - s * (y * y + z * z), s * (x * y - w * z), s * (x * z + w * y)),
        ca.horzcat(s * (x * y + w * z), 1 - s * (x * x + z * z), s * (y * z - w * x)),
        ca.horzcat(s * (x * z - w * y), s * (y * z + w * x), 1 - s * (x * x + y * y)))


def axis_angle_matrix(axis, angle):
    """Rodrigues' rotation about a (constant, unit) axis by an angle (expression)."""
    a = np.asarray(axis, float)
    a = a / np.linalg.norm(a)
    K = ca.DM([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return ca.DM.eye(3) + ca.sin(angle) * K + (1 - ca.cos(angle)) * (K @ K)


def _cross_motion(v, m):
    """[w; v] x_m [w2; v2] = [w x w2; w x v2 + v x w2]."""
    w, vo = v[:3], v[3:]
    return ca.vertcat(ca.cross(w, m[:3]), ca.cross(w, m[3:]) + ca.cross(vo, m[:3]))


def _crm(v):
    """The 6x6 matrix of v x (motion cross product) for an SX 6-vector v."""
    wx, vx = ca.skew(v[:3]), ca.skew(v[3:])
    return ca.blockcat([[wx, ca.SX(3, 3)], [vx, wx]])


def _crf(v):
    """The 6x6 matrix of v x* (force cross product): -crm(v)^T."""
    wx, vx = ca.skew(v[:3]), ca.skew(v[3:])
    return ca.blockcat([[wx, vx], [ca.SX(3, 3), wx]])


def _cross_force(v, f):
    """[w; v] x_f [n; f] = [w x n + v x f; w x f]."""
    w, vo = v[:3], v[3:]
    return ca.vertcat(ca.cross(w, f[:3]) + ca.cross(vo, f[3:]), ca.cross(w, f[3:]))


@dataclass(frozen=True)
class RigidBodyTree:
    """A tree of bodies and joints (see module docstring). Bodies are ordered parents first.

    Attributes
    ----------
    bodies : tuple of Body
    gravity : (3,) float, m/s^2
    name : str
    """

    bodies: tuple
    gravity: tuple = (0.0, 0.0, -9.81)
    name: str = "tree"
    _layout: dict = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        for i, b in enumerate(self.bodies):
            if not -1 <= b.parent < i:
                raise ValueError(f"body {b.name!r}: parent {b.parent} must come before it "
                                 f"(bodies ordered parents first)")
            if any(j.kind == "free" for j in b.joints) and len(b.joints) != 1:
                raise ValueError(f"body {b.name!r}: a free joint must be the body's only joint")
        qadr, vadr, q, v = [], [], 0, 0
        for b in self.bodies:
            for j in b.joints:
                qadr.append(q)
                vadr.append(v)
                q += j.nq
                v += j.nv
        object.__setattr__(self, "_layout", {"qadr": qadr, "vadr": vadr, "nq": q, "nv": v})

    # -- layout ---------------------------------------------------------------------------
    @property
    def joints(self) -> tuple:
        return tuple(j for b in self.bodies for j in b.joints)

    @property
    def nq(self) -> int:
        return self._layout["nq"]

    @property
    def nv(self) -> int:
        return self._layout["nv"]

    @property
    def n_dof(self) -> int:
        return self.nv

    @property
    def joint_names(self) -> tuple:
        return tuple(j.name for j in self.joints)

    def _forward(self, q, qd, qdd, after=None):
        """Frames, motion axes and their rates; velocities and accelerations of every body.
        ``after`` (a list of nv): filled with (V, A) just after each dof's motion."""
        nb = len(self.bodies)
        R, p = [None] * nb, [None] * nb
        V, A = [None] * nb, [None] * nb
        axes = [None] * self.nv  # (body, motion axis) per dof
        after = [None] * self.nv if after is None else after
        g = ca.DM(self.gravity)
        k = 0  # joint counter
        for i, b in enumerate(self.bodies):
            if b.parent < 0:
                Rp, pp = ca.DM.eye(3), ca.DM.zeros(3)
                Vp, Ap = ca.DM.zeros(6), ca.vertcat(ca.DM.zeros(3), -g)
            else:
                Rp, pp, Vp, Ap = R[b.parent], p[b.parent], V[b.parent], A[b.parent]
            Rb = Rp @ quat_to_matrix(b.quat)
            pb = pp + Rp @ ca.DM(b.pos)
            Vb, Ab = Vp, Ap
            for j in b.joints:
                qa, va = self._layout["qadr"][k], self._layout["vadr"][k]
                k += 1
                if j.kind == "free":
                    pb = q[qa:qa + 3]
                    Rb = quat_to_matrix(q[qa + 3:qa + 7])
                    lin = [ca.vertcat(ca.DM.zeros(3), ca.DM(np.eye(3)[c])) for c in range(3)]
                    for c in range(3):  # translations: fixed world axes, no axis rate
                        axes[va + c] = lin[c]
                        Vb = Vb + lin[c] * qd[va + c]
                        Ab = Ab + lin[c] * qdd[va + c]
                    rot = [ca.vertcat(Rb[:, c], ca.cross(pb, Rb[:, c])) for c in range(3)]
                    Vpre = Vb
                    for c in range(3):
                        axes[va + 3 + c] = rot[c]
                        Ab = Ab + rot[c] * qdd[va + 3 + c] + _cross_motion(Vpre, rot[c]) * qd[va + 3 + c]
                        Vb = Vb + rot[c] * qd[va + 3 + c]
                    continue
                anchor = pb + Rb @ ca.DM(j.pos)
                if j.kind == "slide":
                    a = Rb @ ca.DM(j.axis)
                    pb = pb + a * (q[qa] - j.ref)
                    s = ca.vertcat(ca.DM.zeros(3), a)
                    Ab = Ab + s * qdd[va] + _cross_motion(Vb, s) * qd[va]
                    Vb = Vb + s * qd[va]
                    axes[va] = s
                    after[va] = (Vb, Ab)
                elif j.kind == "hinge":
                    a = Rb @ ca.DM(j.axis)
                    Rb = Rb @ axis_angle_matrix(j.axis, q[qa] - j.ref)
                    pb = anchor - Rb @ ca.DM(j.pos)
                    s = ca.vertcat(a, ca.cross(anchor, a))
                    Ab = Ab + s * qdd[va] + _cross_motion(Vb, s) * qd[va]
                    Vb = Vb + s * qd[va]
                    axes[va] = s
                    after[va] = (Vb, Ab)
                else:  # ball: rotation axes are the body axes after the rotation
                    Rb = Rb @ quat_to_matrix(q[qa:qa + 4])
                    pb = anchor - Rb @ ca.DM(j.pos)
                    rot = [ca.vertcat(Rb[:, c], ca.cross(anchor, Rb[:, c])) for c in range(3)]
                    Vpre = Vb
                    for c in range(3):
                        axes[va + c] = rot[c]
                        Ab = Ab + rot[c] * qdd[va + c] + _cross_motion(Vpre, rot[c]) * qd[va + c]
                        Vb = Vb + rot[c] * qd[va + c]
            R[i], p[i], V[i], A[i] = Rb, pb, Vb, Ab
        return R, p, V, A, axes

    def poses(self, q):
        """(R, p) of every body: rotation matrices and origins in the world, as expressions of q."""
        sym = ca.MX if isinstance(q, ca.MX) else ca.SX
        zero = sym.zeros(self.nv)
        R, p, _, _, _ = self._forward(q, zero, zero)
        return R, p

    # -- dynamics -------------------------------------------------------------------------
    def inverse_dynamics(self, q, qd, qdd):
        """Generalised forces M(q) qdd + b(q, qd) (armature included), shape (nv,)."""
        R, p, V, A, axes = self._forward(q, qd, qdd)
        nb = len(self.bodies)
        F = [None] * nb
        for i, b in enumerate(self.bodies):
            Ri = R[i] @ quat_to_matrix(b.iquat)
            c = p[i] + R[i] @ ca.DM(b.ipos)
            Ic = Ri @ ca.diag(ca.DM(b.inertia)) @ Ri.T
            w, vo = V[i][:3], V[i][3:]
            al, ao = A[i][:3], A[i][3:]
            vc = vo + ca.cross(w, c)
            # momentum and I A about the origin
            h = ca.vertcat(Ic @ w + b.mass * ca.cross(c, vc), b.mass * vc)
            lin = b.mass * (ao + ca.cross(al, c))
            IA = ca.vertcat(Ic @ al + ca.cross(c, lin), lin)
            F[i] = IA + _cross_force(V[i], h)
        for i in range(nb - 1, -1, -1):
            par = self.bodies[i].parent
            if par >= 0:
                F[par] = F[par] + F[i]
        tau = []
        k = 0
        for i, b in enumerate(self.bodies):
            for j in b.joints:
                va = self._layout["vadr"][k]
                k += 1
                for d in range(j.nv):
                    tau.append(ca.dot(axes[va + d], F[i]) + j.armature * qdd[va + d])
        return ca.vertcat(*tau) if tau else ca.SX.zeros(0)

    @property
    def has_analytic_derivatives(self) -> bool:
        """:meth:`inverse_dynamics_derivatives` applies (hinge and slide joints only)."""
        return all(j.kind in ("hinge", "slide") for j in self.joints)

    def inverse_dynamics_derivatives(self, q, qd, qdd):
        """(ID, dID/dq, dID/dqd, M) as SX, by the analytic derivatives of the recursive
        Newton-Euler algorithm (Carpentier and Mansard, "Analytical derivatives of rigid body
        dynamics algorithms", RSS 2018), written here in this module's world-frame spatial
        vectors for trees of hinge and slide joints.

        Moving dof k by dq moves everything after it by the screw S_k dq, so a motion m, force
        f or inertia I attached there changes by S_k x m, S_k x* f, S_k x* I - I S_k x; what
        does not move rigidly is the velocity and acceleration the joints before k give
        (V^k, A^k: the body's just after dof k). With the composites over the bodies from a
        dof on -- inertia Ic = sum I_i, K = sum (I_i (V_i x) - (V_i x*) I_i), momentum hc =
        sum I_i V_i, force Fc = sum F_i -- and per dof w_k = S_k x V^k, e_k = w_k x V^k -
        S_k x A^k, s_k = 2 V^k x S_k, for dof d after k (or d = k), composites of d's body:

            dtau_d/dq_k  = S_d . (Ic e_k + K w_k - w_k x* hc)
            dtau_d/dqd_k = S_d . (Ic s_k - K S_k + S_k x* hc)

        and for d before k the same with k's composites and S_k x* Fc added to the first;
        M_dk = S_d . Ic S_k (+ armature on the diagonal). Pairs not on one branch are 0.
        ID itself is S_d . Fc (+ armature qdd), from the same forward pass.
        """
        tau, vec = self.derivative_vectors(q, qd, qdd)
        dq, dqd, M = self.pair_products(vec)
        return tau, dq, dqd, M

    def derivative_vectors(self, q, qd, qdd):
        """(ID, per-dof vectors) of :meth:`inverse_dynamics_derivatives`: the dict holds,
        for every dof k, lists over k of the 6-vectors ``S`` (motion axis), ``e``, ``w``,
        ``sd2`` (the dof's own terms) and ``P`` = Ic S, ``QT`` = Kc^T S + S x* hc, ``Y``,
        ``Z`` (with its body's composites), from which every entry is one or two dots
        (:meth:`pair_products`)."""
        bad = [j.name for j in self.joints if j.kind not in ("hinge", "slide")]
        if bad:
            raise ValueError(f"analytic RNEA derivatives are written for hinge and slide joints; "
                             f"{bad} are not (use CasADi's AD of inverse_dynamics)")
        after = [None] * self.nv
        R, p, V, A, axes = self._forward(q, qd, qdd, after)
        nb, nv = len(self.bodies), self.nv
        I6, F, K, h = [None] * nb, [None] * nb, [None] * nb, [None] * nb
        for i, b in enumerate(self.bodies):
            Ri = R[i] @ quat_to_matrix(b.iquat)
            c = p[i] + R[i] @ ca.DM(b.ipos)
            cx = ca.skew(c)
            top = Ri @ ca.diag(ca.DM(b.inertia)) @ Ri.T + b.mass * (cx @ cx.T)
            I6[i] = ca.blockcat([[top, b.mass * cx], [b.mass * cx.T, b.mass * ca.DM.eye(3)]])
            h[i] = I6[i] @ V[i]
            F[i] = I6[i] @ A[i] + _crf(V[i]) @ h[i]
            K[i] = I6[i] @ _crm(V[i]) - _crf(V[i]) @ I6[i]
        Ic, Kc, hc, Fc = list(I6), list(K), list(h), list(F)
        for i in range(nb - 1, -1, -1):
            par = self.bodies[i].parent
            if par >= 0:
                Ic[par], Kc[par] = Ic[par] + Ic[i], Kc[par] + Kc[i]
                hc[par], Fc[par] = hc[par] + hc[i], Fc[par] + Fc[i]
        body_of, arm = self._dof_bodies()
        # per dof: with its own body's composites (pairs where it is the later one)
        P, QT, Y, Z, w, e, sd2 = ([None] * nv for _ in range(7))
        for k in range(nv):
            S, (Vk, Ak), c = axes[k], after[k], body_of[k]
            w[k] = _cross_motion(S, Vk)
            e[k] = _cross_motion(w[k], Vk) - _cross_motion(S, Ak)
            sd2[k] = 2 * _cross_motion(Vk, S)
            P[k] = Ic[c] @ S
            QT[k] = Kc[c].T @ S + _crf(S) @ hc[c]
            Y[k] = Ic[c] @ e[k] + Kc[c] @ w[k] - _crf(w[k]) @ hc[c] + _crf(S) @ Fc[c]
            Z[k] = Ic[c] @ sd2[k] - Kc[c] @ S + _crf(S) @ hc[c]
        tau = ca.vertcat(*[ca.dot(axes[d], Fc[body_of[d]]) + arm[d] * qdd[d] for d in range(nv)])
        return tau, {"S": axes, "e": e, "w": w, "sd2": sd2, "P": P, "QT": QT, "Y": Y, "Z": Z}

    def _dof_bodies(self):
        body_of, arm = [], []
        for i, b in enumerate(self.bodies):
            for j in b.joints:
                body_of.append(i)
                arm.append(j.armature)
        return body_of, arm

    @property
    def armatures(self) -> tuple:
        """Each dof's armature (added to M's diagonal)."""
        return tuple(self._dof_bodies()[1])

    def derivative_pairs(self) -> tuple:
        """(later, earlier): the dof pairs (d, k) with a derivative entry. ``later``: k
        before d on its branch, or d itself (dq, dqd, M from d's P, QT and k's e, w, sd2,
        S; M[k, d] is the same dot); ``earlier``: d before k (dq, dqd from d's S and k's
        Y, Z). Pairs not on one branch are 0."""
        body_of, _ = self._dof_bodies()
        ancestors = [set() for _ in self.bodies]
        for i, b in enumerate(self.bodies):
            if b.parent >= 0:
                ancestors[i] = ancestors[b.parent] | {b.parent}
        later, earlier = [], []
        for d in range(self.nv):
            for k in range(self.nv):
                bd, bk = body_of[d], body_of[k]
                if (bk in ancestors[bd]) or (bk == bd and k <= d):
                    later.append((d, k))
                elif (bd in ancestors[bk]) or bk == bd:
                    earlier.append((d, k))
        return later, earlier

    def pair_products(self, vec):
        """(dID/dq, dID/dqd, M) from :meth:`derivative_vectors`' vectors, as SX."""
        nv = self.nv
        S, e, w, sd2, P, QT, Y, Z = (vec[k] for k in ("S", "e", "w", "sd2", "P", "QT", "Y", "Z"))
        arm = self.armatures
        later, earlier = self.derivative_pairs()
        dq, dqd, M = ca.SX(nv, nv), ca.SX(nv, nv), ca.SX(nv, nv)
        for d, k in later:
            dq[d, k] = ca.dot(P[d], e[k]) + ca.dot(QT[d], w[k])
            dqd[d, k] = ca.dot(P[d], sd2[k]) - ca.dot(QT[d], S[k])
            M[d, k] = ca.dot(P[d], S[k]) + (arm[d] if d == k else 0)
            if k != d:  # M is symmetric: S_k . Ic S_d is the same dot
                M[k, d] = M[d, k]
        for d, k in earlier:
            dq[d, k] = ca.dot(S[d], Y[k])
            dqd[d, k] = ca.dot(S[d], Z[k])
        return dq, dqd, M

    def mass_matrix(self, q):
        """M(q) (nv x nv): the exact Jacobian of :meth:`inverse_dynamics` in qdd."""
        sym = ca.SX if not isinstance(q, ca.MX) else ca.MX
        qdd = sym.sym("qdd", self.nv)
        tau = self.inverse_dynamics(q, sym.zeros(self.nv), qdd)
        return ca.substitute(ca.jacobian(tau, qdd), qdd, sym.zeros(self.nv))

    def bias(self, q, qd):
        """b(q, qd) = inverse_dynamics(q, qd, 0): Coriolis, centrifugal and gravity forces."""
        zero = ca.SX.zeros(self.nv) if not isinstance(q, ca.MX) else ca.MX.zeros(self.nv)
        return self.inverse_dynamics(q, qd, zero)

    def passive_joint_forces(self, q, qd):
        """Joint springs and dampers: -stiffness (q - springref) - damping qd (hinge, slide;
        ball/free dampers act on each velocity), shape (nv,)."""
        out, k = [], 0
        for j in self.joints:
            qa, va = self._layout["qadr"][k], self._layout["vadr"][k]
            k += 1
            for d in range(j.nv):
                f = -j.damping * qd[va + d]
                if j.kind in ("hinge", "slide") and j.stiffness:
                    f = f - j.stiffness * (q[qa] - j.springref)
                out.append(f)
        return ca.vertcat(*out) if out else ca.SX.zeros(0)


def tree_from_mujoco(model, name: str = "mjcf") -> RigidBodyTree:
    """The :class:`RigidBodyTree` of a compiled ``mujoco.MjModel`` (its body 0, the world,
    becomes parent -1)."""
    import mujoco

    kinds = {int(mujoco.mjtJoint.mjJNT_HINGE): "hinge", int(mujoco.mjtJoint.mjJNT_SLIDE): "slide",
             int(mujoco.mjtJoint.mjJNT_BALL): "ball", int(mujoco.mjtJoint.mjJNT_FREE): "free"}
    bodies = []
    for b in range(1, model.nbody):
        joints = []
        for j in range(model.body_jntadr[b], model.body_jntadr[b] + model.body_jntnum[b]):
            kind = kinds[int(model.jnt_type[j])]
            qa, da = model.jnt_qposadr[j], model.jnt_dofadr[j]
            nm = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or f"joint{j}"
            scalar = kind in ("hinge", "slide")
            joints.append(Joint(
                name=nm, kind=kind, axis=tuple(float(v) for v in model.jnt_axis[j]),
                pos=tuple(float(v) for v in model.jnt_pos[j]),
                ref=float(model.qpos0[qa]) if scalar else 0.0,
                armature=float(model.dof_armature[da]), damping=float(model.dof_damping[da]),
                stiffness=float(model.jnt_stiffness[j]),
                springref=float(model.qpos_spring[qa]) if scalar else 0.0,
                range=(tuple(float(v) for v in model.jnt_range[j])
                       if scalar and model.jnt_limited[j] else None)))
        bodies.append(Body(
            name=mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or f"body{b}",
            parent=int(model.body_parentid[b]) - 1,
            pos=tuple(float(v) for v in model.body_pos[b]), quat=tuple(float(v) for v in model.body_quat[b]),
            mass=float(model.body_mass[b]), ipos=tuple(float(v) for v in model.body_ipos[b]),
            iquat=tuple(float(v) for v in model.body_iquat[b]),
            inertia=tuple(float(v) for v in model.body_inertia[b]), joints=tuple(joints)))
    return RigidBodyTree(tuple(bodies), gravity=tuple(float(v) for v in model.opt.gravity), name=name)
