"""Problem definitions: each module is one problem's single source of truth.

- :mod:`~formulations.problems.kick` — paper 002's 2-DOF 5-muscle kicking leg.
- :mod:`~formulations.problems.kick_compliant` — the same leg with compliant De Groote muscles.
- :mod:`~formulations.problems.single_mtu` — one De Groote muscle-tendon unit on a hinge.
- :mod:`~formulations.problems.stiff_arm` — a planar arm-shoulder chain as stiff as paper 000's.
- :mod:`~formulations.problems.chain` — a scalable family (``chain_n<N>_m<M>``: N segments,
  M muscles per joint), built as MJCF and imported like a user's model; ``chain_n4_m2`` is
  in :data:`PROBLEMS`, any other size by name through :func:`get_problem`.

Add a problem by writing a module with a ``build() -> Problem`` function and listing it
in :data:`PROBLEMS`.
"""

from __future__ import annotations

from functools import lru_cache

import re

from . import chain, kick, kick_compliant, single_mtu, stiff_arm
from .base import Actuator, MusclePath, Problem

#: Built-in problems by name.
PROBLEMS = {
    "kick": kick.build,
    "kick_compliant": kick_compliant.build,
    "single_mtu": single_mtu.build,
    "stiff_arm": stiff_arm.build,
    "chain_n4_m2": lambda: chain.chain_model(4, 2),
}

_CHAIN = re.compile(r"chain_n(\d+)_m(\d+)(_rigid)?$")


def is_problem(name: str) -> bool:
    """A built-in problem or a member of the ``chain`` family."""
    return name in PROBLEMS or bool(_CHAIN.match(name))


@lru_cache(maxsize=None)
def get_problem(name: str) -> Problem:
    """A built-in problem by name; unknown names are rejected with the valid ones."""
    if name in PROBLEMS:
        return PROBLEMS[name]()
    m = _CHAIN.match(name)
    if m:
        return chain.chain_model(int(m.group(1)), int(m.group(2)), "rigid" if m.group(3) else "compliant")
    raise ValueError(f"unknown problem {name!r}; valid problems: {', '.join(PROBLEMS)} "
                     f"(and chain_n<N>_m<M> of any size)")


__all__ = ["PROBLEMS", "get_problem", "is_problem", "Problem", "Actuator", "MusclePath"]
