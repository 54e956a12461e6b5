"""The step contract every fixed-step method follows, and the types it returns.

A method is a class with class data (its tableau, ``order``, stability properties) and
one method of its own, ``_step_impl``. What a method must provide (the contract; scipy's
``_ivp/base.py`` is the model):

1. ``name``, ``order`` (declared order of accuracy; the tests measure it), ``form_kind``
   (``"explicit"``, ``"implicit"`` or ``"mujoco"``: the form it integrates), ``family``
   (the step loop that runs it: ``erk``, ``dirk``, ``rosenbrock`` and ``mujoco`` have C
   loops), ``l_stable`` and ``a_stable`` (stability properties the tests check),
   ``description``. A method is bound to a form by
   :func:`bench.methods.registry.get_integrator`, which refuses another kind of form with
   :class:`FormMismatchError` at once, naming the methods that would work. The registry
   collects every method class defined in the family modules, so a new method is its
   class in its family's module, nothing more.
2. ``init(t0, x0, excitation) -> (solver_state, StepResult)``: called once before the
   first step. Methods that carry more than x build their solver state here (the
   Rosenbrock methods: a consistent xdot; the DIRK methods: the Newton predictor). A
   failed initialisation is a ``StepResult`` with status ``not_converged``, not an
   exception.
3. ``_step_impl(t, x, h, excitation, solver_state, counters) -> (x_next, solver_state,
   status)``: advance from t to t + h with a fixed step h; ``excitation`` is the
   scenario's :class:`~formulations.model.scenario.ExcitationSchedule`; ``counters`` is a
   :class:`StepCounters` the method increments for every kernel call it makes. Status is
   one of :data:`STEP_STATUSES`; the method does not raise on numerical failure.
4. The public ``step(...)`` (do not override) does the bookkeeping: it calls
   ``_step_impl``, then declares the step ``unstable`` if x_next is not finite or beyond
   :data:`DIVERGENCE_LIMIT`, and returns a :class:`StepResult`. Solver state goes in and
   out explicitly: a restart from another state is a new ``init``, never a hidden check.

The compiled backend (:mod:`bench.methods.compiled`) runs the same families from the same
class data in C, with the same operations, so the two backends agree to rounding.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np

from mskbench.formulations.forms.consistent import consistent_state_derivative

#: States beyond this magnitude count as diverged (no state of these problems comes close).
DIVERGENCE_LIMIT = 1e6

#: Outcomes of one step. ``inner_not_converged``: an inner solve of the model itself (the
#: explicit form's fiber-velocity iteration) did not converge.
STEP_STATUSES = ("ok", "unstable", "newton_not_converged", "singular", "inner_not_converged")


class FormMismatchError(ValueError):
    """A method was handed a form it cannot integrate (see :func:`~bench.methods.registry.require_form`)."""


@dataclass
class StepCounters:
    """Kernel calls made by a method (per step, or summed over a run).

    The order of the fields is the order of the compiled driver's counter array.

    Attributes
    ----------
    rhs : int
        Explicit-form evaluations F(x, u).
    jacobians : int
        Evaluations of (f, df/dx, df/dxdot, df/du) (Rosenbrock: one per step; DIRK: one
        per Newton iteration).
    residual : int
        Evaluations of f alone.
    factorizations : int
        LU factorisations of an iteration matrix.
    linear_solves : int
        Solves with a factorised matrix.
    newton_iterations : int
    mj_steps : int
        MuJoCo ``mj_step`` calls.
    """

    rhs: int = 0
    jacobians: int = 0
    residual: int = 0
    factorizations: int = 0
    linear_solves: int = 0
    newton_iterations: int = 0
    mj_steps: int = 0

    #: Counters that are kernel calls with a cost of their own (see bench.methods.overhead).
    KERNELS = ("rhs", "jacobians", "residual", "factorizations", "linear_solves", "mj_steps")

    def add(self, other: "StepCounters") -> None:
        for f in fields(self):
            setattr(self, f.name, getattr(self, f.name) + getattr(other, f.name))

    def as_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def from_array(cls, values) -> "StepCounters":
        names = [f.name for f in fields(cls)]
        return cls(**{n: int(v) for n, v in zip(names, values)})


@dataclass(frozen=True)
class StepResult:
    """What one step (or an initialisation) did.

    Attributes
    ----------
    status : str
        One of :data:`STEP_STATUSES`.
    message : str
    counters : StepCounters
    info : dict
        Method-specific details (e.g. how the consistent initialisation went).
    """

    status: str = "ok"
    message: str = ""
    counters: StepCounters = field(default_factory=StepCounters)
    info: dict = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return self.status == "ok"


def consistent_start(form, x0, u0) -> tuple[np.ndarray, StepResult]:
    """A state derivative consistent with f(x0, xdot0, u0) = 0 and the start's StepResult:
    the Rosenbrock methods' solver state, the one-iteration methods' first predictor."""
    guess = getattr(form, "explicit_guess", None)
    z, info = consistent_state_derivative(form, np.asarray(x0, float), u0, guess)
    msg = "" if info["converged"] else (f"consistent initialisation failed: max |f(x0, xdot0, u0)| "
                                        f"= {info['residual']:.3g}")
    return z, StepResult(status="ok" if info["converged"] else "newton_not_converged", message=msg,
                         info={"consistent_init_" + k: v for k, v in info.items()})


def diverged(x: np.ndarray) -> bool:
    """True if x is not finite or beyond :data:`DIVERGENCE_LIMIT`."""
    return not np.all(np.isfinite(x)) or float(np.max(np.abs(x))) > DIVERGENCE_LIMIT


class FixedStepMethod:
    """Base class of every method; see the module docstring for the contract."""

    name: str = ""
    order: int = 0
    form_kind: str = ""
    family: str = ""
    description: str = ""
    l_stable: bool = False
    a_stable: bool = False
    #: ``dense``, ``sparse`` or ``schur`` (implicit methods; set by :func:`~bench.methods.simulate`).
    linear_solver: str = "dense"

    def __init__(self, form):
        """Bind the method to ``form`` (of kind :attr:`form_kind`: checked by
        :func:`~bench.methods.registry.get_integrator`)."""
        self.form = form

    def init(self, t0: float, x0: np.ndarray, excitation):
        """Solver state before the first step (default: none)."""
        return None, StepResult()

    def _step_impl(self, t, x, h, excitation, state, counters):
        raise NotImplementedError

    def step(self, t: float, x: np.ndarray, h: float, excitation, state):
        """Advance one step; returns (x_next, state, StepResult). Do not override."""
        counters = StepCounters()
        x_next, state, status = self._step_impl(t, x, h, excitation, state, counters)
        if status != "unstable" and diverged(x_next):
            status = "unstable"
        return x_next, state, StepResult(status=status, counters=counters)


def check_step(step) -> float:
    """A fixed step in s, or ValueError naming the argument."""
    if isinstance(step, bool) or not isinstance(step, (int, float)) or not math.isfinite(step) or step <= 0:
        raise ValueError(f"step must be a finite number of seconds > 0, got {step!r}")
    return float(step)
