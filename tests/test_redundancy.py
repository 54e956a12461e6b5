"""The muscle redundancy problem of paper 001 on kick_redundancy (no external data)."""

import dataclasses

import numpy as np
import pytest

from mskbench.formulations.collocation import CollocationSolver
from mskbench.formulations.catalog import get_problem
from mskbench.formulations.ocp.redundancy import (FORMULATIONS, RedundancyData, arbitrary_guess, hot_start_guess,
    redundancy_problem)
from mskbench.formulations.ocp.redundancy.kick import build, simulate_motion
from mskbench.formulations.ocp.redundancy.problem import RESERVE_TORQUE, static_optimization, tendon_forces


@pytest.fixture(scope="module")
def kick_data():
    return build()


def test_synthesised_inverse_dynamics_matches_muscle_torques(kick_data):
    # Independent route: the muscle torque R F of the simulated states (no mass matrix).
    problem = get_problem("kick_compliant")
    t, X, _ = simulate_motion()
    import casadi as ca
    x = ca.SX.sym("x", problem.n_states)
    q, qd = x[:problem.n_dof], x[problem.n_dof:2 * problem.n_dof]
    passive = problem._kinematics(q, qd)[3]
    muscle_torque = ca.Function("tm", [x], [problem.joint_torque(x) - passive])
    tm = np.column_stack([np.asarray(muscle_torque(X[:, j])).ravel() for j in range(t.size)])
    assert np.max(np.abs(tm - kick_data.joint_torque)) < 1e-6 * np.max(np.abs(tm)) + 1e-8
    assert np.max(np.abs(kick_data.joint_torque)) > 10.0  # a real motion, not a rest pose


@pytest.fixture(scope="module")
def solutions(kick_data):
    out = {}
    for f in FORMULATIONS:
        ocp = redundancy_problem(kick_data, f, 0.01)
        out[f] = CollocationSolver(ocp, "lgr3", 30).solve(hot_start_guess(kick_data, ocp))
    return out


def test_four_formulations_agree(kick_data, solutions):
    assert all(r.success for r in solutions.values()), {f: r.return_status for f, r in solutions.items()}
    J = np.array([r.objective for r in solutions.values()])
    assert np.ptp(J) < 2e-3 * J.mean(), J
    t = np.linspace(*kick_data.cycle, 41)
    E = [r.controls_at(t)[:5] for r in solutions.values()]
    assert max(np.sqrt(np.mean((e - E[2]) ** 2)) for e in E) < 0.01
    # Tendon forces from either state choice agree as well.
    F = [tendon_forces(kick_data, solutions[f], f, t) for f in FORMULATIONS]
    assert max(np.max(np.abs(f - F[2])) for f in F) < 0.02


def test_torque_constraint_and_reserves(kick_data, solutions):
    res = solutions[3]
    M, K = 5, 2
    P = kick_data.interpolant()(res.tu)
    T, d = P[:K], P[K + 2 * M:].reshape(K, M, -1).transpose(1, 0, 2)
    FT = res.states_at(res.tu)[M:]
    F0 = kick_data.param("max_isometric_force")
    muscle = np.einsum("mkn,mn->kn", d, F0[:, None] * FT)
    reserve = RESERVE_TORQUE * res.U[M:M + K]
    assert np.max(np.abs(T - muscle - reserve)) < 1e-6 * np.max(np.abs(T))
    # The motion was made by these muscles: the reserves carry well under 1 % of the torque.
    assert np.max(np.abs(reserve)) < 0.01 * np.max(np.abs(T))


def test_arbitrary_start_converges_for_implicit_formulations(kick_data):
    for f in (3, 4):
        ocp = redundancy_problem(kick_data, f, 0.0)
        res = CollocationSolver(ocp, "lgr3", 30).solve(arbitrary_guess(ocp))
        assert res.success, res.return_status


def test_static_optimization_balances_torques(kick_data):
    t = np.linspace(*kick_data.window, 21)
    act, reserve, status = static_optimization(kick_data, t)
    assert status == "Solve_Succeeded"
    assert np.all(act >= -1e-8) and np.all(act <= 1 + 1e-8)
    assert np.max(np.abs(reserve)) * RESERVE_TORQUE < 5.0


def test_bad_input(kick_data):
    with pytest.raises(ValueError, match="formulation must be one of"):
        redundancy_problem(kick_data, 5)
    with pytest.raises(ValueError, match="divides by activation"):
        redundancy_problem(kick_data, 1, 0.0)
    with pytest.raises(ValueError, match="'mtu_length' has shape"):
        dataclasses.replace(kick_data, mtu_length=kick_data.mtu_length[:, :-1])
    arms = kick_data.moment_arm.copy()
    arms[2] = 0.0
    with pytest.raises(ValueError, match=r"muscles \['muscle3'\] span none of the coordinates"):
        dataclasses.replace(kick_data, moment_arm=arms)
    with pytest.raises(ValueError, match="window .* lies outside the data"):
        dataclasses.replace(kick_data, window=(0.0, 5.0))


def test_data_file_round_trip(kick_data, tmp_path):
    path = kick_data.save(tmp_path / "kick.npz")
    back = RedundancyData.load(path)
    assert back.muscles == kick_data.muscles and np.array_equal(back.moment_arm, kick_data.moment_arm)
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="bad.npz.*not a valid mskbench data file"):
        RedundancyData.load(tmp_path / "bad.npz")
    with pytest.raises(FileNotFoundError, match="missing.npz"):
        RedundancyData.load(tmp_path / "missing.npz")


def test_study_without_data_records_skipped_cases(monkeypatch, tmp_path):
    from mskbench.bench.studies.redundancy import RedundancyConfig, RedundancyStudy, run_study
    from mskbench.bench.results.store import ResultsStore
    from mskbench.reports.html import render_report

    monkeypatch.delenv("MSKBENCH_DATA", raising=False)
    study = RedundancyStudy("gait10dof18musc_redundancy", (RedundancyConfig(3), RedundancyConfig(4)))
    batches = list(run_study(study, None, None, log=lambda *a: None))
    rows = [r for rows, _ in batches for r in rows]
    assert len(rows) == 2 * 2 * 2 and all(r.status == "skipped" for r in rows)
    assert "--data DIR or set MSKBENCH_DATA" in rows[0].message
    with ResultsStore(tmp_path / "r.sqlite") as store:
        run = store.begin_run("t", git_commit=None, machine={}, versions={})
        store.add_case(run, rows)
        html = render_report(store, run)
    assert "Skipped: skipped: gait10dof18musc_redundancy needs the OpenSim models" in html
