"""The compiled and VM backends: same numbers, same failures, a cache that never goes stale.

Every built-in problem, scenario and method runs on both backends over the same steps;
trajectories must agree to 1e-10 relative. Runs are cut at :data:`MAX_STEPS` steps so the
VM side stays affordable (the explicit methods need microsecond steps on stiff_arm)."""

from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from mskbench.bench.methods import DIRK, METHODS, ExplicitRungeKutta, check_backend, default_backend, simulate
from mskbench.formulations import PROBLEMS, cached_form, get_problem
from mskbench.formulations.forms.builders import build_explicit, explicit_from_expressions
from mskbench.formulations.kernels.library import compile_functions
from mskbench.formulations.mujoco.builtin import VARIANTS
from mskbench.formulations.model.scenario import ExcitationSchedule, Scenario

MAX_STEPS = 1000
AGREEMENT = 1e-10
#: Steps every method of a form kind is stable at (s); stiff_arm's explicit methods and
#: MuJoCo integrators need microsecond steps.
STEP = {"implicit": 1e-3, "explicit": 1e-4, "mujoco": 1e-4}
STIFF_STEP = {"explicit": 2e-6, "mujoco": 2e-6}


def _cases():
    for name in PROBLEMS:
        for scenario in get_problem(name).scenarios:
            for method, cls in METHODS.items():
                for variant in (VARIANTS if cls.form_kind == "mujoco" else (None,)):
                    yield name, scenario, method, variant


def _relative_difference(a, b):
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(a), 1.0)))


@pytest.mark.parametrize("name,scenario,method,variant", list(_cases()))
def test_compiled_and_vm_trajectories_agree(name, scenario, method, variant):
    kind = METHODS[method].form_kind
    h = (STIFF_STEP if name == "stiff_arm" else STEP).get(kind, STEP[kind])
    sc = get_problem(name).scenario(scenario)
    sc = replace(sc, duration=min(sc.duration, MAX_STEPS * h))
    form = cached_form(name, kind, variant)
    solver = "dense" if kind == "implicit" else None  # the same algorithm on both sides
    vm = simulate(form, method, sc, h, backend="vm", linear_solver=solver)
    comp = simulate(form, method, sc, h, backend="compiled", linear_solver=solver)
    assert vm.backend == "vm" and comp.backend == "compiled", comp.extra.get("backend_note")
    assert (comp.status, comp.n_steps) == (vm.status, vm.n_steps) == ("ok", vm.x.shape[0] - 1)
    assert _relative_difference(vm.x, comp.x) < AGREEMENT
    assert comp.counters == vm.counters  # the same kernel calls: the same algorithm


@pytest.mark.parametrize("name", ["kick_compliant", "chain_n4_m2"])
@pytest.mark.parametrize("method", ["backward_euler", "rosenbrock1"])
def test_sparse_schur_and_dense_solvers_agree_on_both_backends(name, method):
    """Sparse QR (compiled) and SuperLU (VM), and block elimination of the muscle states
    (both), give the dense LU's trajectory; the solver that ran is recorded."""
    sc = get_problem(name).scenario()
    sc = replace(sc, duration=min(sc.duration, 0.3))
    form = cached_form(name, "implicit")
    runs = {(bk, ls): simulate(form, method, sc, 1e-3, backend=bk, linear_solver=ls)
            for bk in ("vm", "compiled") for ls in ("dense", "sparse", "schur")}
    dense = runs["compiled", "dense"]
    for (bk, ls), r in runs.items():
        assert (r.status, r.backend, r.linear_solver) == ("ok", bk, ls)
        assert _relative_difference(dense.x, r.x) < AGREEMENT, (bk, ls)
        assert r.counters == dense.counters


def test_auto_linear_solver_is_measured_once_and_kept(monkeypatch):
    """``auto`` times both solvers on the form, keeps the faster beside the kernel library,
    and every later call (another worker, another run) reads that choice; a damaged
    choice file is measured again."""
    import json
    import os

    from mskbench.bench.methods import linear_solver as newton

    p = get_problem("chain_n4_m2")
    form, sc = cached_form(p.name, "implicit"), p.scenario()
    path = newton.measured_linear_solver(form, sc, "compiled")["stored"]
    os.remove(path)  # measured afresh below
    monkeypatch.setattr(newton, "_CHOICES", {})
    got = newton.measured_linear_solver(form, sc, "compiled")
    assert got["choice"] == min(("dense", "sparse", "schur"), key=lambda k: got[f"{k}_s"])
    assert got["stored"] == path and path.endswith(".linsol.json")
    stored = json.loads(open(path).read())
    assert stored["choice"] == got["choice"] and stored["n_states"] == form.n_states
    try:
        # Another process: the stored choice is read, not measured (a planted choice is obeyed).
        other = "dense" if got["choice"] != "dense" else "sparse"
        with open(path, "w") as fh:
            json.dump(dict(stored, choice=other), fh)
        monkeypatch.setattr(newton, "_CHOICES", {})
        assert simulate(form, "rosenbrock1", replace(sc, duration=0.05), 1e-3).linear_solver == other
        # A damaged file: measured again and rewritten whole.
        with open(path, "w") as fh:
            fh.write("{not json")
        monkeypatch.setattr(newton, "_CHOICES", {})
        assert newton.measured_linear_solver(form, sc, "compiled")["choice"] in newton.MEASURED_SOLVERS
        assert json.loads(open(path).read())["choice"] in newton.MEASURED_SOLVERS
    finally:
        os.remove(path)  # the next caller measures again rather than obey the planted choice


