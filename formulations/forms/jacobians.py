"""The implicit form's residual and Jacobians, assembled from the problem's structure.

The residual (:mod:`formulations.forms.builders`) is

    f = [qdot - qd;  ID(q, qd, qdd) - tau_p(q, qd) - sum_m a_m(q) F_m;  r_m(s_m, sd_m, u_m, L_m, V_m)]

with, per muscle m, its path length L_m(q), gradient g_m, Hessian H_m and moment arms
a_m (= -g_m for a path given by its length), V_m = g_m . qd, force F_m(s_m, L_m, V_m) and
residual r_m. Generic AD differentiates all of f at once, through every muscle for every
colour of the Jacobian. Here each part is differentiated where it is small:

- each path by :func:`~formulations.model.paths.path_derivatives` (a polynomial's derivatives
  from its shared monomials), over the few coordinates it spans;
- each muscle's force and residual by AD of that muscle alone in its local arguments
  (states, their rates, excitation, L, V): a handful of entries;
- the chain rule written out: dF/dq = F_L g + F_V H qd, dF/dqd = F_V g; the torque rows
  d(a F)/dq = Da F + a dF/dq^T, d(a F)/dqd = a F_V g^T, d(a F)/ds = a dF/ds^T; the muscle
  rows dr/dq = r_L g^T + r_V (H qd)^T, dr/dqd = r_V g^T;
- the skeleton by the analytic derivatives of the recursive Newton-Euler algorithm
  (:meth:`~formulations.skeletons.tree.RigidBodyTree.inverse_dynamics_derivatives`, through
  the couplings of a :class:`~formulations.skeletons.coupled.CoupledTree` by the chain rule), ID
  itself from the same pass; a skeleton without them (planar chains, ball or free joints)
  by AD of its dynamics alone; the passive torques by AD of those alone.

The entries are summed into the patterns generic AD finds (``casadi.jacobian_sparsity``
of the same f: the kernels' sparsity, and so the iteration matrix and its block
elimination, are unchanged), and the values agree with generic AD's to rounding
(``tests/test_jacobians.py``: 1e-12 relative on every model).
"""

from __future__ import annotations

import casadi as ca

from ..model.paths import pairwise_sum, path_derivatives
from ..model.problem import Problem, as_list


def _muscle_local(muscle, n_s: int):
    """(s, sd, e, L, V) -> (F, dF/ds, F_L, F_V, r, dr/ds, dr/dsd, dr/de, r_L, r_V) of one muscle."""
    s, sd = ca.SX.sym("s", n_s), ca.SX.sym("sd", n_s)
    e, L, V = ca.SX.sym("e"), ca.SX.sym("L"), ca.SX.sym("V")
    F = muscle.force(as_list(s), L, V)
    r = ca.vertcat(*muscle.residual(as_list(s), as_list(sd), e, L, V))
    outs = [F, ca.jacobian(F, s), ca.jacobian(F, L), ca.jacobian(F, V),
            r, ca.jacobian(r, s), ca.jacobian(r, sd), ca.jacobian(r, e), ca.jacobian(r, L), ca.jacobian(r, V)]
    return ca.Function("muscle", [s, sd, e, L, V], outs)


class _Entries:
    """A sparse matrix under construction: (row, col) -> expression, contributions summed."""

    def __init__(self, nrow: int, ncol: int):
        self.nrow, self.ncol, self.terms = nrow, ncol, {}

    def add(self, i: int, j: int, value):
        if isinstance(value, ca.SX) and value.is_zero():
            return
        if isinstance(value, (int, float)) and value == 0:
            return
        self.terms.setdefault((i, j), []).append(value)

    def add_matrix(self, row0: int, col0: int, M):
        """Every structural non-zero of SX matrix ``M`` at (row0, col0)."""
        M = ca.SX(M)
        colind, rows = M.sparsity().get_ccs()
        nz = M.nonzeros()
        for j in range(M.size2()):
            for k in range(colind[j], colind[j + 1]):
                self.add(row0 + rows[k], col0 + j, nz[k])

    def matrix(self, pattern: ca.Sparsity) -> ca.SX:
        """The entries in ``pattern`` (a structural non-zero outside it is a bug: raised)."""
        rows, cols, vals = [], [], []
        for (i, j), parts in self.terms.items():
            rows.append(i)
            cols.append(j)
            vals.append(pairwise_sum(parts))
        M = ca.SX.triplet(rows, cols, ca.vertcat(*vals) if vals else ca.SX(0, 1), self.nrow, self.ncol)
        allowed = set(zip(*pattern.get_triplet()))
        outside = [ij for ij in zip(rows, cols) if ij not in allowed]
        if outside:
            raise AssertionError(f"structured Jacobian has an entry at {outside[0]} where the "
                                 f"residual does not depend on that variable")
        return ca.project(M, pattern)


