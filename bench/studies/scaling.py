"""The scaling study: how a model's structure and kernel costs grow with its size.

For every problem of the study (the ``chain`` family at several sizes, MyoSuite's
models), one case ``scaling/<problem>`` records

- size: ``n_states``, ``n_dof``, ``n_muscles``;
- sparsity: non-zeros of df/dx, df/dxdot (the implicit form's Jacobians), of the Newton
  iteration matrix G = c df/dx + df/dxdot, of its sparse QR factors (V and R: the fill)
  and of the explicit form's dF/dx;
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

from formulations.catalog import cached_form, get_problem
from formulations.external import DataUnavailable
from formulations.kernels import form_kernels

from ..methods import overhead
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
                rows = measure(name, self.scenario, self.repeats, base)
                log(f"  {cid}: {len(rows)} values [{time.process_time() - start:.1f} s]")
                yield rows, {}
            except Exception as exc:  # a model that cannot be loaded or compiled is a result
                status = "skipped" if isinstance(exc, DataUnavailable) else "failed"
                msg = f"skipped: {exc}" if status == "skipped" else f"{type(exc).__name__}: {exc}"
                yield [ResultRow(metric="n_states", value=None, unit="1", status=status, message=msg,
                                 params={"scenario": self.scenario}, **base)], {}


def measure(name: str, scenario_name: str, repeats: int, base: dict) -> list[ResultRow]:
    """The structure and kernel costs of problem ``name`` as rows (see module docstring)."""
    problem = get_problem(name)
    scenario = problem.scenario(scenario_name)
    explicit, implicit = cached_form(name, "explicit"), cached_form(name, "implicit")
    kl = form_kernels(implicit)
    form_kernels(explicit)
    jac = kl["jacobians"]
    G = kl.iteration_pattern
    V, R, _, _ = G.qr_sparse()
    params = {"scenario": scenario_name, "repeats": repeats, "backend": "compiled"}
    values = [("n_states", problem.n_states, "1"), ("n_dof", problem.n_dof, "1"),
              ("n_muscles", problem.n_muscles, "1"),
              ("nnz_dfdx", jac.nnz_out(1), "1"), ("nnz_dfdxdot", jac.nnz_out(2), "1"),
              ("nnz_iteration_matrix", G.nnz(), "1"), ("nnz_qr_factors", V.nnz() + R.nnz(), "1")]
    values.append(("nnz_explicit_jacobian", explicit.jacobian.nnz_out(1), "1"))
    costs = overhead.kernel_costs(explicit, scenario, "compiled", repeats=repeats)
    values.append(("kernel_s_rhs", costs["rhs"], "s"))
    for solver in SOLVERS:
        c = overhead.kernel_costs(implicit, scenario, "compiled", linear_solver=solver, repeats=repeats)
        values += [(f"kernel_s_factor_{solver}", c["factorizations"], "s"),
                   (f"kernel_s_solve_{solver}", c["linear_solves"], "s")]
        if solver == SOLVERS[0]:
            values += [("kernel_s_residual", c["residual"], "s"), ("kernel_s_jacobians", c["jacobians"], "s")]
    return [ResultRow(metric=m, value=float(v), unit=u, status="ok", message="", params=params, **base)
            for m, v, u in values]
