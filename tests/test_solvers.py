"""The NLP solver axis (formulations.collocation.solvers, bench.solvers): every solver that
runs here solves the same NLP to the same optimum, compiled NLP functions give the same
solve as the interpreted ones, an unknown solver is refused naming the valid ones, and a
solver missing from the CasADi build is a recorded skip."""

import casadi as ca
import pytest
from mskbench.formulations.collocation import CollocationSolver, solvers
from mskbench.formulations.collocation.solvers import (
    NLP_SOLVERS,
    NlpSolver,
    SolverUnavailable,
    available_solvers,
)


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
    msgs = {r.case_id.endswith("/lbfgs"): r.message for r in rows if r.status == "skipped"}
    assert len(msgs) == 2 and "generic mode" in msgs[False] and "no limited-memory Hessian" in msgs[True]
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
        if NLP_SOLVERS[name].layout == "stages":  # one-step schemes only: its own test below
            continue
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


def _periodic_tracking(form: str):
    """A nonlinear pendulum-like problem with what the gait NLP has: a boundary coupling the
    ends (periodic with a shift), time-varying data, a path constraint, bounds."""
    import numpy as np
    from mskbench.formulations.collocation import OptimalControlProblem

    x, xd, u, p = ca.MX.sym("x", 2), ca.MX.sym("xd", 2), ca.MX.sym("u"), ca.MX.sym("p", 1)
    rhs = ca.vertcat(x[1], u - ca.sin(x[0]) - 0.1 * x[1])
    dyn = (ca.Function("f", [x, u, p], [rhs]) if form == "explicit"
           else ca.Function("f", [x, xd, u, p], [xd - rhs]))
    x0, x1 = ca.MX.sym("x0", 2), ca.MX.sym("x1", 2)
    return OptimalControlProblem(
        "periodic_tracking", form, ("angle", "velocity"), ("torque",), dyn,
        ca.Function("L", [x, u, p], [(x[0] - p[0]) ** 2 + 0.01 * u ** 2]), 0.0, 2.0,
        state_lower=[-3, -5], state_upper=[3, 5], control_lower=[-2], control_upper=[2],
        path=ca.Function("g", [x, u, p], [x[1] + u]), path_lower=[-4], path_upper=[4],
        boundary=ca.Function("b", [x0, x1], [x1 - x0 - ca.DM([0.3, 0.0])]),
        data=lambda t: np.sin(np.pi * np.asarray(t))[None, :], n_data=1)


@pytest.mark.parametrize("form", ["explicit", "implicit"])
@pytest.mark.parametrize("scheme", ["backward_euler", "midpoint"])
def test_fatrop_on_the_stage_ordered_transcription_reaches_ipopts_optimum(scheme, form):
    """FATROP with CasADi's structure detection on the stage-ordered NLP (explicit gaps, the
    boundary carried by copied states) against IPOPT on the by-kind NLP of the same scheme:
    the same objective and trajectories; its structure is used (the generic mode on this
    NLP is the slower reference: measured below as iterations agree but the stage-wise
    factorisation is what lets it run on the gait's 5000 variables)."""
    import numpy as np
    from mskbench.formulations.collocation import InitialGuess

    if "fatrop-stages" not in available_solvers():
        pytest.skip("this CasADi build has no FATROP")
    ocp = _periodic_tracking(form)
    guess = InitialGuess.constant([0.0, 0.0], [0.0])
    ref = CollocationSolver(ocp, scheme, 20, compile="expand").solve(guess)
    cs = CollocationSolver(ocp, scheme, 20, solver="fatrop-stages", compile="expand")
    got = cs.solve(guess)
    assert ref.status == "ok" and got.status == "ok", (ref.message, got.message)
    assert got.layout == "stages" and ref.layout == "by_kind"
    assert got.n_variables > ref.n_variables  # the copies of x_0
    assert abs(got.objective - ref.objective) < 1e-6 * abs(ref.objective)
    assert np.allclose(got.X, ref.X, atol=1e-5) and np.allclose(got.U, ref.U, atol=1e-4)
    assert got.X[0, -1] - got.X[0, 0] == pytest.approx(0.3, abs=1e-8)  # the boundary holds
    with pytest.raises(ValueError, match="stage-ordered transcription"):
        got.costate()
    cs.fix_initial_state(ref.X[:, 0])  # the first node's indices in this layout
    again = cs.solve(guess)
    assert again.status == "ok" and np.allclose(again.X[:, 0], ref.X[:, 0])


def test_the_stage_ordered_transcription_refuses_multi_point_schemes_and_takes_a_free_time():
    from mskbench.bench.studies.solvers import SolverStudy
    from mskbench.formulations.collocation.stages import stage_schemes

    assert stage_schemes() == ("backward_euler", "midpoint")
    ocp, guess = _kick("implicit")
    with pytest.raises(ValueError, match="one-step schemes backward_euler, midpoint; 'trapezoidal'"):
        CollocationSolver(ocp, "trapezoidal", 9, solver="fatrop-stages")
    if "fatrop-stages" not in available_solvers():
        pytest.skip("this CasADi build has no FATROP")
    # the kick's free final time: every stage's h from its own copy of t_f
    ref = CollocationSolver(ocp, "midpoint", 19, compile="expand").solve(guess)
    got = CollocationSolver(ocp, "midpoint", 19, solver="fatrop-stages", compile="expand").solve(guess)
    assert got.status == "ok" and abs(got.tf - ref.tf) < 1e-6 * ref.tf, (got.tf, ref.tf)
    # in the study: a scheme it does not take, and L-BFGS, are skipped rows with the reason
    study = SolverStudy(forms=("implicit",), schemes=("trapezoidal",), sizes=(10,), solvers=("fatrop-stages",),
                        compiles=("expand",), hessians=("exact", "limited-memory"), repeats=1)
    rows = [r for batch, _ in study.run(log=lambda *a: None) for r in batch]
    assert [r.status for r in rows] == ["skipped", "skipped"]
    assert "one-step schemes" in rows[0].message and "limited-memory" in rows[1].message
