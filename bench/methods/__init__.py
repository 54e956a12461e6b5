"""Fixed-step integration methods: one registry, one step contract, two backends.

Layout (each module imports only those above it in this list)
--------------------------------------------------------------
- ``base.py`` — the step contract (:class:`FixedStepMethod`), :class:`StepResult`,
  :class:`StepCounters`, :class:`FormMismatchError`;
- ``lu.py`` < ``schur.py`` < ``newton.py`` — LU factorisations, block elimination of the
  muscle states, and the Newton iteration shared by the implicit methods;
- the families, each method its tableau as class data: ``explicit.py`` (explicit
  Runge-Kutta: ``explicit_euler``, ``rk4``), ``dirk.py`` (DIRK with a Newton solve per
  stage: ``backward_euler``, ``implicit_midpoint``, ``sdirk3``), ``rosenbrock.py``
  (Rosenbrock methods on the DAE embedding: ``rosenbrock1``, ``ros2``, ``rodas3``,
  ``rodas4``), ``mujoco.py`` (MuJoCo's own integrators);
- ``registry.py`` — :data:`METHODS` (collected from the family modules),
  :func:`get_integrator` and the one method-vs-form check (:func:`require_form`);
- ``compiled.py``, ``driver.c``, ``mujoco_loop.c`` — the compiled backend's step loops;
- ``overhead.py`` — kernel costs measured alone, and the harness overhead of a run;
- ``linear_solver.py`` — the implicit methods' linear solver, ``auto`` measured;
- ``simulate.py`` — :func:`simulate` and the backends (``compiled``, ``vm``);
- ``adaptive.py`` — the error-controlled solvers (CVODES, IDAS, scipy) over tolerances.

A new method is a subclass of one family with its tableau as class data, written in the
family's module; the registry collects it, and the tests parametrized over the registry
measure its order on both backends.
"""

from __future__ import annotations

from .base import DIVERGENCE_LIMIT, FixedStepMethod, FormMismatchError, StepCounters, StepResult, check_step
from .dirk import DIRK, SDIRK3, BackwardEuler, ImplicitMidpoint
from .explicit import RK4, ExplicitEuler, ExplicitRungeKutta
from .mujoco import MuJoCoIntegrator
from .registry import METHODS, get_integrator, method_class, methods_for, require_form
from .rosenbrock import RODAS3, RODAS4, ROS2, Rosenbrock1, RosenbrockDAE
from .simulate import BACKENDS, SimulationResult, check_backend, default_backend, simulate

__all__ = ["METHODS", "BACKENDS", "get_integrator", "method_class", "methods_for", "require_form",
           "simulate", "SimulationResult", "FixedStepMethod", "FormMismatchError", "StepCounters",
           "StepResult", "check_step", "default_backend", "check_backend", "DIVERGENCE_LIMIT",
           "ExplicitRungeKutta", "DIRK", "RosenbrockDAE", "MuJoCoIntegrator", "ExplicitEuler", "RK4",
           "BackwardEuler", "ImplicitMidpoint", "SDIRK3", "Rosenbrock1", "ROS2", "RODAS3", "RODAS4"]
