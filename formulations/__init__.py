"""Musculoskeletal problems and the forms built from them.

Subpackages, lowest layer first (a module imports only from its own layer or lower ones;
``tests/test_architecture.py`` holds it):

- ``support/`` — cache and data locations, notices, the external data directory, parameter
  validation.
- ``muscles/`` — muscle models, one module per model family (the contract in ``base.py``).
- ``skeletons/`` — planar chains, 3D rigid-body trees, trees with joint couplings
  eliminated.
- ``model/`` — what a problem is made of: ``Problem``, ``Actuator``, ``MusclePath``, the
  polynomial paths, scenarios.
- ``kernels/`` — a form's functions as compiled C, and the C compiler with its cache.
- ``forms/`` — where a form is built: the explicit ODE and the implicit DAE, their
  Jacobians, consistent derivatives, equilibria, default scenarios.
  ``collocation/`` — direct collocation of any optimal control problem written as data.
  ``opensim/`` — every OpenSim worker (each in its own process) and its driver.
- ``mjcf_import/`` — any MJCF model as a problem, split by concern.
- ``mujoco/`` — the MuJoCo forms (matched and native) of built-in and imported problems.
- ``problems/`` — the built-in problem definitions, one module each.
- ``catalog.py`` — every problem by name and its forms built once per process.
- ``ocp/`` — the optimal control problems built on the catalog's problems: paper 001's
  muscle redundancy problem, paper 002's time-optimal kick.

The names below are the package's façade, imported on first use, so that importing one
module of the package (a command's parser, the compiler) does not build the catalog.
"""

_CATALOG = ("FORMS", "PROBLEMS", "build_form", "cached_form", "get_problem")
_SCENARIO = ("ExcitationSchedule", "Scenario")

__all__ = [*_CATALOG, *_SCENARIO]


def __getattr__(name: str):
    if name in _CATALOG:
        from . import catalog  # deferred: the catalog imports every problem, casadi and mujoco

        return getattr(catalog, name)
    if name in _SCENARIO:
        from .model import scenario  # deferred: the façade imports nothing until a name is used

        return getattr(scenario, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
