"""Problem definitions: each module is one problem's single source of truth.

- :mod:`~formulations.problems.kick` — paper 002's 2-DOF 5-muscle kicking leg.
- :mod:`~formulations.problems.kick_compliant` — the same leg with compliant De Groote muscles.
- :mod:`~formulations.problems.single_mtu` — one De Groote muscle-tendon unit on a hinge.
- :mod:`~formulations.problems.stiff_arm` — a planar arm-shoulder chain as stiff as paper 000's.

Add a problem by writing a module with a ``build() -> Problem`` function and listing it
in :data:`PROBLEMS`.
"""

from __future__ import annotations

from functools import lru_cache

from . import kick, kick_compliant, single_mtu, stiff_arm
from .base import Actuator, MusclePath, Problem

#: Built-in problems by name.
PROBLEMS = {
    "kick": kick.build,
    "kick_compliant": kick_compliant.build,
    "single_mtu": single_mtu.build,
    "stiff_arm": stiff_arm.build,
}


@lru_cache(maxsize=None)
def get_problem(name: str) -> Problem:
    """A built-in problem by name; unknown names are rejected with the valid ones."""
    if name not in PROBLEMS:
        raise ValueError(f"unknown problem {name!r}; valid problems: {', '.join(PROBLEMS)}")
    return PROBLEMS[name]()


__all__ = ["PROBLEMS", "get_problem", "Problem", "Actuator", "MusclePath"]