def test_schur_solver_refuses_a_form_without_its_structure():
    """A user's implicit expressions carry no [q, v, muscle states] layout: ``schur`` says
    so (naming the form), and ``auto`` measures the other two."""
    import casadi as ca

    from mskbench.bench.methods import newton
    from mskbench.bench.methods.schur import SchurUnavailable
    from mskbench.formulations.forms.builders import implicit_from_expressions

    x, xd, u = ca.SX.sym("x", 2), ca.SX.sym("xd", 2), ca.SX.sym("u", 1)
    form = implicit_from_expressions(x, xd, u, xd - ca.vertcat(x[1], -x[0] + u), name="oscillator")
    G = np.eye(2)
    with pytest.raises(SchurUnavailable, match="oscillator.*needs a problem's implicit form"):
        newton.factorize(G, "schur", form)


def test_divergence_is_recorded_alike():
    p = get_problem("stiff_arm")
    sc = p.scenario("ramp_short")
    form = cached_form("stiff_arm", "explicit")
    runs = [simulate(form, "explicit_euler", sc, 1e-5, backend=b) for b in ("vm", "compiled")]
    assert {r.status for r in runs} == {"unstable"}
    assert runs[0].message == runs[1].message and "diverged" in runs[0].message
    assert runs[0].n_steps == runs[1].n_steps and _relative_difference(runs[0].x, runs[1].x) < AGREEMENT
    mj = cached_form("stiff_arm", "mujoco", "matched")
    runs = [simulate(mj, "mujoco_rk4", sc, 1e-4, backend=b) for b in ("vm", "compiled")]
    assert {r.status for r in runs} == {"unstable"} and runs[0].n_steps == runs[1].n_steps


def test_newton_failure_is_recorded_alike(monkeypatch):
    from mskbench.bench.methods.newton import NewtonSettings

    monkeypatch.setattr(DIRK, "newton_settings", NewtonSettings(max_iterations=1))
    p = get_problem("kick")
    runs = [simulate(cached_form("kick", "implicit"), "backward_euler", p.scenario(), 1e-2, backend=b)
            for b in ("vm", "compiled")]
    assert {r.status for r in runs} == {"not_converged"}
    assert runs[0].message == runs[1].message and "Newton" in runs[0].message


def test_inner_solve_failure_is_not_converged(monkeypatch):
    """Without Newton iterations the explicit form's inner solve (its start only) does not
    converge once a muscle is active: every backend, and MuJoCo's matched callbacks, say so
    instead of using the value."""
    from mskbench.formulations.muscles.degroote2016 import DeGrooteMuscle
    from mskbench.formulations.mujoco.builtin import build_mujoco

    monkeypatch.setattr(DeGrooteMuscle, "damped_newton_iterations", 0)
    p = get_problem("stiff_arm")
    ex = build_explicit(p)
    sc = p.scenario("ramp_short")
    for b in ("vm", "compiled"):
        r = simulate(ex, "rk4", sc, 2e-6, backend=b)
        assert r.status == "not_converged" and "inner solve" in r.message, (b, r.message)
    mj = build_mujoco(p, "matched", explicit=ex)
    for b in ("vm", "compiled"):
        r = simulate(mj, "mujoco_euler", sc, 2e-6, backend=b)
        assert r.status == "not_converged" and "inner solve" in r.message, (b, r.message)


def test_time_limit_holds_on_the_compiled_backend():
    p = get_problem("kick")
    sc = replace(p.scenario(), duration=50.0)
    res = simulate(cached_form("kick", "implicit"), "backward_euler", sc, 1e-5, time_limit=0.1,
                   backend="compiled")
    assert res.status == "timeout" and 0 < res.n_steps < sc.duration / 1e-5
    assert res.cpu_s < 0.1 + 0.2  # blocks return to Python every ~20 ms of CPU