def structured_implicit(problem: Problem, x, xdot, u, paths=None, patterns=None, jacobians=True,
                        skeleton=None):
    """(f, {"df_dx", "df_dxdot", "df_du"}) of ``problem``'s implicit form at SX symbols
    x, xdot, u (see module docstring); (f, None) without ``jacobians`` (then ``paths``
    need no Hessians).

    ``paths``: muscle index -> :class:`~formulations.model.paths.PathDerivatives` to use instead
    of the muscle's own (symbols filled by a compiled table,
    :meth:`formulations.kernels.path_tables.PathTable.symbols`); f then no longer shows its
    dependence on q through those paths, so ``patterns`` (the form's own
    ``{"df_dx", "df_dxdot", "df_du"}`` sparsity) must be given with them. ``skeleton``:
    a callable (q, qd, qdd) -> (ID, dID/dq, dID/dqd, M) to use instead of the skeleton's
    own analytic derivatives (values filled by a compiled loop,
    :mod:`formulations.kernels.rnea_pairs`; also needs ``patterns``)."""
    if (paths or skeleton is not None) and patterns is None:
        raise ValueError("structured_implicit: paths= and skeleton= need patterns= (the "
                         "sparsity of the form built without them)")
    paths = paths or {}
    n, m = problem.n_dof, problem.n_muscles
    nx = problem.n_states
    q, qd, ms = problem.split(x)
    qdot, qdd, msd = problem.split(xdot)
    slices = problem.muscle_state_slices()
    Jx, Jxd, Ju = _Entries(nx, nx), _Entries(nx, nx), _Entries(nx, m)

    # the skeleton: analytic RNEA derivatives where the tree has them, else AD of its
    # dynamics alone; the passive torques by AD of those alone
    tau_p = (ca.vertcat(*problem.passive_torque(q, qd)) if problem.passive_torque is not None
             else ca.SX.zeros(n))
    skel = problem.skeleton
    if jacobians and skeleton is not None:
        dyn, Dq, Dqd, M = skeleton(q, qd, qdd)
    elif jacobians and getattr(skel, "has_analytic_derivatives", False):
        dyn, Dq, Dqd, M = skel.inverse_dynamics_derivatives(q, qd, qdd)
    else:
        ID = getattr(skel, "inverse_dynamics", None)
        dyn = ID(q, qd, qdd) if ID is not None else skel.mass_matrix(q) @ qdd + skel.bias(q, qd)
        if jacobians:
            Dq, Dqd, M = ca.jacobian(dyn, q), ca.jacobian(dyn, qd), ca.jacobian(dyn, qdd)
    if jacobians:
        Jx.add_matrix(n, 0, Dq - ca.jacobian(tau_p, q))
        Jx.add_matrix(n, n, Dqd - ca.jacobian(tau_p, qd))
        Jxd.add_matrix(n, n, M)
        for i in range(n):  # qdot - qd
            Jx.add(i, n + i, -1.0)
            Jxd.add(i, i, 1.0)

    torque = [[] for _ in range(n)]  # -sum a F per coordinate, muscles in order
    muscle_rows = []
    row = 2 * n
    for k, (a, s, sd, sl) in enumerate(zip(problem.actuators, ms, msd, slices)):
        d = paths[k] if k in paths else path_derivatives(a.path, q, n, hessian=jacobians)
        cols = d.coordinates
        kc = len(cols)
        V = d.velocity(qd)
        F, F_s, F_L, F_V, r, r_s, r_sd, r_e, r_L, r_V = _muscle_local(a.muscle, s.shape[0])(
            s, sd, u[k], d.length, V)
        n_s = s.shape[0]
        for i, c in enumerate(cols):
            torque[c].append(d.arms[i] * F)
        muscle_rows.append(r)
        if not jacobians:
            continue
        Hqd = d.hessian_times(qd)
        # dF/dq_c over the spanned coordinates
        dF_dq = [F_L * d.gradient[i] + F_V * Hqd[i] for i in range(kc)]
        for i, c in enumerate(cols):  # rows of the torque: -(Da F + a dF/dq^T), -a F_V g^T, -a dF/ds
            for j, cj in enumerate(cols):
                Jx.add(n + c, cj, -(d.arm_jacobian[i][j] * F + d.arms[i] * dF_dq[j]))
                Jx.add(n + c, n + cj, -(d.arms[i] * (F_V * d.gradient[j])))
            for j in range(n_s):
                Jx.add(n + c, sl.start + j, -(d.arms[i] * F_s[j]))
        for i in range(n_s):  # the muscle's own rows
            for j, cj in enumerate(cols):
                Jx.add(row + i, cj, r_L[i] * d.gradient[j] + r_V[i] * Hqd[j])
                Jx.add(row + i, n + cj, r_V[i] * d.gradient[j])
        Jx.add_matrix(row, sl.start, r_s)
        Jxd.add_matrix(row, sl.start, r_sd)
        Ju.add_matrix(row, k, r_e)
        row += n_s

    # the torque as Problem.joint_torque sums it: muscles in order, then the passive part
    tau = ca.vertcat(*[sum(parts[1:], parts[0]) if parts else ca.SX(0) for parts in torque]) + tau_p
    f = ca.vertcat(qdot - qd, dyn - tau, *muscle_rows)
    if not jacobians:
        return f, None
    if patterns is None:
        patterns = {"df_dx": ca.jacobian_sparsity(f, x), "df_dxdot": ca.jacobian_sparsity(f, xdot),
                    "df_du": ca.jacobian_sparsity(f, u)}
    J = {"df_dx": Jx.matrix(patterns["df_dx"]), "df_dxdot": Jxd.matrix(patterns["df_dxdot"]),
         "df_du": Ju.matrix(patterns["df_du"])}
    return f, J

