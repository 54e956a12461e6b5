"""Problem definitions: each module is one problem's single source of truth.

- :mod:`~formulations.problems.kick` — paper 002's 2-DOF 5-muscle kicking leg.
- :mod:`~formulations.problems.kick_compliant` — the same leg with compliant De Groote muscles.
- :mod:`~formulations.problems.single_mtu` — one De Groote muscle-tendon unit on a hinge.
- :mod:`~formulations.problems.stiff_arm` — a planar arm-shoulder chain as stiff as paper 000's.
- :mod:`~formulations.problems.chain` — a scalable family (``chain_n<N>_m<M>``: N segments,
  M muscles per joint), built as MJCF and imported like a user's model; ``chain_n4_m2`` is
  in :data:`PROBLEMS`, any other size by name through :func:`get_problem`.
- :mod:`~formulations.problems.imported` — MyoSuite's models by name (``myoelbow``,
  ``myohand``, ``myoarm``, ``myolegs``; they need ``--data``) and the user's imported MJCF
  models (``mskbench import PATH``), resolved by :func:`get_problem` like the others.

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
    """A built-in problem, a member of the ``chain`` family, a MyoSuite model or a registered import."""
    from .imported import MYOSUITE, registry

    return name in PROBLEMS or bool(_CHAIN.match(name)) or name in MYOSUITE or name in registry()


def is_imported(name: str) -> bool:
    """A problem imported from MJCF (chain family, MyoSuite, registry): its scenarios are the
    defaults of :mod:`formulations.scenarios`, known without loading it."""
    from .imported import MYOSUITE, registry

    return bool(_CHAIN.match(name)) or name in MYOSUITE or (name not in PROBLEMS and name in registry())


def default_scenario(name: str) -> str:
    """The scenario a problem runs when none is named."""
    return "ramp" if is_imported(name) else next(iter(get_problem(name).scenarios))


def scenario_duration(name: str, scenario: str | None) -> float:
    """Duration (s) of ``scenario`` of problem ``name``; imported models are not loaded."""
    if is_imported(name):
        from ..scenarios import DURATIONS

        sc = scenario or "ramp"
        if sc not in DURATIONS:
            raise ValueError(f"problem {name!r} has scenarios {', '.join(DURATIONS)}, not {sc!r}")
        return DURATIONS[sc]
    return get_problem(name).scenario(scenario).duration


def problem_names() -> list:
    """Every name :func:`get_problem` accepts, but the chain family's (listed as a pattern)."""
    from .imported import MYOSUITE, registry

    return [*PROBLEMS, *MYOSUITE, *registry()]


def get_problem(name: str) -> Problem:
    """A problem by name; unknown names are rejected with the valid ones.

    Built-in problems, ``chain_n<N>_m<M>[_rigid]``, MyoSuite's models (raise
    :class:`~formulations.redundancy.DataUnavailable` without ``MSKBENCH_DATA``) and the
    models registered by ``mskbench import``.
    """
    from .imported import imported_problem

    if name in PROBLEMS:
        return _builtin(name)
    m = _CHAIN.match(name)
    if m:
        return chain.chain_model(int(m.group(1)), int(m.group(2)), "rigid" if m.group(3) else "compliant")
    p = imported_problem(name)
    if p is not None:
        return p
    raise ValueError(f"unknown problem {name!r}; valid problems: {', '.join(problem_names())} "
                     f"(and chain_n<N>_m<M> of any size; import an MJCF model with `mskbench import PATH`)")


@lru_cache(maxsize=None)
def _builtin(name: str) -> Problem:
    return PROBLEMS[name]()


__all__ = ["PROBLEMS", "get_problem", "is_problem", "is_imported", "problem_names", "default_scenario",
           "scenario_duration", "Problem", "Actuator", "MusclePath"]
