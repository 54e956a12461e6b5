"""Build the forms of a problem: explicit ODE and implicit DAE, as CasADi Functions.

- ``explicit``: xdot = F(x, u). The skeleton's accelerations come from solving
  M(q) qdd = tau - b(q, qd); compliant-tendon fiber velocities come from inverting
  the force-velocity curve (with the guard each muscle model documents).
- ``implicit``: f(x, xdot, u) = 0 (paper 000 eq. 13): [qdot - qd;
  M(q) qdd + b(q, qd) - tau(x); muscle residuals]. No mass-matrix inversion and no
  division by activation. Exact sparse Jacobians df/dx, df/dxdot, df/du are CasADi
  Functions whose sparsity patterns are exposed.

Both are built from the same :class:`~formulations.model.problem.Problem`; nothing is
re-typed. The MuJoCo forms are built beside this module from the same definition
(:mod:`formulations.mujoco.builtin`, :mod:`formulations.mujoco.imported`); the catalog
(:mod:`formulations.catalog`) maps names to problems and their cached forms.

Every form has ``name``, ``kind`` (``"explicit"``, ``"implicit"`` or ``"mujoco"``: what
the integrators check), ``n_states``, ``n_controls`` and ``angle_indices``
(:class:`Form`); the methods of a kind are written on its class.

Users' own models enter through :func:`explicit_from_expressions` and
:func:`implicit_from_expressions`, which take plain CasADi expressions and return the
same form objects, so references, integrators and sweeps work on them unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import casadi as ca
import numpy as np

from .jacobians import structured_implicit
from ..kernels.library import CKernel
from ..kernels.numeric import NumericFunction
from ..kernels import rnea_pairs
from ..kernels.path_tables import PathTable, tabled_polynomial
from ..kernels.rnea_pairs import PairTable
from ..model.problem import Problem, as_list


class Form(Protocol):
    """What every form has (explicit, implicit, MuJoCo; a user's own included).

    Attributes
    ----------
    name : str
    kind : str
        ``"explicit"``, ``"implicit"`` or ``"mujoco"``: the integrators of that kind apply.
    n_states, n_controls : int
    angle_indices : tuple of int
        States that are joint angles (rad): errors and certification are measured on them.
    """

    name: str
    kind: str
    n_states: int
    n_controls: int
    angle_indices: tuple


@dataclass(frozen=True, eq=False)
class ExplicitForm:
    """xdot = F(x, u).

    Attributes
    ----------
    name : str
    n_states, n_controls : int
    angle_indices : tuple of int
        States that are joint angles (rad): errors and certification are measured on them.
    rhs : casadi.Function
        (x[n_x], u[n_u]) -> xdot[n_x].
    checked_rhs : casadi.Function
        (x, u) -> (xdot, n_unconverged): the same xdot and the number of inner solves
        (muscles' fiber-velocity iterations) that did not converge at (x, u); the step
        loops call this one and record ``not_converged`` when it is not 0.
    jacobian : casadi.Function
        (x, u) -> (xdot, dF/dx [n_x, n_x] sparse, dF/du [n_x, n_u] sparse).
    guard : casadi.Function
        (x) -> number of muscles whose explicit-form guard is active (0 where the
        explicit form equals the implicit one).
    problem : Problem or None
        The problem it was built from (None for user expressions).
    """

    name: str
    n_states: int
    n_controls: int
    angle_indices: tuple
    rhs: ca.Function
    checked_rhs: ca.Function
    jacobian: ca.Function
    guard: ca.Function
    problem: Problem | None = None
    kind = "explicit"

    def __post_init__(self):
        object.__setattr__(self, "_rhs_numeric", NumericFunction(self.rhs))
        object.__setattr__(self, "_checked_numeric", NumericFunction(self.checked_rhs))
        object.__setattr__(self, "_jac_numeric", NumericFunction(self.jacobian, (1, 2)))

    def state_derivative(self, x, u) -> np.ndarray:
        """F(x, u) as a 1-D array (fast numeric path)."""
        return self._rhs_numeric(x, u)

    def state_derivative_checked(self, x, u) -> tuple[np.ndarray, int]:
        """(F(x, u), number of inner solves that did not converge)."""
        xdot, bad = self._checked_numeric(x, u)
        return xdot, int(bad[0])

    def state_jacobian(self, x, u) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(F, dF/dx, dF/du) as dense arrays (fast numeric path)."""
        return tuple(self._jac_numeric(x, u))

    @property
    def jacobian_density(self) -> float:
        """Structural nonzeros of dF/dx over n_x^2."""
        return self.jacobian.sparsity_out(1).nnz() / max(self.n_states ** 2, 1)

    def state_jacobian_csc(self, x, u):
        """dF/dx as a ``scipy.sparse.csc_matrix`` in its structural pattern."""
        return self._jac_numeric.csc(1, x, u)


@dataclass(frozen=True, eq=False)
class ImplicitForm:
    """f(x, xdot, u) = 0.

    Attributes
    ----------
    name : str
    n_states, n_controls : int
    angle_indices : tuple of int
    residual : casadi.Function
        (x, xdot, u) -> f[n_x].
    jacobians : casadi.Function
        (x, xdot, u) -> (f, df/dx, df/dxdot, df/du), the Jacobians sparse.
    newton : casadi.Function
        (x, xdot, u, c_x, c_xdot) -> (f, c_x df/dx + c_xdot df/dxdot): the residual and
        the iteration matrix of any one-stage implicit method, in one call.
    sparsity : dict of str -> casadi.Sparsity
        Patterns of ``df_dx``, ``df_dxdot``, ``df_du``.
    problem : Problem or None
    """

    name: str
    n_states: int
    n_controls: int
    angle_indices: tuple
    residual: ca.Function
    jacobians: ca.Function
    newton: ca.Function
    sparsity: dict
    problem: Problem | None = None
    #: Compile the polynomial paths as tables and the RNEA pair products as a loop
    #: (:meth:`tabled_kernels`).
    tables: bool = False
    #: Form the pair products in a loop only for trees with at least this many pairs.
    min_pairs: int = rnea_pairs.MIN_PAIRS
    kind = "implicit"

    def __post_init__(self):
        object.__setattr__(self, "_newton_numeric", NumericFunction(self.newton, (1,)))
        object.__setattr__(self, "_jac_numeric", NumericFunction(self.jacobians, (1, 2, 3)))
        object.__setattr__(self, "_res_numeric", NumericFunction(self.residual))

    def residual_value(self, x, xdot, u) -> np.ndarray:
        """f(x, xdot, u) as a 1-D array (fast numeric path)."""
        return self._res_numeric(x, xdot, u)

    def newton_system(self, x, xdot, u, c_x, c_xdot) -> tuple[np.ndarray, np.ndarray]:
        """(f, c_x df/dx + c_xdot df/dxdot) as a 1-D array and a dense matrix."""
        return tuple(self._newton_numeric(x, xdot, u, c_x, c_xdot))

    def residual_jacobians(self, x, xdot, u):
        """(f, df/dx, df/dxdot, df/du) as dense arrays (fast numeric path)."""
        return tuple(self._jac_numeric(x, xdot, u))

    @property
    def uses_tables(self) -> bool:
        """Whether the compiled kernels take polynomial paths from tables or the RNEA
        derivatives' pair products from a loop (:meth:`tabled_kernels`)."""
        return bool(self.tables and self.problem is not None
                    and (any(tabled_polynomial(a.path) for a in self.problem.actuators)
                         or self._pairs() is not None))

    def _pairs(self):
        tree = _pair_tree(self.problem.skeleton)
        if tree is None:
            return None
        pairs = PairTable(tree)
        return pairs if len(pairs.later) + len(pairs.earlier) >= self.min_pairs else None

    def tabled_kernels(self) -> dict:
        """The compiled ``jacobians`` and ``residual`` kernels with the polynomial paths in
        tables (:mod:`formulations.kernels.path_tables`) and the Jacobians' RNEA pair products in
        a loop (:mod:`formulations.kernels.rnea_pairs`): kind -> :class:`CKernel`, the same
        inputs, outputs and sparsity as :attr:`jacobians` and :attr:`residual`, values
        equal to rounding. {} without :attr:`tables`, or with nothing to table."""
        if not self.uses_tables:
            return {}
        cached = self.__dict__.get("_tabled")
        if cached is not None:
            return dict(cached)
        problem = self.problem
        paths = [a.path for a in problem.actuators]
        pair_table = self._pairs()
        x, xdot, u = _symbols(problem)
        out = {}
        for kind, ref in (("jacobians", self.jacobians), ("residual", self.residual)):
            wanted = kind == "jacobians"
            table = PathTable(paths, hessian=wanted)
            pairs = pair_table if wanted else None
            if not table and pairs is None:
                continue
            P = ca.SX.sym("P", table.size)
            inputs = [x, xdot, u] + ([P] if table else [])
            skeleton, stages, ops = None, (), table.operations() if table else {}
            if pairs is not None:
                stage1, skeleton = _pair_stages(problem, pairs.tree, pairs, x, xdot, u, f"{ref.name()}_stage1")
                T = skeleton.T
                inputs.append(T)
                stages = (stage1,)
                ops = {k: ops.get(k, 0) + v for k, v in pairs.operations().items()}
            f, J = structured_implicit(problem, x, xdot, u, paths=table.symbols(P) if table else None,
                                       patterns=self.sparsity, jacobians=wanted, skeleton=skeleton)
            outs = [f, J["df_dx"], J["df_dxdot"], J["df_du"]] if wanted else [f]
            core = ca.Function(f"{ref.name()}_core", inputs, outs,
                               ref.name_in() + ["P"] * bool(table) + ["T"] * (pairs is not None), ref.name_out())
            if pairs is not None:
                source = rnea_pairs.wrapper_source(ref.name(), stages[0].name(), core.name(), pairs,
                                                    table if table else None)
            else:
                source = table.wrapper_source(ref.name(), core.name(), 3)
            out[kind] = CKernel(ref, (*stages, core), source, ops)
        object.__setattr__(self, "_tabled", out)
        return dict(out)


def _pair_tree(skeleton):
    """The hinge-and-slide RigidBodyTree whose pair products a loop can form (a tree, or a
    coupled tree's), else None."""
    tree = getattr(skeleton, "tree", skeleton)
    if getattr(skeleton, "has_analytic_derivatives", False) and hasattr(tree, "derivative_vectors"):
        return tree
    return None


class _TreeValues:
    """The skeleton's (ID, dID/dq, dID/dqd, M) on T = [ID of the tree, D] (stage 2 of
    :mod:`formulations.kernels.rnea_pairs`), as ``structured_implicit(skeleton=)`` calls it."""

    def __init__(self, skeleton, tree, pairs, reference):
        self.skeleton, self.tree, self.pairs, self.reference = skeleton, tree, pairs, reference
        self.T = ca.SX.sym("T", tree.nv + pairs.size)

    def _tree(self, *_):
        return (self.T[:self.tree.nv], *self.pairs.products(self.T[self.tree.nv:], self.reference))

    def __call__(self, q, qd, qdd):
        if self.skeleton is self.tree:
            return self._tree()
        return self.skeleton.inverse_dynamics_derivatives(q, qd, qdd, tree=self._tree)


def _pair_stages(problem, tree, pairs, x, xdot, u, name):
    """Stage 1 of :mod:`formulations.kernels.rnea_pairs` ((x, xdot, u) -> the per-dof records and
    the tree's ID) and the stage-2 skeleton callable."""
    q, qd, _ = problem.split(x)
    _, qdd, _ = problem.split(xdot)
    skel = problem.skeleton
    motion = skel.full_motion(q, qd, qdd) if skel is not tree else (q, qd, qdd)
    tau, vec = tree.derivative_vectors(*motion)
    stage1 = ca.Function(name, [x, xdot, u], [pairs.stage1_output(tau, vec)], ["x", "xdot", "u"], ["V"])
    return stage1, _TreeValues(skel, tree, pairs, tree.pair_products(vec))


def _symbols(problem: Problem, sym=ca.SX):
    return (sym.sym("x", problem.n_states), sym.sym("xdot", problem.n_states),
            sym.sym("u", problem.n_muscles))


def _explicit(name, x, u, xdot, guard, angle_indices, problem=None, unconverged=0) -> ExplicitForm:
    rhs = ca.Function(f"{name}_explicit", [x, u], [xdot], ["x", "u"], ["xdot"])
    checked = ca.Function(f"{name}_explicit_checked", [x, u], [xdot, unconverged], ["x", "u"],
                          ["xdot", "n_unconverged"])
    jac = ca.Function(f"{name}_explicit_jac", [x, u],
                      [xdot, ca.jacobian(xdot, x), ca.jacobian(xdot, u)],
                      ["x", "u"], ["xdot", "dF_dx", "dF_du"])
    guard_f = ca.Function(f"{name}_explicit_guard", [x], [guard], ["x"], ["n_guarded"])
    return ExplicitForm(name=name, n_states=x.numel(), n_controls=u.numel(),
                        angle_indices=tuple(angle_indices), rhs=rhs, checked_rhs=checked,
                        jacobian=jac, guard=guard_f, problem=problem)


def _implicit(name, x, xdot, u, f, angle_indices, problem=None, J=None, tables=False) -> ImplicitForm:
    if J is None:
        J = {"df_dx": ca.jacobian(f, x), "df_dxdot": ca.jacobian(f, xdot), "df_du": ca.jacobian(f, u)}
    residual = ca.Function(f"{name}_implicit", [x, xdot, u], [f], ["x", "xdot", "u"], ["f"])
    jacobians = ca.Function(f"{name}_implicit_jac", [x, xdot, u],
                            [f, J["df_dx"], J["df_dxdot"], J["df_du"]],
                            ["x", "xdot", "u"], ["f", "df_dx", "df_dxdot", "df_du"])
    cx, cxd = ca.SX.sym("c_x"), ca.SX.sym("c_xdot")
    newton = ca.Function(f"{name}_implicit_newton", [x, xdot, u, cx, cxd],
                         [f, cx * J["df_dx"] + cxd * J["df_dxdot"]],
                         ["x", "xdot", "u", "c_x", "c_xdot"], ["f", "iteration_matrix"])
    return ImplicitForm(name=name, n_states=x.numel(), n_controls=u.numel(),
                        angle_indices=tuple(angle_indices), residual=residual, jacobians=jacobians,
                        newton=newton, sparsity={k: v.sparsity() for k, v in J.items()},
                        problem=problem, tables=tables)


def _check_symbols(arg, sym, n=None):
    if not isinstance(sym, (ca.SX, ca.MX)) or not sym.is_valid_input() or sym.size2() != 1:
        raise ValueError(f"{arg} must be a CasADi column vector of symbols (ca.SX.sym or "
                         f"ca.MX.sym), got {type(sym).__name__} {getattr(sym, 'shape', '')}")


def explicit_from_expressions(x, u, xdot, *, name: str = "user",
                              angle_indices=None) -> ExplicitForm:
    """An explicit form xdot = F(x, u) from CasADi expressions (a user's own model).

    Parameters
    ----------
    x, u : casadi SX/MX column symbols, shapes (n_x, 1), (n_u, 1)
    xdot : expression of x and u, shape (n_x, 1)
    name : str
    angle_indices : sequence of int, optional
        States that are angles in rad (default: all states).
    """
    _check_symbols("x", x)
    _check_symbols("u", u)
    if xdot.shape != x.shape:
        raise ValueError(f"xdot must have the shape of x {x.shape}, got {xdot.shape}")
    idx = range(x.numel()) if angle_indices is None else angle_indices
    return _explicit(name, x, u, xdot, 0, idx)


def implicit_from_expressions(x, xdot, u, residual, *, name: str = "user",
                              angle_indices=None) -> ImplicitForm:
    """An implicit form f(x, xdot, u) = 0 from CasADi expressions (a user's own model).

    ``residual`` must have as many rows as x, and df/dxdot + c df/dx must be invertible
    (index 0 or 1) for the implicit methods to apply.
    """
    for arg, sym in (("x", x), ("xdot", xdot), ("u", u)):
        _check_symbols(arg, sym)
    if xdot.shape != x.shape or residual.shape != x.shape:
        raise ValueError(f"xdot and residual must have the shape of x {x.shape}; got "
                         f"{xdot.shape} and {residual.shape}")
    idx = range(x.numel()) if angle_indices is None else angle_indices
    return _implicit(name, x, xdot, u, residual, idx)


def solved_contact(problem: Problem, x):
    """The explicit form's ground contact at state ``x`` (symbolic): ``x`` with its contact
    force states replaced by the forces that solve the contact's algebraic conditions
    (:meth:`~formulations.model.contact.GroundContact.explicit`), the contact points'
    velocities, those forces, and the count of unconverged friction solves. The MuJoCo form's
    matched variant applies the same forces."""
    q, qd, _ = problem.split(x)
    c = problem.contact_slice
    pgdots, forces, bad = problem.contact.explicit(problem.skeleton, q, qd, x[c])
    solved = ca.vertcat(*[ca.vertcat(x[c][4 * i:4 * i + 2], f) for i, f in enumerate(forces)])
    return ca.vertcat(x[:c.start], solved), pgdots, forces, bad


def build_explicit(problem: Problem) -> ExplicitForm:
    """The explicit form of ``problem``.

    With ground contact (:class:`~formulations.model.contact.GroundContact`), the contact
    forces are solved from the contact's algebraic conditions at each state
    (:meth:`~formulations.model.contact.GroundContact.explicit`) and drive the skeleton; the
    force states then follow them, d/dt F(q, qd, pg), so that they equal the solved forces
    along every exact solution (an index-reduced DAE: they never feed back)."""
    x, _, u = _symbols(problem)
    q, qd, ms = problem.split(x)
    lengths, velocities, _ = problem.path_kinematics(q, qd)
    contact_parts, unconverged = None, []
    if problem.contact is not None:
        x_solved, pgdots, forces, bad = solved_contact(problem, x)
        tau = problem.joint_torque(x_solved)
        contact_parts = (pgdots, ca.vertcat(*forces))
        unconverged.append(bad)
    else:
        tau = problem.joint_torque(x)
    qdd = ca.solve(problem.skeleton.mass_matrix(q), tau - problem.skeleton.bias(q, qd))
    parts, guards = [qd, qdd], []
    for i, (a, s, L, v) in enumerate(zip(problem.actuators, ms, lengths, velocities)):
        checked = getattr(a.muscle, "state_derivative_checked", None)
        if checked is not None:
            d, bad = checked(as_list(s), u[i], L, v)
            unconverged.append(bad)
        else:
            d = a.muscle.state_derivative(as_list(s), u[i], L, v)
        parts.append(ca.vertcat(*d))
        guard = getattr(a.muscle, "explicit_guard_active", None)
        guards.append(guard(as_list(s), L) if guard is not None else 0)
    if contact_parts is not None:
        pgdots, forces = contact_parts
        rates = ca.vertcat(*parts, *[ca.vertcat(v, 0, 0) for v in pgdots])
        force_rates = ca.jtimes(forces, x, rates)
        parts += [ca.vertcat(v, force_rates[2 * i:2 * i + 2]) for i, v in enumerate(pgdots)]
    return _explicit(problem.name, x, u, ca.vertcat(*parts), sum(guards), range(problem.n_dof),
                     problem, unconverged=sum(unconverged))


#: How :func:`build_implicit` differentiates the residual.
JACOBIANS = ("structured", "ad")


def build_implicit(problem: Problem, jacobians: str = "structured", tables: bool = True) -> ImplicitForm:
    """The implicit form of ``problem``.

    ``jacobians``: ``"structured"`` (the default) assembles df/dx, df/dxdot, df/du from
    the problem's parts (:mod:`formulations.forms.jacobians`: each path's derivatives from its
    monomials, each muscle differentiated alone, the chain rule written out); ``"ad"``
    differentiates the whole residual by CasADi's AD. Both give the same patterns and
    values equal to rounding; the structured kernels are smaller and faster (measured in
    the scaling study).

    ``tables``: with structured Jacobians, the compiled kernels take the polynomial
    paths from tables and the RNEA derivatives' pair products from a loop
    (:meth:`ImplicitForm.tabled_kernels`) instead of straight-line code; the form's
    CasADi Functions are the same either way."""
    if jacobians not in JACOBIANS:
        raise ValueError(f"jacobians must be one of {', '.join(map(repr, JACOBIANS))}, got {jacobians!r}")
    x, xdot, u = _symbols(problem)
    if jacobians == "structured" and problem.contact is None:
        # (contact rows are not in the structured assembly: a problem with contact states is
        # differentiated by AD, exact and sparse as well)
        f, J = structured_implicit(problem, x, xdot, u)
        return _implicit(problem.name, x, xdot, u, f, range(problem.n_dof), problem, J,
                         tables=tables)
    q, qd, ms = problem.split(x)
    qdot, qdd, msdot = problem.split(xdot)
    lengths, velocities, _ = problem.path_kinematics(q, qd)
    tau = problem.joint_torque(x)
    # A skeleton with recursive inverse dynamics (3D trees) gives M qdd + b in O(n) without
    # forming M (paper 000's point: the implicit form needs no mass matrix at all).
    ID = getattr(problem.skeleton, "inverse_dynamics", None)
    dyn = ID(q, qd, qdd) if ID is not None else (problem.skeleton.mass_matrix(q) @ qdd
                                                 + problem.skeleton.bias(q, qd))
    parts = [qdot - qd, dyn - tau]
    for i, (a, s, sd, L, v) in enumerate(zip(problem.actuators, ms, msdot, lengths, velocities)):
        parts.append(ca.vertcat(*a.muscle.residual(as_list(s), as_list(sd), u[i], L, v)))
    if problem.contact is not None:
        c = problem.contact_slice
        parts.append(ca.vertcat(*problem.contact.residual(problem.skeleton, q, qd, x[c], xdot[c])))
    return _implicit(problem.name, x, xdot, u, ca.vertcat(*parts), range(problem.n_dof), problem)
