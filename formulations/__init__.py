"""Musculoskeletal problems and the forms built from them.

Layout (lower layers never import higher ones)
-----------------------------------------------
- ``muscles/`` — muscle models (curves, activation and contraction dynamics), one module
  per model; ``skeleton.py`` (planar chains), ``skeleton3d.py`` and ``coupled.py`` (MuJoCo
  trees and their joint couplings) — the skeletons; ``scenario.py`` — initial states and
  excitation schedules.
- ``problem.py`` — the types a problem is made of: :class:`Problem`, ``Actuator``,
  ``MusclePath`` (one source of truth per model; the state layout is written there).
- ``forms.py`` — the builders of the explicit ODE and the implicit DAE forms;
  ``mujoco_form.py`` and ``mujoco_mjcf.py`` (on ``mujoco_base.py``'s contract) — the
  MuJoCo forms; ``mjcf_import.py`` — an MJCF file as a problem; ``scenarios.py`` — the
  default scenarios of imported models.
- ``problems/`` — the built-in problem definitions, one module each.
- ``catalog.py`` — every problem by name and its forms built once per process
  (:func:`get_problem`, :func:`cached_form`); the import registry is read through it.
- ``collocation/`` — direct collocation of any optimal control problem written as data;
  ``redundancy/`` (paper 001) and ``kick_time_optimal.py`` (paper 002) — the optimal
  control problems built on the catalog's problems.
"""

from .catalog import FORMS, PROBLEMS, build_form, cached_form, get_problem
from .scenario import ExcitationSchedule, Scenario

__all__ = ["FORMS", "build_form", "cached_form", "PROBLEMS", "get_problem",
           "ExcitationSchedule", "Scenario"]
