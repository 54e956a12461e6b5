"""Micro-benchmarks (pytest-benchmark): the cost of the pieces every method is built from.

Run: ``python -m pytest bench/micro.py --benchmark-only -n 0 [--benchmark-json out.json]``
(not part of the test suite: timings belong in benchmarks, not in tests).

Per built-in problem, on both backends:

- ``explicit_rhs`` / ``implicit_residual_and_jacobians`` / ``implicit_newton_system``:
  one model evaluation in CasADi's VM (through the buffer API, as the VM step loop calls
  it);
- ``kernel_compiled[<kind>]``: the same functions as CasADi-generated C, plus the LU
  factorisation and solve with the iteration matrix (LAPACK), each called from a C loop
  (:data:`CALLS` calls per round: a ctypes call costs as much as one kernel, so single
  calls from Python would time Python);
- ``linear_solve_{dense,sparse}``: one solve with the iteration matrix from Python,
  LAPACK LU vs scipy's sparse LU (SuperLU);
- ``step_<method>``: one step of each method on the VM backend, and ``step_compiled``:
  :data:`STEPS` steps in the compiled loop per round (h per form: stable on every problem);
- ``mujoco_step``: one ``mj_step`` with the skeleton alone, our muscles through Python
  callbacks (matched, VM), MuJoCo's muscles (native), and both variants with compiled
  callbacks in a C loop;
- ``nlp_evaluation``: one evaluation of an NLP's constraints, constraint Jacobian and
  Lagrangian Hessian, per optimal control problem (paper 001's redundancy problem on
  kick_redundancy, formulation 3, 50 LGR intervals; paper 002's time-optimal kick, 60 grid
  points, trapezoidal).

``mskbench ingest --benchmark-json out.json`` stores the medians per call as ``cpu_s``
rows (suite ``micro``) so that ``mskbench compare`` and the report cover them.
"""

from __future__ import annotations

import ctypes

import mujoco
import numpy as np
import pytest
import scipy.sparse.linalg as spla
from scipy import sparse

from .methods import METHODS, compiled, get_integrator, overhead
from mskbench.formulations import PROBLEMS, cached_form, get_problem
from mskbench.formulations.collocation import CollocationSolver
from mskbench.formulations.collocation.transcribe import _initial_vector
from mskbench.formulations.ocp.kick_time_optimal import build as build_time_optimal_kick
from mskbench.formulations.ocp.kick_time_optimal import linear_guess
from mskbench.formulations.mujoco.mjcf import skeleton_mjcf
from mskbench.formulations.mujoco.builtin import MuJoCoForm
from mskbench.formulations.ocp.redundancy import arbitrary_guess, load_redundancy_data, redundancy_problem

#: Kernel calls per round of the compiled kernel benchmarks.
CALLS = 200
#: Steps per round of the compiled step benchmarks.
STEPS = 500
#: A step every method is stable at, per problem and form kind (s).
STABLE_STEP = {("stiff_arm", "explicit"): 2e-6, ("stiff_arm", "mujoco"): 2e-6}


def _stable_step(name, kind):
    return STABLE_STEP.get((name, kind), 1e-3 if kind == "implicit" else 1e-4)


def _point(name):
    p = get_problem(name)
    sc = p.scenario()
    x = np.array(sc.initial_state)
    u = sc.excitation(0.5 * sc.duration)
    xd = cached_form(name, "explicit").state_derivative(x, u)
    return p, sc, x, xd, u


@pytest.mark.parametrize("name", list(PROBLEMS))
def test_explicit_rhs(benchmark, name):
    _, _, x, _, u = _point(name)
    benchmark(cached_form(name, "explicit").state_derivative_checked, x, u)


@pytest.mark.parametrize("name", list(PROBLEMS))
def test_implicit_residual_and_jacobians(benchmark, name):
    _, _, x, xd, u = _point(name)
    benchmark(cached_form(name, "implicit").residual_jacobians, x, xd, u)


@pytest.mark.parametrize("name", list(PROBLEMS))
def test_implicit_newton_system(benchmark, name):
    _, _, x, xd, u = _point(name)
    benchmark(cached_form(name, "implicit").newton_system, x, xd, u, 1e-3, 1.0)


KERNEL_KINDS = ("rhs", "jacobians", "residual", "factorizations", "linear_solves")


@pytest.mark.parametrize("kind", KERNEL_KINDS)
@pytest.mark.parametrize("name", list(PROBLEMS))
def test_kernel_compiled(benchmark, name, kind):
    form = cached_form(name, "explicit" if kind == "rhs" else "implicit")
    lib, _ = compiled.driver_library()
    cp = compiled.problem_struct(form, form.problem.scenario().excitation, 1)
    x, xd, u = overhead._point(form, form.problem.scenario())
    code = overhead._C_KINDS[kind]
    benchmark.extra_info["calls_per_round"] = CALLS
    benchmark(lib.msk_time_kernel, ctypes.byref(cp.struct), code, x.ctypes.data, xd.ctypes.data,
              u.ctypes.data, 1e-3, 1.0, CALLS)


def _iteration_matrix(name):
    _, _, x, xd, u = _point(name)
    f, J = cached_form(name, "implicit").newton_system(x, xd, u, 1.0, 1e3)
    return J, f


