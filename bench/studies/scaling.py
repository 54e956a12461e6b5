"""The scaling study: how a model's structure and kernel costs grow with its size.

For every problem of the study (the ``chain`` family at several sizes, MyoSuite's
models), one case ``scaling/<problem>`` records

- size: ``n_states``, ``n_dof``, ``n_muscles``;
- sparsity: non-zeros of df/dx, df/dxdot (the implicit form's Jacobians), of the Newton
  iteration matrix G = c df/dx + df/dxdot, of its sparse QR factors (V and R: the fill)
  and of the explicit form's dF/dx;
- the implicit kernels' operations counted, GFLOP/s achieved beside this machine's measured
  peaks, their machine code and what bounds them (:mod:`bench.methods.roofline`); with
  ``compare_ad`` the same for the kernels of CasADi's AD of the whole residual, side by
  side, and the structured kernels' costs with the polynomial paths as straight-line code
  instead of tables (``*_code``, :mod:`formulations.kernels.path_tables`); for an MJCF model, MuJoCo's own ``mj_step`` split by its timers
  (:func:`bench.methods.overhead.mujoco_step_split`), in the same run;
- kernel costs, each alone on the compiled backend at the scenario's initial state
  (:func:`bench.methods.overhead.kernel_costs`, medians of ``repeats`` samples): the
  explicit right-hand side; the implicit residual and its Jacobians; and the factorisation
  and solve of G by **each** linear solver, dense LU (LAPACK), sparse QR (CasADi's) and
  block elimination of the muscle states (:mod:`bench.methods.schur`): the dense-vs-sparse
  crossover is read off these, measured, not assumed.

The step-size sweeps of the same problems (in the same suite) give each method's cost
per step, max stable step and CPU per simulated second at 1 and 0.1 deg; the report
(:mod:`reports.scaling`) joins both: log-log slopes of cost against states, the
crossover, the plots.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from mskbench.formulations.catalog import cached_form, get_problem
from mskbench.formulations.support.external import DataUnavailable
from mskbench.formulations.forms.builders import build_implicit
from mskbench.formulations.kernels.library import form_kernels

from ..methods import overhead, roofline
from ..results.store import ResultRow
from .base import MultiProblemStudy

#: The linear solvers whose costs are measured.
SOLVERS = ("dense", "sparse", "schur")


@dataclass(frozen=True)
class ScalingStudy(MultiProblemStudy):
    """Structure and kernel costs of ``problems`` (see module docstring)."""

    kind = "scaling"  # its rows are of kind study:scaling
    problems: tuple
    scenario: str = "ramp_short"
    repeats: int = 5
    #: Also build, compile and time the implicit kernels by CasADi's AD of the whole residual
    #: (``build_implicit(..., "ad")``), beside the structured ones: minutes of compiling on
    #: full-size models, so the nightly suite's study does it, the quick one does not.
    compare_ad: bool = False
    #: ``mskbench run --method`` keeps it: every method's cost per step is read against it.
    with_every_method = True

    @property
    def n_cases(self) -> int:
        return len(self.problems)

    @property
    def title(self) -> str:
        return f"scaling: structure and kernel costs of {', '.join(self.problems)}"

    def run(self, data_dir=None, cache_dir=None, log=print):
        for name in self.problems:
            cid = f"scaling/{name}"
            base = dict(case_id=cid, problem=name, form="explicit+implicit", method="scaling")
            start = time.process_time()
            try:
                rows = measure(name, self.scenario, self.repeats, base, compare_ad=self.compare_ad)
                log(f"  {cid}: {len(rows)} values [{time.process_time() - start:.1f} s]")
                yield rows, {}
            except Exception as exc:  # a model that cannot be loaded or compiled is a result
                status = "skipped" if isinstance(exc, DataUnavailable) else "failed"
                msg = f"skipped: {exc}" if status == "skipped" else f"{type(exc).__name__}: {exc}"
                yield [ResultRow(metric="n_states", value=None, unit="1", status=status, message=msg,
                                 params={"scenario": self.scenario}, **base)], {}


def measure(name: str, scenario_name: str, repeats: int, base: dict, compare_ad: bool = False) -> list[ResultRow]:
    """The structure and kernel costs of problem ``name`` as rows (see module docstring)."""
    problem = get_problem(name)
    scenario = problem.scenario(scenario_name)
    explicit, implicit = cached_form(name, "explicit"), cached_form(name, "implicit")
    kl = form_kernels(implicit)
    form_kernels(explicit)
    jac = kl["jacobians"]
    G = kl.iteration_pattern
    V, R, _, _ = G.qr_sparse()
    params = {"scenario": scenario_name, "repeats": repeats, "backend": "compiled",
              "flags": " ".join(kl.flags)}
    values = [("n_states", problem.n_states, "1", ""), ("n_dof", problem.n_dof, "1", ""),
              ("n_muscles", problem.n_muscles, "1", ""),
              ("nnz_dfdx", jac.nnz_out(1), "1", ""), ("nnz_dfdxdot", jac.nnz_out(2), "1", ""),
              ("nnz_iteration_matrix", G.nnz(), "1", ""), ("nnz_qr_factors", V.nnz() + R.nnz(), "1", "")]
    values.append(("nnz_explicit_jacobian", explicit.jacobian.nnz_out(1), "1", ""))
    costs = overhead.kernel_costs(explicit, scenario, "compiled", repeats=repeats)
    values.append(("kernel_s_rhs", costs["rhs"], "s", ""))
    for solver in SOLVERS:
        c = overhead.kernel_costs(implicit, scenario, "compiled", linear_solver=solver, repeats=repeats)
        values += [(f"kernel_s_factor_{solver}", c["factorizations"], "s", ""),
                   (f"kernel_s_solve_{solver}", c["linear_solves"], "s", "")]
        if solver == SOLVERS[0]:
            values += [("kernel_s_residual", c["residual"], "s", ""), ("kernel_s_jacobians", c["jacobians"], "s", "")]
            values += _roofline_rows(implicit, kl, c, "")
    peak = roofline.machine_peak()
    values += [("peak_scalar_gflops", peak["scalar_gflops"], "GFLOP/s", ""),
               ("peak_vector_gflops", peak["vector_gflops"], "GFLOP/s", ""),
               ("memory_read_gbs", peak["memory_read_gbs"], "GB/s", "")]
    if compare_ad:
        ad = build_implicit(problem, "ad")
        kl_ad = form_kernels(ad)
        c = overhead.kernel_costs(ad, scenario, "compiled", linear_solver="dense", repeats=repeats)
        values += [("kernel_s_residual_ad", c["residual"], "s", ""), ("kernel_s_jacobians_ad", c["jacobians"], "s", "")]
        values += _roofline_rows(ad, kl_ad, c, "_ad")
        if implicit.uses_tables:
            code = build_implicit(problem, tables=False)
            form_kernels(code)
            c = overhead.kernel_costs(code, scenario, "compiled", linear_solver="dense", repeats=repeats)
            values += [("kernel_s_residual_code", c["residual"], "s", ""),
                       ("kernel_s_jacobians_code", c["jacobians"], "s", "")]
    if getattr(problem, "tendon_ids", None):  # an MJCF model: MuJoCo's own step, split by its timers
        split = overhead.mujoco_step_split(cached_form(name, "mujoco", "native"), scenario, repeats=repeats)
        values += [(f"mj_s_{k}", v, "s", "") for k, v in split.items()]
    return [ResultRow(metric=m, value=float(v), unit=u, status="ok", message=msg, params=params, **base)
            for m, v, u, msg in values]


def _roofline_rows(implicit, kl, costs: dict, suffix: str) -> list:
    """Operations, GFLOP/s, share of the scalar peak, code bytes and bound of the residual
    and Jacobian kernels (:func:`bench.methods.roofline.roofline`); a kernel with path
    tables is counted as its generated stages plus the tables' and loops' executed operations."""
    tabled = implicit.tabled_kernels() if hasattr(implicit, "tabled_kernels") else {}
    fns = {k: tabled[k].generated[-1] if k in tabled else getattr(implicit, k) for k in ("jacobians", "residual")}
    extra, ops = {}, {}
    for k, fn in fns.items():
        ops[k] = roofline.count_operations(fn)["instructions"]
        extra[k] = dict(tabled[k].operations) if k in tabled else {}
        for stage in (tabled[k].generated[:-1] if k in tabled else ()):  # earlier generated stages
            counted = roofline.count_operations(stage)
            extra[k]["flops"] = extra[k].get("flops", 0) + counted["flops"]
            ops[k] += counted["instructions"]
    text = roofline.text_bytes(kl.library.path)
    out = []
    for k, fn in fns.items():
        r = roofline.roofline(fn, costs[k], text * ops[k] / max(sum(ops.values()), 1),
                              kl[k].work_doubles, extra=extra[k])
        own = tabled[k].operations.get("flops", 0) if k in tabled else 0
        tables = (f"; tables {r['table_bytes'] / 1e3:.0f} kB, {own / max(r['flops'], 1) * 100:.0f} % "
                  f"of the flops in their loops" if k in tabled else "")
        why = (f"{r['bound']}: {r['gflops']:.2f} GFLOP/s, {100 * r['peak_share']:.0f} % of the scalar peak; "
               f"{r['code_bytes'] / 1e6:.2f} MB of machine code per call at {r['code_gbs']:.1f} GB/s; "
               f"work vector {r['work_bytes'] / 1e3:.0f} kB{tables}")
        out += [(f"flops_{k}{suffix}", r["flops"], "1", ""), (f"transcendental_{k}{suffix}", r["transcendental"], "1", ""),
                (f"gflops_{k}{suffix}", r["gflops"], "GFLOP/s", why),
                (f"code_bytes_{k}{suffix}", r["code_bytes"], "B", "")]
    return out
