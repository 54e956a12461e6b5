"""The NLP solver axis (formulations.collocation.solvers, bench.solvers): every solver that
runs here solves the same NLP to the same optimum, compiled NLP functions give the same
solve as the interpreted ones, an unknown solver is refused naming the valid ones, and a
solver missing from the CasADi build is a recorded skip."""

import casadi as ca
import pytest

from mskbench.formulations.collocation import CollocationSolver, solvers
from mskbench.formulations.collocation.solvers import NLP_SOLVERS, NlpSolver, SolverUnavailable, available_solvers


def _kick(form="explicit"):
    from mskbench.formulations.ocp.kick_time_optimal import build, linear_guess

    ocp = build(form)
    return ocp, linear_guess(ocp)


def test_unknown_solver_is_refused_naming_the_valid_ones():
    ocp, _ = _kick()
    with pytest.raises(ValueError) as exc:
        CollocationSolver(ocp, "trapezoidal", 9, solver="knitro")
    msg = str(exc.value)
    assert "'knitro'" in msg and all(name in msg for name in NLP_SOLVERS)
    with pytest.raises(ValueError, match="compile mode 'fast'.*auto, none, expand, jit"):
        CollocationSolver(ocp, "trapezoidal", 9, compile="fast")


def test_a_solver_missing_from_the_build_is_unavailable_and_a_skipped_row(monkeypatch):
    """A registry entry whose plugin CasADi lacks (a real has_nlpsol check, not a mock of it)."""
    from mskbench.bench.studies.solvers import SolverStudy

    assert not ca.has_nlpsol("nosuchsolver")
    monkeypatch.setitem(NLP_SOLVERS, "nosuch", NlpSolver("nosuch", "nosuchsolver", "a solver this build lacks"))
    solvers.unavailable_reason.cache_clear()
    try:
        ocp, _ = _kick()
        with pytest.raises(SolverUnavailable, match="nosuch.*built without"):
            CollocationSolver(ocp, "trapezoidal", 9, solver="nosuch")
        study = SolverStudy(forms=("explicit",), sizes=(10,), solvers=("ipopt", "nosuch"), compiles=("expand",),
                            repeats=1)
        rows = [r for batch, _ in study.run(log=lambda *a: None) for r in batch]
    finally:
        solvers.unavailable_reason.cache_clear()
    by = {(r.params["solver"], r.metric): r for r in rows}
    assert by[("ipopt", "converged")].value == 1.0
    skipped = by[("nosuch", "converged")]
    assert skipped.status == "skipped" and "built without the 'nosuchsolver'" in skipped.message
    assert "nosuch" not in available_solvers()


def test_every_available_solver_and_compiled_functions_reach_the_same_optimum():
    """The explicit time-optimal kick on 10 grid points (107 variables): IPOPT-MUMPS,
    IPOPT-SPRAL and FATROP (generic mode) agree on t_f; the compiled NLP agrees with the
    expanded one to rounding and records its compile apart from the solve."""
    ocp, guess = _kick()
    ref = CollocationSolver(ocp, "trapezoidal", 9, compile="expand").solve(guess)
    assert ref.status == "ok" and ref.solver == "ipopt" and ref.compile == "expand"
    for name in available_solvers():
        res = CollocationSolver(ocp, "trapezoidal", 9, solver=name, compile="expand").solve(guess)
        assert res.status == "ok", (name, res.message)
        assert res.solver == name
        assert abs(res.tf - ref.tf) < 1e-6 * ref.tf, (name, res.tf, ref.tf)
    from mskbench.formulations.kernels.compiler import compiler_available

    if not compiler_available():
        pytest.skip("no C compiler: compile='jit' cannot run")
    cs = CollocationSolver(ocp, "trapezoidal", 9, compile="jit")
    jit = cs.solve(guess)
    assert jit.compile == "jit" and 0 < cs.compile_s <= cs.build_s
    assert jit.status == "ok" and jit.iterations == ref.iterations
    assert abs(jit.tf - ref.tf) < 1e-10
