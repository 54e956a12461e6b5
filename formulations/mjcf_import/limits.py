"""Joint limits, which MuJoCo enforces as soft constraints, as smooth torques on the
independent coordinates: stiffness M_jj / T^2 and damping 2 M_jj / T beyond the range
(T = ``limit_time_constant``, MuJoCo's default solref time constant; M_jj the coordinate's
inertia in the reference posture)."""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..skeletons.coupled import CoupledTree


def _softplus(x, eps):
    """eps log(1 + exp(x / eps)), without overflow (its derivative stays finite too)."""
    y = x / eps
    return eps * (ca.fmax(y, 0) + ca.log1p(ca.exp(-ca.fabs(y))))


def _sigmoid(x, eps):
    """1 / (1 + exp(-x / eps)) as (1 + tanh(x / 2 eps)) / 2, without overflow."""
    return 0.5 * (1 + ca.tanh(x / (2 * eps)))


def limit_torques(coupled: CoupledTree, T: float):
    """Smooth joint-limit torques on the independent coordinates (module docstring)."""
    q0 = np.array([j.ref for j in coupled.independent_joints])
    q = ca.SX.sym("q", coupled.n_dof)
    M0 = np.asarray(ca.Function("M", [q], [coupled.mass_matrix(q)])(q0))
    eps = 1e-3  # rad or m: width of the smooth onset

    def torque(qq, qd):
        out = []
        for i, j in enumerate(coupled.independent_joints):
            if j.range is None:
                out.append(0)
                continue
            lo, hi = j.range
            k, c = M0[i, i] / T ** 2, 2 * M0[i, i] / T
            below, above = lo - qq[i], qq[i] - hi
            out.append(k * (_softplus(below, eps) - _softplus(above, eps))
                       - c * (_sigmoid(below, eps) + _sigmoid(above, eps)) * qd[i])
        return out
    return torque
