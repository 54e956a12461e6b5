"""A suite narrowed to what a run asks for: ``--problem``, ``--method``, ``--scenario``.

- :func:`select_problems`: the sweeps and studies of the named problems (a study over
  several problems keeps the named ones); a problem the suite does not hold (an imported
  model, a chain size, an MJCF file) gets every method on the suite's grid;
- :func:`select_methods`: the sweeps of the named methods, and the studies every method's
  cost is read against (the scaling study);
- :func:`on_scenario`: the sweeps and multi-problem studies on another scenario, which
  every selected problem must have.

Bad selections raise :class:`~bench.harness.options.UsageError` naming what would work.
"""

from __future__ import annotations

from dataclasses import replace

from mskbench.formulations.catalog import get_problem
from mskbench.formulations.ocp.redundancy import REDUNDANCY_PROBLEMS

from ..studies import MultiProblemStudy, Study
from .options import UsageError
from .suites import problem_sweeps


def study_problems(items) -> set:
    """Names only studies solve (the redundancy problems, the time-optimal kick, the costate
    checks): ``--problem`` takes them as they are, not as problems of the catalog."""
    return set(REDUNDANCY_PROBLEMS) | {s.problem for s in items if isinstance(s, Study)
                                       and not isinstance(s, MultiProblemStudy)}


def select_problems(items, suite: str, problems) -> list:
    """The items of ``problems`` (see the module docstring)."""
    if not problems:
        return list(items)
    names = set(problems)
    kept = []
    for item in items:
        if isinstance(item, Study):
            item = item.select(names)
            if item is not None:
                kept.append(item)
        elif item.problem in names:
            kept.append(item)
    held = {s.problem for s in kept if not isinstance(s, MultiProblemStudy)}
    only_studies = study_problems(items)
    for p in problems:  # a problem the suite does not hold: every method, the suite's grid
        if p not in held and p not in only_studies:
            kept += problem_sweeps(suite, p)
    return kept


def select_methods(items, methods) -> list:
    """The sweeps of ``methods`` and the studies kept whatever the methods (see the module docstring)."""
    if not methods:
        return list(items)
    return [s for s in items if (s.with_every_method if isinstance(s, Study) else s.method in methods)]


def on_scenario(items, scenario: str) -> list:
    """The sweeps (and the studies over several problems) on ``scenario`` of their problems;
    every selected problem must have it."""
    if not items:
        return items
    names = set()
    for s in items:
        if not isinstance(s, Study):
            names.add(s.problem)
        elif isinstance(s, MultiProblemStudy):
            names.update(s.problems)
    lacking = {}
    for name in sorted(names):
        try:
            have = tuple(get_problem(name).scenarios)
        except Exception:  # a problem that cannot load: its sweeps are recorded as such later
            continue
        if scenario not in have:
            lacking[name] = have
    if lacking:
        detail = "; ".join(f"{n} has {', '.join(h)}" for n, h in lacking.items())
        raise UsageError(f"--scenario {scenario!r} is not a scenario of every selected problem ({detail}); "
                         f"select problems that share it with --problem")
    out = []
    for s in items:
        if isinstance(s, Study):
            try:
                s = s.on_scenario(scenario)
            except ValueError as exc:
                raise UsageError(str(exc)) from None
        else:
            s = replace(s, scenario=scenario)
        out.append(s)
    return out