@pytest.mark.parametrize("name", list(PROBLEMS))
def test_linear_solve_dense(benchmark, name):
    J, f = _iteration_matrix(name)
    benchmark(np.linalg.solve, J, f)


@pytest.mark.parametrize("name", list(PROBLEMS))
def test_linear_solve_sparse(benchmark, name):
    J, f = _iteration_matrix(name)
    Js = sparse.csc_matrix(J)
    benchmark(lambda: spla.splu(Js).solve(f))


@pytest.mark.parametrize("method", [m for m, c in METHODS.items() if c.form_kind != "mujoco"])
@pytest.mark.parametrize("name", list(PROBLEMS))
def test_step(benchmark, name, method):
    """One step on the VM backend, from the same state and solver state each time."""
    _, sc, x, _, _ = _point(name)
    integ = get_integrator(method, cached_form(name, METHODS[method].form_kind))
    state, _ = integ.init(0.0, x, sc.excitation)
    benchmark(integ.step, 0.0, x, 1e-3, sc.excitation, state)


@pytest.mark.parametrize("method", list(METHODS))
@pytest.mark.parametrize("name", list(PROBLEMS))
def test_step_compiled(benchmark, name, method):
    """STEPS steps of the compiled loop per round, from the scenario's start."""
    kind = METHODS[method].form_kind
    _, sc, x, _, _ = _point(name)
    form = cached_form(name, kind, "matched" if kind == "mujoco" else None)
    integ = get_integrator(method, form)
    if kind == "mujoco":
        form.install("compiled")
    h = _stable_step(name, kind)

    def rounds():
        state, _ = integ.init(0.0, x, sc.excitation)
        run = compiled.CompiledRun(form, integ, sc, state)
        return run, state

    run, state = rounds()

    def block():
        if kind != "mujoco":
            run.carry[:] = state if state is not None else 0.0
        else:
            integ.init(0.0, x, sc.excitation)
        _, code, done, _, _ = run.run(h, STEPS, x, None, 0.0)
        assert code == 0 and done == STEPS, (code, done)
    benchmark.extra_info["calls_per_round"] = STEPS
    benchmark(block)
    if kind == "mujoco":
        form.uninstall()


@pytest.mark.parametrize("kind", ["skeleton_only", "matched", "native", "matched_compiled",
                                  "native_compiled"])
@pytest.mark.parametrize("name", list(PROBLEMS))
def test_mujoco_step(benchmark, name, kind):
    """One mj_step (Euler): the skeleton alone; with our muscles through Python callbacks
    (matched) or compiled C callbacks (matched_compiled, a C loop of CALLS steps per
    round); with MuJoCo's muscles (native). matched - skeleton_only is the cost of the
    callbacks and of evaluating our model in them."""
    p, sc, x, _, _ = _point(name)
    h = _stable_step(name, "mujoco")
    if kind == "skeleton_only":
        MuJoCoForm.uninstall()
        model = mujoco.MjModel.from_xml_string(skeleton_mjcf(p.skeleton, name))
        model.opt.timestep = h
        data = mujoco.MjData(model)
        data.qpos[:], data.qvel[:] = x[:p.n_dof], x[p.n_dof:2 * p.n_dof]
        benchmark(mujoco.mj_step, model, data)
        return
    variant, backend = (kind.split("_") + ["vm"])[:2]
    f = cached_form(name, "mujoco", variant)
    f.install(backend)
    f.model.opt.timestep = h
    f.set_state(x)
    f.set_excitation(sc.excitation(0.0))
    if backend == "compiled":
        lib, _ = compiled.mujoco_loop_library()
        benchmark.extra_info["calls_per_round"] = CALLS

        def run():
            f.set_state(x)
            lib.msk_mj_time_step(f.model._address, f.data._address, h, CALLS)
        benchmark(run)
    else:
        start = f.callback_calls
        mujoco.mj_step(f.model, f.data)
        benchmark.extra_info["callbacks_per_step"] = f.callback_calls - start

        def step():
            f.set_state(x)
            mujoco.mj_step(f.model, f.data)
        benchmark(step)
    MuJoCoForm.uninstall()


def _nlp(name):
    if name == "kick_redundancy":
        data = load_redundancy_data(name)
        ocp = redundancy_problem(data, 3, 0.01)
        solver = CollocationSolver(ocp, "lgr3", 50)
        guess = arbitrary_guess(ocp)
    else:
        ocp = build_time_optimal_kick("explicit")
        solver = CollocationSolver(ocp, "trapezoidal", 59)
        guess = linear_guess(ocp)
    w0 = _initial_vector(solver.transcription, guess)
    nlp = solver._solver
    fns = [nlp.get_function(n) for n in ("nlp_g", "nlp_jac_g", "nlp_hess_l")]
    return fns, w0, solver.transcription.lbg.size


@pytest.mark.parametrize("name", ["kick_redundancy", "kick_time_optimal"])
def test_nlp_evaluation(benchmark, name):
    fns, w0, ng = _nlp(name)
    g, jac, hess = fns
    lam = np.ones(ng)

    def run():
        g(w0, [])
        jac(w0, [])
        hess(w0, [], 1.0, lam)

    benchmark(run)