def test_kernel_cache_compiles_once_and_never_goes_stale(tmp_path):
    p = get_problem("single_mtu")
    first = compile_functions("single_mtu_test", {"rhs": build_explicit(p).checked_rhs}, directory=tmp_path)
    again = compile_functions("single_mtu_test", {"rhs": build_explicit(p).checked_rhs}, directory=tmp_path)
    assert not first.from_cache and first.compile_s > 0
    assert again.from_cache and again.compile_s == 0 and again.library.path == first.library.path
    m = p.actuators[0].muscle
    stronger = replace(p, actuators=(replace(p.actuators[0], muscle=replace(m, max_isometric_force=2 * m.max_isometric_force)),))
    changed = compile_functions("single_mtu_test", {"rhs": build_explicit(stronger).checked_rhs},
                                directory=tmp_path)
    assert not changed.from_cache and changed.library.key != first.library.key
    x = np.array(p.scenario().initial_state)
    u = np.array([0.7])
    xd1 = np.asarray(first["rhs"].function(x, u)[0]).ravel()
    xd2 = np.asarray(changed["rhs"].function(x, u)[0]).ravel()
    assert not np.allclose(xd1, xd2)  # the changed model's own code is what runs


def test_form_without_c_generator_falls_back_to_the_vm():
    """CasADi's 'newton' rootfinder has no C generator: the run is recorded on the VM."""
    x, u = ca.MX.sym("x", 1), ca.MX.sym("u", 1)
    v = ca.MX.sym("v")
    rf = ca.rootfinder("rf", "newton", ca.Function("g", [v, ca.vertcat(x, u)], [v + v ** 3 - u + x]))
    ex = explicit_from_expressions(x, u, rf(0, ca.vertcat(x, u)), name="cubic")
    sc = Scenario("s", "", 0.1, (0.0,), ExcitationSchedule((0.0,), ((0.5,),)))
    res = simulate(ex, "rk4", sc, 1e-3, backend="compiled")
    assert res.status == "ok" and res.backend == "vm"
    assert "cannot generate C" in res.extra["backend_note"]


class Heun(ExplicitRungeKutta):
    """Heun's method as data (order 2)."""

    name, order = "heun_test", 2
    A = ((0.0, 0.0), (1.0, 0.0))
    B = (0.5, 0.5)
    C = (0.0, 1.0)


class SDIRK2(DIRK):
    """The 2-stage, order-2, L-stable SDIRK of R. Alexander (1977), SIAM J. Numer. Anal.
    14(6):1006-1021, gamma = 1 - 1/sqrt(2), stiffly accurate; as data."""

    name, order = "sdirk2_test", 2
    g = 1 - 2 ** -0.5
    A = ((g, 0.0), (1 - g, g))
    B = (1 - g, g)
    C = (g, 1.0)
    interpolate_controls = False


@pytest.mark.parametrize("cls", [Heun, SDIRK2])
def test_a_new_method_is_a_tableau_on_both_backends(cls, monkeypatch):
    from mskbench.bench import methods

    monkeypatch.setitem(methods.METHODS, cls.name, cls)
    p = get_problem("kick_compliant")
    sc = replace(p.scenario(), duration=0.2, excitation=ExcitationSchedule((0.0,), ((0.3,) * p.n_muscles,)))
    form = cached_form("kick_compliant", cls.form_kind)
    steps = (4e-4, 2e-4, 1e-4) if cls.form_kind == "explicit" else (4e-3, 2e-3, 1e-3)
    ref = simulate(form, cls.name, sc, steps[-1] / 8, backend="compiled")
    errors = []
    for h in steps:
        a, b = (simulate(form, cls.name, sc, h, backend=bk) for bk in ("vm", "compiled"))
        assert a.status == b.status == "ok" and _relative_difference(a.x, b.x) < AGREEMENT
        stride = int(round(h / (steps[-1] / 8)))
        errors.append(np.sqrt(np.mean((b.x[:, :2] - ref.x[::stride, :2]) ** 2)))
    slope = np.polyfit(np.log(steps), np.log(errors), 1)[0]
    assert abs(slope - cls.order) < 0.3, (errors, slope)


def test_backend_choice(monkeypatch):
    monkeypatch.setenv("MSKBENCH_BACKEND", "vm")
    assert default_backend() == "vm"
    monkeypatch.delenv("MSKBENCH_BACKEND")
    assert default_backend() == "compiled"  # cc is on every machine here
    with pytest.raises(ValueError, match="valid backends: compiled, vm"):
        check_backend("jit")
    monkeypatch.setenv("CC", "/nonexistent/cc")
    from mskbench.formulations.kernels import compiler

    compiler.compiler_identity.cache_clear()
    assert default_backend() == "vm"
    with pytest.raises(ValueError, match="needs a C compiler.*backend 'vm'"):
        check_backend("compiled")
