"""The pair products of the analytic RNEA derivatives as a C loop.

:meth:`RigidBodyTree.inverse_dynamics_derivatives <formulations.skeletons.tree.RigidBodyTree.inverse_dynamics_derivatives>`
ends in one or two dot products of 6-vectors per pair of dofs on one branch
(:meth:`~formulations.skeletons.tree.RigidBodyTree.pair_products`): O(n^2) entries against
O(n) for everything before them. As straight-line code they were most of the Jacobian
kernel (myoarm, 38 dofs: 75 000 of its 130 000 instructions, and with them its machine
code past the 1 MB L2: removing them halved the kernel, 67.6 to 33.2 us, one process).
Here the per-dof vectors come out of the generated code
(:meth:`~formulations.skeletons.tree.RigidBodyTree.derivative_vectors`), a short loop over a
table of pairs forms the dots, and the rest of the kernel is generated on their values:

- stage 1 (generated, (x, xdot, u) -> V): per dof k the record [e, w, sd2, S, Y, Z] (36
  doubles), then per dof d [P, QT, S] (18), then ID (nv);
- pairs (this module's C): D, per ``later`` pair (d, k) dq = P_d.e_k + QT_d.w_k,
  dqd = P_d.sd2_k - QT_d.S_k, m = P_d.S_k; per ``earlier`` pair dq = S_d.Y_k, dqd = S_d.Z_k;
- stage 2 (generated, (x, xdot, u[, P], T) -> outputs, T = [ID, D] = V's tail): the tree's
  derivatives as matrices of T's elements (entries only where the symbolic products are
  structurally non-zero, armature on M's diagonal), through the couplings, into the
  Jacobians (:func:`formulations.forms.jacobians.structured_implicit`).

:func:`wrapper_source` writes the entry point that runs the stages in one call, with the
polynomial paths' tables (:mod:`formulations.kernels.path_tables`) first when there are any.
"""

from __future__ import annotations

import casadi as ca

from .library import delegated_metadata

#: Doubles per dof in stage 1's output: the k-side record, then the d-side one.
K_SIDE, D_SIDE = 36, 18
#: Trees with fewer pairs keep their pair products as generated code: splitting the kernel
#: in two stages costs about what the loop saves on small trees. Measured (Jacobian
#: kernels alone, one process, medians of three rounds of 7; paths tabled in both):
#: myohand (23 dofs, 209 pairs) 31.9 us as code, 34.1 with the loop; myolegs (28, 296)
#: 21.7 / 22.0; myoarm (38, 1124) 63.9 / 54.3.
MIN_PAIRS = 500


class PairTable:
    """The pair products of a hinge-and-slide ``tree`` (a RigidBodyTree)."""

    def __init__(self, tree):
        self.tree = tree
        self.nv = tree.nv
        self.later, self.earlier = tree.derivative_pairs()
        #: Length of D.
        self.size = 3 * len(self.later) + 2 * len(self.earlier)

    @property
    def stage1_size(self) -> int:
        """Length of V = [k-side records, d-side records, ID, D]."""
        return (K_SIDE + D_SIDE + 1) * self.nv + self.size

    def stage1_output(self, tau, vec):
        """V's first part, [k-side records, d-side records, ID], from
        :meth:`derivative_vectors`' (ID, vectors) (SX)."""
        k_side = [vec[name][k] for k in range(self.nv) for name in ("e", "w", "sd2", "S", "Y", "Z")]
        d_side = [vec[name][d] for d in range(self.nv) for name in ("P", "QT", "S")]
        return ca.vertcat(*k_side, *d_side, tau)

    def products(self, D, reference):
        """(dq, dqd, M) with D's elements (SX column of :attr:`size`), placed where
        ``reference`` (:meth:`pair_products`' SX matrices) is structurally non-zero."""
        nv = self.nv
        ref = [set(zip(*R.sparsity().get_triplet())) for R in reference]
        arm = self.tree.armatures
        dq, dqd, M = ca.SX(nv, nv), ca.SX(nv, nv), ca.SX(nv, nv)
        for i, (d, k) in enumerate(self.later):
            if (d, k) in ref[0]:
                dq[d, k] = D[3 * i]
            if (d, k) in ref[1]:
                dqd[d, k] = D[3 * i + 1]
            if (d, k) in ref[2]:
                M[d, k] = D[3 * i + 2] + (arm[d] if d == k else 0)
                if k != d:
                    M[k, d] = M[d, k]
        base = 3 * len(self.later)
        for i, (d, k) in enumerate(self.earlier):
            if (d, k) in ref[0]:
                dq[d, k] = D[base + 2 * i]
            if (d, k) in ref[1]:
                dqd[d, k] = D[base + 2 * i + 1]
        return dq, dqd, M

    def operations(self) -> dict:
        """Flops of one call (a dot of six: 6 multiplies, 5 adds)."""
        return {"flops": 11 * (5 * len(self.later) + 2 * len(self.earlier)) + 2 * len(self.later),
                "table_bytes": 8 * (len(self.later) + len(self.earlier))}

    def c_source(self, name: str) -> str:
        """C for ``static void <name>(const double* V)``: fills D (V's tail) from V's records."""
        nv = self.nv

        def ints(v):
            return ",".join(str(int(a)) for a in v) or "0"
        nl, ne = len(self.later), len(self.earlier)
        return f"""
/* the RNEA derivatives' pair products: {nl} + {ne} pairs of {nv} dofs (formulations/kernels/rnea_pairs.py) */
static const int {name}_ld[{max(nl, 1)}] = {{{ints(d for d, _ in self.later)}}};
static const int {name}_lk[{max(nl, 1)}] = {{{ints(k for _, k in self.later)}}};
static const int {name}_ed[{max(ne, 1)}] = {{{ints(d for d, _ in self.earlier)}}};
static const int {name}_ek[{max(ne, 1)}] = {{{ints(k for _, k in self.earlier)}}};
static double {name}_dot(const double* a, const double* b) {{
  double s = a[0] * b[0];
  for (int i = 1; i < 6; i++) s += a[i] * b[i];
  return s;
}}
static void {name}(double* V) {{
  const double* K = V;
  const double* Dd = V + {K_SIDE * nv};
  double* D = V + {(K_SIDE + D_SIDE + 1) * nv};
  for (int i = 0; i < {nl}; i++, D += 3) {{
    const double* p = Dd + {D_SIDE} * {name}_ld[i];
    const double* k = K + {K_SIDE} * {name}_lk[i];
    D[0] = {name}_dot(p, k) + {name}_dot(p + 6, k + 6);
    D[1] = {name}_dot(p, k + 12) - {name}_dot(p + 6, k + 18);
    D[2] = {name}_dot(p, k + 18);
  }}
  for (int i = 0; i < {ne}; i++, D += 2) {{
    const double* s = Dd + {D_SIDE} * {name}_ed[i] + 12;
    const double* k = K + {K_SIDE} * {name}_ek[i];
    D[0] = {name}_dot(s, k + 24);
    D[1] = {name}_dot(s, k + 30);
  }}
}}
"""


