"""The MJCF builder: MuJoCo's mass matrix and bias forces equal the explicit form's."""

import mujoco
import numpy as np
import pytest

from formulations import PROBLEMS, get_problem
from formulations.mjcf import skeleton_mjcf


@pytest.mark.parametrize("name", list(PROBLEMS))
def test_mass_matrix_and_bias_match(name, rng):
    p = get_problem(name)
    chain = p.skeleton
    model = mujoco.MjModel.from_xml_string(skeleton_mjcf(chain, name))
    data = mujoco.MjData(model)
    assert model.nv == chain.n_dof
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
