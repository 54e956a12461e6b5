"""Fixed-step integration methods: one registry, one step contract, two backends.

Layout
------
- ``base.py`` — the step contract (:class:`FixedStepMethod`), :class:`StepResult`,
  :class:`StepCounters`, :class:`FormMismatchError`;
- ``explicit.py`` — explicit Runge-Kutta tableaus (``explicit_euler``, ``rk4``);
- ``dirk.py`` — DIRK tableaus with a Newton solve per stage (``backward_euler``,
  ``implicit_midpoint``, ``sdirk3``); ``newton.py`` — the shared Newton iteration and LU;
- ``rosenbrock.py`` — Rosenbrock methods on the DAE embedding (``rosenbrock1``, ``ros2``,
  ``rodas3``, ``rodas4``);
- ``mujoco.py`` — MuJoCo's own integrators;
- ``simulate.py`` — :func:`simulate` and the backends (``compiled``, ``vm``);
- ``compiled.py``, ``driver.c``, ``mujoco_loop.c`` — the compiled backend's step loops;
- ``overhead.py`` — kernel costs measured alone, and the harness overhead of a run.

A new method is a subclass of one family with its tableau as class data, added to
:data:`METHODS`; the tests parametrized over the registry then measure its order.
"""

from __future__ import annotations

from .base import (DIVERGENCE_LIMIT, FixedStepMethod, FormMismatchError, StepCounters, StepResult,
                   check_step)
from .dirk import DIRK, SDIRK3, BackwardEuler, ImplicitMidpoint
from .explicit import RK4, ExplicitEuler, ExplicitRungeKutta
from .mujoco import MUJOCO_METHODS, MuJoCoIntegrator
from .rosenbrock import RODAS3, RODAS4, ROS2, Rosenbrock1, RosenbrockDAE
from .simulate import BACKENDS, SimulationResult, check_backend, default_backend, simulate

#: Methods by name.
METHODS: dict[str, type[FixedStepMethod]] = {
    cls.name: cls for cls in (ExplicitEuler, RK4, BackwardEuler, ImplicitMidpoint, SDIRK3, Rosenbrock1, ROS2,
                              RODAS3, RODAS4, *MUJOCO_METHODS)
}

def get_integrator(name: str, form) -> FixedStepMethod:
    """A method by name, bound to ``form``."""
    if name not in METHODS:
        raise ValueError(f"unknown method {name!r}; valid methods: {', '.join(METHODS)}")
    return METHODS[name](form)


__all__ = ["METHODS", "BACKENDS", "get_integrator", "simulate", "SimulationResult",
           "FixedStepMethod", "FormMismatchError", "StepCounters", "StepResult", "check_step",
           "default_backend", "check_backend", "DIVERGENCE_LIMIT", "ExplicitRungeKutta", "DIRK",
           "RosenbrockDAE", "MuJoCoIntegrator", "ExplicitEuler", "RK4", "BackwardEuler",
           "ImplicitMidpoint", "SDIRK3", "Rosenbrock1", "ROS2", "RODAS3", "RODAS4"]
