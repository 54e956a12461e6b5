"""The MJCF builder: MuJoCo's mass matrix and bias forces equal the explicit form's."""

from types import SimpleNamespace

import casadi as ca
import mujoco
import numpy as np
import pytest

from mskbench.formulations import PROBLEMS, get_problem
from mskbench.formulations.mujoco.mjcf import skeleton_mjcf
from mskbench.formulations.catalog import is_imported


@pytest.mark.parametrize("name", list(PROBLEMS))
def test_mass_matrix_and_bias_match(name, rng):
    """Built-in chains against the MJCF built from them; an imported problem (the chain
    family) against the prepared MuJoCo model it was imported from."""
    p = get_problem(name)
    chain = p.skeleton
    model = p.mujoco_model() if is_imported(name) else mujoco.MjModel.from_xml_string(skeleton_mjcf(chain, name))
    data = mujoco.MjData(model)
    assert model.nv == chain.n_dof
    if is_imported(name):  # symbolic skeleton: evaluate through CasADi functions
        qs, qds = ca.SX.sym("q", chain.n_dof), ca.SX.sym("qd", chain.n_dof)
        M_f = ca.Function("M", [qs], [chain.mass_matrix(qs)])
        b_f = ca.Function("b", [qs, qds], [chain.bias(qs, qds)])
        chain = SimpleNamespace(n_dof=chain.n_dof, mass_matrix=lambda q: M_f(q).full(),
                                bias=lambda q, qd: b_f(q, qd).full())
    worst = 0.0
    for _ in range(20):
        q = rng.uniform(-1.5, 1.5, chain.n_dof)
        qd = rng.uniform(-3, 3, chain.n_dof)
        data.qpos[:], data.qvel[:] = q, qd
        mujoco.mj_forward(model, data)
        M = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, data, M)  # MuJoCo 4: (model, data, dst)
        ours_M = np.asarray(chain.mass_matrix(q))
        ours_b = np.asarray(chain.bias(q, qd)).ravel()
        worst = max(worst, np.max(np.abs(M - ours_M)), np.max(np.abs(data.qfrc_bias - ours_b)))
    print(f"{name}: worst |MuJoCo - ours| (M and bias) = {worst:.3g}")
    assert worst < 1e-9
