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


def test_the_solver_axis_takes_the_gait_problem_and_the_hessian():
    """The solver study on paper 000's gait tracking NLP: one case per Hessian (L-BFGS cases
    end in /lbfgs and carry IPOPT's limited-memory option); FATROP's generic mode over the
    size limit is a skipped row naming it; the L-BFGS solve on the kick converges to the
    exact one's objective. A Hessian or problem the study does not know is refused by name."""
    from mskbench.bench.studies.solvers import SolverStudy

    with pytest.raises(ValueError, match="hessians=.*exact, limited-memory"):
        SolverStudy(hessians=("bfgs",))
    with pytest.raises(ValueError, match="problem='gait2d'.*gait2d_tracking"):
        SolverStudy("gait2d")
    gait = SolverStudy("gait2d_tracking", forms=("implicit",), schemes=("backward_euler",), sizes=(5,),
                       solvers=("fatrop",), compiles=("expand",), hessians=("exact", "limited-memory"),
                       generic_max_variables=100)
    rows = [r for batch, _ in gait.run(log=lambda *a: None) for r in batch]
    assert gait.n_cases == 2 and sorted(r.case_id for r in rows) == [
        "gait2d_tracking/implicit/backward_euler/N=5/data/fatrop/expand",
        "gait2d_tracking/implicit/backward_euler/N=5/data/fatrop/expand/lbfgs"]
    assert all(r.status == "skipped" and "generic mode" in r.message for r in rows)
    assert {r.params["ipopt_options"]["hessian_approximation"] for r in rows} == {"exact", "limited-memory"}
    kick = SolverStudy(forms=("explicit",), sizes=(10,), solvers=("ipopt",), compiles=("expand",), repeats=1,
                       hessians=("exact", "limited-memory"))
    rows = [r for batch, _ in kick.run(log=lambda *a: None) for r in batch]
    by = {(r.case_id.endswith("/lbfgs"), r.metric): r for r in rows}
    assert by[(False, "converged")].value == by[(True, "converged")].value == 1.0
    assert by[(True, "objective_rel_diff")].value < 1e-3  # against the exact Hessian's (the first)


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
