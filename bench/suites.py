"""Suites: named lists of cases, kept as data.

- ``quick``: every built-in problem, both forms, fixed-step methods at two steps
  against the stiff reference. Needs no external data; a few tens of seconds.
"""

from __future__ import annotations

from formulations.problems import PROBLEMS

from .integrators import INTEGRATORS
from .runner import Case

QUICK_STEPS = (1e-3, 1e-4)  # s


def quick() -> list[Case]:
    cases = []
    for problem in PROBLEMS:
        for method, cls in INTEGRATORS.items():
            for step in QUICK_STEPS:
                cases.append(Case(problem=problem, form=cls.form_kind, method=method, step=step))
    return cases


#: Suites by name.
SUITES = {
    "quick": quick,
}


def get_suite(name: str) -> list[Case]:
    if name not in SUITES:
        raise ValueError(f"unknown suite {name!r}; valid suites: {', '.join(SUITES)}")
    return SUITES[name]()