def wrapper_source(entry: str, stage1: str, stage2: str, pairs: PairTable, paths=None) -> str:
    """C for ``entry`` (CasADi's calling convention, inputs x, xdot, u; outputs and
    metadata ``stage2``'s): the path tables into P (when ``paths``), ``stage1`` into V,
    the pair products into V's tail, then ``stage2`` on (x, xdot, u[, P], V's tail)."""
    n_p = paths.size + 1 if paths is not None else 0
    tail = (K_SIDE + D_SIDE) * pairs.nv
    extra = n_p + pairs.stage1_size
    last = 4 if paths is not None else 3
    src = paths.c_source(f"{entry}_paths") if paths is not None else ""
    src += pairs.c_source(f"{entry}_pairs")
    call_paths = f"  {entry}_paths(arg[0], P);\n  arg[3] = P;\n" if paths is not None else ""
    return src + f"""
static void {entry}_sizes(casadi_int* sz_arg, casadi_int* sz_res, casadi_int* sz_iw, casadi_int* sz_w) {{
  casadi_int a, r, i, w;
  {stage1}_work(sz_arg, sz_res, sz_iw, sz_w);
  {stage2}_work(&a, &r, &i, &w);
  if (a > *sz_arg) *sz_arg = a;
  if (r > *sz_res) *sz_res = r;
  if (i > *sz_iw) *sz_iw = i;
  if (w > *sz_w) *sz_w = w;
}}
static casadi_int {entry}_offset = -1;  /* the stages' work vector: P and V follow it */
CASADI_SYMBOL_EXPORT int {entry}(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem) {{
  if ({entry}_offset < 0) {{
    casadi_int sz_arg, sz_res, sz_iw, sz_w;
    {entry}_sizes(&sz_arg, &sz_res, &sz_iw, &sz_w);
    {entry}_offset = sz_w;
  }}
  casadi_real* P = w + {entry}_offset;
  casadi_real* V = P + {n_p};
  casadi_real* saved = res[0];
  res[0] = V;
  int flag = {stage1}(arg, res, iw, w, mem);
  res[0] = saved;
  if (flag) return flag;
  {entry}_pairs(V);
{call_paths}  arg[{last}] = V + {tail};
  return {stage2}(arg, res, iw, w, mem);
}}
{delegated_metadata(entry, stage2, 3, also=(stage1,))}CASADI_SYMBOL_EXPORT int {entry}_work(casadi_int *sz_arg, casadi_int* sz_res, casadi_int *sz_iw, casadi_int *sz_w) {{
  {entry}_sizes(sz_arg, sz_res, sz_iw, sz_w);
  *sz_w += {extra};
  return 0;
}}
"""
