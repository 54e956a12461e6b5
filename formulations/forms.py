"""Build the forms of a problem: explicit ODE and implicit DAE, as CasADi Functions.

- ``explicit``: xdot = F(x, u). The skeleton's accelerations come from solving
  M(q) qdd = tau - b(q, qd); compliant-tendon fiber velocities come from inverting
  the force-velocity curve (with the guard each muscle model documents).
- ``implicit``: f(x, xdot, u) = 0 (paper 000 eq. 13): [qdot - qd;
  M(q) qdd + b(q, qd) - tau(x); muscle residuals]. No mass-matrix inversion and no
  division by activation. Exact sparse Jacobians df/dx, df/dxdot, df/du are CasADi
  Functions whose sparsity patterns are exposed.

Both are built from the same :class:`~formulations.problems.base.Problem`; nothing is
re-typed. The MuJoCo form is built elsewhere from the same definition.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from .numeric import NumericFunction
from .problems.base import Problem, _as_list


@dataclass(frozen=True, eq=False)
class ExplicitForm:
    """xdot = F(x, u).

    Attributes
    ----------
    problem : Problem
    rhs : casadi.Function
        (x[n_x], u[n_u]) -> xdot[n_x].
    jacobian : casadi.Function
        (x, u) -> (xdot, dF/dx [n_x, n_x] sparse, dF/du [n_x, n_u] sparse).
    guard : casadi.Function
        (x) -> number of muscles whose explicit-form guard is active (0 where the
        explicit form equals the implicit one).
    """

    problem: Problem
    rhs: ca.Function
    jacobian: ca.Function
    guard: ca.Function
    kind = "explicit"

    def __post_init__(self):
        object.__setattr__(self, "_rhs_numeric", NumericFunction(self.rhs))
        object.__setattr__(self, "_jac_numeric", NumericFunction(self.jacobian))

    def state_derivative(self, x, u) -> np.ndarray:
        """F(x, u) as a 1-D array (fast numeric path)."""
        return self._rhs_numeric(x, u)

    def state_jacobian(self, x, u) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(F, dF/dx, dF/du) as dense arrays (fast numeric path)."""
        return tuple(self._jac_numeric(x, u))


@dataclass(frozen=True, eq=False)
class ImplicitForm:
    """f(x, xdot, u) = 0.

    Attributes
    ----------
    problem : Problem
    residual : casadi.Function
        (x, xdot, u) -> f[n_x].
    jacobians : casadi.Function
        (x, xdot, u) -> (f, df/dx, df/dxdot, df/du), the Jacobians sparse.
    newton : casadi.Function
        (x, xdot, u, c_x, c_xdot) -> (f, c_x df/dx + c_xdot df/dxdot): the residual and
        the iteration matrix of any one-stage implicit method, in one call.
    sparsity : dict of str -> casadi.Sparsity
        Patterns of ``df_dx``, ``df_dxdot``, ``df_du``.
    """

    problem: Problem
    residual: ca.Function
    jacobians: ca.Function
    newton: ca.Function
    sparsity: dict
    kind = "implicit"

    def __post_init__(self):
        object.__setattr__(self, "_newton_numeric", NumericFunction(self.newton))

    def newton_system(self, x, xdot, u, c_x, c_xdot) -> tuple[np.ndarray, np.ndarray]:
        """(f, c_x df/dx + c_xdot df/dxdot) as a 1-D array and a dense matrix."""
        return tuple(self._newton_numeric(x, xdot, u, c_x, c_xdot))


def _symbols(problem: Problem):
    return (ca.SX.sym("x", problem.n_states), ca.SX.sym("xdot", problem.n_states),
            ca.SX.sym("u", problem.n_muscles))


def build_explicit(problem: Problem) -> ExplicitForm:
    x, _, u = _symbols(problem)
    q, qd, ms = problem.split(x)
    lengths, velocities, _ = problem.path_kinematics(q, qd)
    tau = problem.joint_torque(x)
    qdd = ca.solve(problem.skeleton.mass_matrix(q), tau - problem.skeleton.bias(q, qd))
    parts, guards = [qd, qdd], []
    for i, (a, s, L, v) in enumerate(zip(problem.actuators, ms, lengths, velocities)):
        parts.append(ca.vertcat(*a.muscle.state_derivative(_as_list(s), u[i], L, v)))
        guard = getattr(a.muscle, "explicit_guard_active", None)
        guards.append(guard(_as_list(s), L) if guard is not None else 0)
    xdot = ca.vertcat(*parts)
    rhs = ca.Function(f"{problem.name}_explicit", [x, u], [xdot], ["x", "u"], ["xdot"])
    jac = ca.Function(f"{problem.name}_explicit_jac", [x, u],
                      [xdot, ca.jacobian(xdot, x), ca.jacobian(xdot, u)],
                      ["x", "u"], ["xdot", "dF_dx", "dF_du"])
    guard_f = ca.Function(f"{problem.name}_explicit_guard", [x], [sum(guards)], ["x"], ["n_guarded"])
    return ExplicitForm(problem=problem, rhs=rhs, jacobian=jac, guard=guard_f)


def build_implicit(problem: Problem) -> ImplicitForm:
    x, xdot, u = _symbols(problem)
    q, qd, ms = problem.split(x)
    qdot, qdd, msdot = problem.split(xdot)
    lengths, velocities, _ = problem.path_kinematics(q, qd)
    tau = problem.joint_torque(x)
    parts = [qdot - qd,
             problem.skeleton.mass_matrix(q) @ qdd + problem.skeleton.bias(q, qd) - tau]
    for i, (a, s, sd, L, v) in enumerate(zip(problem.actuators, ms, msdot, lengths, velocities)):
        parts.append(ca.vertcat(*a.muscle.residual(_as_list(s), _as_list(sd), u[i], L, v)))
    f = ca.vertcat(*parts)
    J = {"df_dx": ca.jacobian(f, x), "df_dxdot": ca.jacobian(f, xdot), "df_du": ca.jacobian(f, u)}
    residual = ca.Function(f"{problem.name}_implicit", [x, xdot, u], [f], ["x", "xdot", "u"], ["f"])
    jacobians = ca.Function(f"{problem.name}_implicit_jac", [x, xdot, u],
                            [f, J["df_dx"], J["df_dxdot"], J["df_du"]],
                            ["x", "xdot", "u"], ["f", "df_dx", "df_dxdot", "df_du"])
    cx, cxd = ca.SX.sym("c_x"), ca.SX.sym("c_xdot")
    newton = ca.Function(f"{problem.name}_implicit_newton", [x, xdot, u, cx, cxd],
                         [f, cx * J["df_dx"] + cxd * J["df_dxdot"]],
                         ["x", "xdot", "u", "c_x", "c_xdot"], ["f", "iteration_matrix"])
    return ImplicitForm(problem=problem, residual=residual, jacobians=jacobians, newton=newton,
                        sparsity={k: v.sparsity() for k, v in J.items()})


#: Forms by name; the MuJoCo form joins with the MuJoCo issue.
FORMS = {
    "explicit": build_explicit,
    "implicit": build_implicit,
}


def build_form(problem: Problem, form: str):
    """Build ``form`` ('explicit' or 'implicit') of ``problem``."""
    if form not in FORMS:
        raise ValueError(f"unknown form {form!r}; valid forms: {', '.join(FORMS)}")
    return FORMS[form](problem)


@lru_cache(maxsize=None)
def cached_form(problem_name: str, form: str):
    """The form of a built-in problem, built once per process."""
    from .problems import get_problem

    return build_form(get_problem(problem_name), form)
