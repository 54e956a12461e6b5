"""Musculoskeletal problems and the forms built from them.

Layout
------
- ``muscles/``  — muscle models (curves, activation and contraction dynamics).
- ``skeleton.py`` — planar chains and their Lagrangian equations of motion.
- ``problems/`` — problem definitions (skeleton + muscles on paths + scenarios).
- ``scenario.py`` — initial states and excitation schedules.
- ``forms.py``  — builders of the explicit ODE and implicit DAE forms.
"""

from .forms import FORMS, build_form, cached_form
from .problems import PROBLEMS, get_problem
from .scenario import ExcitationSchedule, Scenario

__all__ = ["FORMS", "build_form", "cached_form", "PROBLEMS", "get_problem",
           "ExcitationSchedule", "Scenario"]
