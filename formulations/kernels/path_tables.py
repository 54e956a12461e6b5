"""The polynomial muscle paths of a problem as one table-driven C function.

CasADi's code generator writes a path's length, gradient and Hessian
(:class:`~formulations.model.paths.PolynomialPath`) as straight-line code: every coefficient an
immediate, every product and sum its own instructions. On the full-size models that code
is most of the Jacobian kernel (myolegs: 134 000 of its 198 000 instructions) and runs at
the rate instructions can be fetched, not at the rate the CPU can multiply
(:mod:`bench.methods.roofline`). The same numbers are a few dense dot products: each row
of L, g_c and H_cd is a constant coefficient vector times the muscle's monomials. This
module lays those out as tables and writes one small C function that walks them:

- the scaled coordinates z_c = (q_c - centre_c) / half_width_c of every tabled muscle;
- its monomials, each from a lower one by one multiplication (the same products, in the
  same order, as :meth:`PolynomialPath._monomials`, so they are bit for bit the same);
- its rows (L, then g_c, then H_cd for c <= d) in blocks of four of equal length, the
  coefficients of a block interleaved so that one pass over the monomials updates four
  sums at once (independent lanes: the compiler vectorises them without reassociating
  any sum, so the result does not depend on the instruction set). Each row's sum runs in
  monomial order; values differ from the pairwise sums of the symbolic code at rounding.

The outputs are packed per muscle as ``[L, g_0..g_k-1, H_00, H_01, .., H_0k-1, H_11, ..]``
(the upper triangle, rows structurally zero left out). :meth:`PathTable.symbols` gives the
:class:`~formulations.model.paths.PathDerivatives` of each tabled muscle in terms of a symbol P
of that layout, so the rest of the implicit form (:mod:`formulations.forms.jacobians`) is built
on P instead of on the polynomials; :meth:`PathTable.c_source` writes the C that fills P
from q and a wrapper with CasADi's calling convention that computes P and calls the
generated code (:mod:`formulations.kernels.library`, :class:`~formulations.kernels.library.CKernel`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .library import delegated_metadata
from ..model.paths import PathDerivatives

#: Rows computed together (one vector of four doubles: AVX; SSE2 does it in two halves).
LANES = 4


def tabled_polynomial(path):
    """The :class:`PolynomialPath` of ``path`` if the table can stand in for it, else None
    (a path with moment arms of its own, or one spanning no coordinate)."""
    poly = getattr(path, "polynomial", None)
    if poly is None or getattr(path, "moment_arms", None) is not None or not poly.coordinates:
        return None
    return poly


def _upper(k):
    return [(i, j) for i in range(k) for j in range(i, k)]


def _row_order(k, hessian):
    """The rows of a path in k coordinates, in the order they are packed."""
    return ["L"] + [("g", i) for i in range(k)] + ([("H", i, j) for i, j in _upper(k)] if hessian else [])


@dataclass
class _Muscle:
    index: int          # which of the problem's muscles
    coordinates: tuple
    centre: tuple
    half_width: tuple
    monomials: list     # exponent tuples, graded order, the constant first
    rows: list          # (name, dense coefficient vector over a prefix of monomials)
    offset: int = 0     # where its values start in P
    slots: dict = field(default_factory=dict)  # row name -> index in P


class PathTable:
    """Tables for the polynomial paths among ``paths`` (a problem's, in muscle order).

    Parameters
    ----------
    paths : sequence of MusclePath
    hessian : bool
        Also the second derivatives (the Jacobians need them; the residual does not).
    min_shared : int
        Table only the paths whose shape (set of monomials) at least this many paths
        share; the others stay straight-line code. A batch of one path leaves three lanes
        idle: DAS3's 138 sparse fits come in 102 shapes, and tabling them all made its
        Jacobian kernel dearer (22.7 against 18.8 us, one process, medians of 7), while
        MyoSuite's fits (complete polynomials, 5-13 shapes) gain.
    """

    def __init__(self, paths, hessian: bool = True, min_shared: int = 2):
        self.hessian = hessian
        self.muscles = []
        candidates = [self._muscle(index, poly) for index, poly in
                      ((i, tabled_polynomial(path)) for i, path in enumerate(paths)) if poly is not None]
        shared = {}
        for m in candidates:
            shared[tuple(m.monomials)] = shared.get(tuple(m.monomials), 0) + 1
        offset = 0
        for m in candidates:
            if shared[tuple(m.monomials)] < min_shared:
                continue
            m.offset = offset
            m.slots = {name: offset + r for r, (name, _) in enumerate(m.rows)}
            offset += len(m.rows)
            self.muscles.append(m)
        #: Length of P.
        self.size = offset

    def __bool__(self):
        return bool(self.muscles)

    @property
    def tabled(self) -> tuple:
        """Indices of the muscles whose paths are in the table."""
        return tuple(m.index for m in self.muscles)

    def _muscle(self, index, poly) -> _Muscle:
        value, grad, hess = poly._tables
        k = len(poly.coordinates)
        coefs_of = {"L": value, **{("g", i): grad[i] for i in range(k)},
                    **{("H", i, j): hess[i][j] for i, j in _upper(k)}}
        named = [(name, {e: c for e, c in coefs_of[name].items() if c != 0.0})
                 for name in _row_order(k, self.hessian)]
        named = [(name, coefs) for name, coefs in named if coefs]  # structurally zero: left out
        # every monomial of the polynomial and every one a row uses, and the chain each is
        # built along (the lower monomial by the first coordinate it contains, as
        # PolynomialPath._monomials builds them); paths with the same set share a shape
        needed = {(0,) * k}
        for e in [tuple(int(p) for p in e) for e in poly.exponents] + [e for _, c in named for e in c]:
            while any(e) and e not in needed:
                needed.add(e)
                c = next(i for i, p in enumerate(e) if p)
                e = tuple(p - (i == c) for i, p in enumerate(e))
        monomials = sorted(needed, key=lambda e: (sum(e), tuple(-p for p in e)))
        where = {e: i for i, e in enumerate(monomials)}
        rows = []
        for name, coefs in named:
            v = np.zeros(max(where[e] for e in coefs) + 1)
            for e, c in coefs.items():
                v[where[e]] = c
            rows.append((name, v))
        return _Muscle(index, tuple(poly.coordinates), tuple(poly.centre), tuple(poly.half_width),
                       monomials, rows)

    # -- the symbolic side --------------------------------------------------------------
    def symbols(self, P) -> dict:
        """Muscle index -> :class:`PathDerivatives` whose entries are elements of ``P``
        (an SX column of :attr:`size`); rows left out are 0."""
        out = {}
        for m in self.muscles:
            k = len(m.coordinates)

            def entry(name, m=m):
                slot = m.slots.get(name)
                return P[slot] if slot is not None else ca.SX(0)
            g = [entry(("g", i)) for i in range(k)]
            H = None
            if self.hessian:
                H = [[entry(("H", min(i, j), max(i, j))) for j in range(k)] for i in range(k)]
            out[m.index] = PathDerivatives(m.coordinates, entry("L"), g, H, [-gi for gi in g],
                                           [[-h for h in row] for row in H] if H is not None else None)
        return out

    # -- the C side -----------------------------------------------------------------------
    def _layout(self):
        """The flat tables: muscles grouped by shape (same monomials), LANES per batch."""
        shapes = {}
        for m in self.muscles:
            shapes.setdefault(tuple(m.monomials), []).append(m)
        t = {key: [] for key in ("s_k", "s_n", "s_off", "parent", "var", "b_shape", "b_rows",
                                 "z_q", "z_c", "z_w", "r_len", "r_out", "coef")}
        for monomials, group in shapes.items():
            k = len(monomials[0])
            where = {e: i for i, e in enumerate(monomials)}
            t["s_k"].append(k)
            t["s_n"].append(len(monomials))
            t["s_off"].append(len(t["parent"]))
            for e in monomials:
                if not any(e):
                    t["parent"].append(-1)
                    t["var"].append(0)
                    continue
                c = next(i for i, p in enumerate(e) if p)
                t["parent"].append(where[tuple(p - (i == c) for i, p in enumerate(e))])
                t["var"].append(c)
            for b in range(0, len(group), LANES):
                batch = group[b:b + LANES]
                names = [name for name in _row_order(k, self.hessian)
                         if any(name in mu.slots for mu in batch)]
                t["b_shape"].append(len(t["s_k"]) - 1)
                t["b_rows"].append(len(names))
                for i in range(k):  # lanes without a muscle: z = 0, coefficients 0
                    for lane in range(LANES):
                        mu = batch[lane] if lane < len(batch) else None
                        t["z_q"].append(mu.coordinates[i] if mu else 0)
                        t["z_c"].append(mu.centre[i] if mu else 0.0)
                        t["z_w"].append(mu.half_width[i] if mu else 1.0)
                rows = [{name: v for name, v in mu.rows} for mu in batch]
                for name in names:
                    n = max(r[name].size for r in rows if name in r)
                    block = np.zeros((n, LANES))
                    outs = [self.size] * LANES  # lanes without this row write to the spare slot
                    for lane, (mu, r) in enumerate(zip(batch, rows)):
                        if name in r:
                            block[:r[name].size, lane] = r[name]
                            outs[lane] = mu.slots[name]
                    t["r_len"].append(n)
                    t["r_out"].extend(outs)
                    t["coef"].extend(block.ravel())
        return t

    def operations(self) -> dict:
        """What one call of the C function executes, every lane counted (idle ones too):
        ``flops`` (z: a subtraction and a division per lane; a multiplication per monomial
        and lane; a multiply and an add per coefficient; three adds to join a row's four
        partial sums), and ``table_bytes``, the tables it reads."""
        t = self._layout()
        z = 2 * len(t["z_q"])
        mono = LANES * sum(t["s_n"][s] - 1 for s in t["b_shape"])
        rows = 2 * len(t["coef"]) + 3 * LANES * len(t["r_len"])
        table = 8 * (len(t["coef"]) + 2 * len(t["z_q"])) + 4 * sum(len(t[k]) for k in ("z_q", "r_len", "r_out", "parent", "var"))
        return {"flops": z + mono + rows, "table_bytes": table}

    def c_source(self, name: str) -> str:
        """C for ``static void <name>(const double* q, double* P)``: P (:attr:`size` + 1
        doubles, the last a spare) from q."""
        t = self._layout()

        def table(ctype, key, values=None, fmt=None):
            v = t[key] if values is None else values
            body = ",".join((fmt or str)(a) for a in v) or "0"
            align = " __attribute__((aligned(32)))" if key == "coef" else ""
            return f"static const {ctype} {name}_{key}[{max(len(v), 1)}]{align} = {{{body}}};"
        real = lambda a: repr(float(a))  # noqa: E731 (shortest repr: the double exactly)
        k_max, n_max = max(t["s_k"], default=1), max(t["s_n"], default=1)
        lines = [
            f"/* {len(self.muscles)} polynomial paths in {len(t['s_k'])} shapes, {len(t['b_shape'])} "
            f"batches of {LANES}, {len(t['r_len'])} rows (formulations/kernels/path_tables.py) */",
            f"typedef double {name}_v4 __attribute__((vector_size(32)));",
            *(table("int", key) for key in ("s_k", "s_n", "s_off", "parent", "var", "b_shape",
                                             "b_rows", "z_q", "r_len", "r_out")),
            table("double", "z_c", fmt=real), table("double", "z_w", fmt=real),
            table("double", "coef", fmt=real),
            f"static void {name}(const double* q, double* P) {{",
            f"  {name}_v4 z[{k_max}], m[{n_max}];",
            f"  const {name}_v4* c = (const {name}_v4*){name}_coef;",
            "  int r = 0, zi = 0;",
            f"  for (int b = 0; b < {len(t['b_shape'])}; b++) {{",
            f"    const int s = {name}_b_shape[b], k = {name}_s_k[s], nm = {name}_s_n[s];",
            f"    const int* parent = {name}_parent + {name}_s_off[s];",
            f"    const int* var = {name}_var + {name}_s_off[s];",
            "    for (int i = 0; i < k; i++, zi += 4)",
            "      for (int l = 0; l < 4; l++)",
            f"        z[i][l] = (q[{name}_z_q[zi + l]] - {name}_z_c[zi + l]) / {name}_z_w[zi + l];",
            f"    m[0] = ({name}_v4){{1.0, 1.0, 1.0, 1.0}};",
            "    for (int j = 1; j < nm; j++) m[j] = m[parent[j]] * z[var[j]];",
            f"    for (int e = 0; e < {name}_b_rows[b]; e++, r++) {{",
            f"      const int n = {name}_r_len[r];",
            f"      {name}_v4 s0 = {{0.0, 0.0, 0.0, 0.0}}, s1 = s0, s2 = s0, s3 = s0;",
            "      int j = 0;",
            "      for (; j + 4 <= n; j += 4) {",
            "        s0 += c[j] * m[j]; s1 += c[j + 1] * m[j + 1];",
            "        s2 += c[j + 2] * m[j + 2]; s3 += c[j + 3] * m[j + 3];",
            "      }",
            "      for (; j < n; j++) s0 += c[j] * m[j];",
            "      c += n;",
            f"      const {name}_v4 a = (s0 + s1) + (s2 + s3);",
            f"      const int* o = {name}_r_out + 4 * r;",
            "      P[o[0]] = a[0]; P[o[1]] = a[1]; P[o[2]] = a[2]; P[o[3]] = a[3];",
            "    }",
            "  }",
            "}",
        ]
        assert LANES == 4  # the C above is written for four lanes
        return "\n".join(lines) + "\n"

    def wrapper_source(self, entry: str, core: str, n_in: int) -> str:
        """C for ``entry``, a function with CasADi's calling convention and the inputs of
        ``core`` but its last (P): it fills P from q = its first input (the first n_dof
        entries of x) and calls ``core``. The CasADi metadata functions (sizes, sparsity,
        names, reference counting) are ``core``'s, less the last input, with P and the
        table's scratch added to the work vector."""
        paths = f"{entry}_paths"
        extra = self.size + 1
        return self.c_source(paths) + f"""
static casadi_int {entry}_offset = -1;  /* the core's work vector: P follows it */
CASADI_SYMBOL_EXPORT int {entry}(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem) {{
  if ({entry}_offset < 0) {{
    casadi_int sz_arg, sz_res, sz_iw, sz_w;
    {core}_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
    {entry}_offset = sz_w;
  }}
  casadi_real* P = w + {entry}_offset;
  {paths}(arg[0], P);
  arg[{n_in}] = P;
  return {core}(arg, res, iw, w, mem);
}}
{delegated_metadata(entry, core, n_in)}CASADI_SYMBOL_EXPORT int {entry}_work(casadi_int *sz_arg, casadi_int* sz_res, casadi_int *sz_iw, casadi_int *sz_w) {{
  {core}_work(sz_arg, sz_res, sz_iw, sz_w);
  *sz_w += {extra};
  return 0;
}}
"""
