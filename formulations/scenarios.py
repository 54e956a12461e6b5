"""Default scenarios for imported models: paper 000's test at a level that keeps joints in range.

Every imported model (and the ``chain`` family) gets

- ``ramp``: paper 000's test (section 3.2): from the passive equilibrium, all excitations
  ramp to a level e by 0.2 s, hold until 2.0 s, switch off (in 1 ms), continue to 4.0 s;
- ``ramp_short``: the same shape in 1 s (ramp by 0.1 s, hold to 0.5 s), for quick runs.

Paper 000 gives no level. We take the largest e of :data:`LEVELS` whose static
equilibrium f(x, 0, e) = 0, reached by pseudo-transient continuation from the passive one
(:func:`formulations.equilibrium.static_equilibrium`, i.e. where the held posture
settles), has every coordinate within its range with a margin of :data:`MARGIN` of the
range: co-contraction then moves joints towards that posture without driving them
into their limits. The passive equilibrium itself may rest on limits (a hand under
gravity). The level and the two equilibria's positions in their ranges are in the
scenario's description; a model whose passive equilibrium cannot be found raises
:class:`ScenarioError` naming the residual.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .scenario import ExcitationSchedule, Scenario

LEVELS = (0.5, 0.3, 0.2, 0.1, 0.05, 0.02, 0.01)
MARGIN = 0.02


class ScenarioError(RuntimeError):
    """No passive equilibrium: the model cannot start paper 000's test at rest."""


def _range_use(problem, x) -> np.ndarray:
    lo = np.array([b[0] for b in problem.coordinate_bounds])
    hi = np.array([b[1] for b in problem.coordinate_bounds])
    return (np.asarray(x)[:problem.n_dof] - lo) / (hi - lo)


def passive_equilibrium(problem, implicit):
    """(x_eq, info) of f(x, 0, 0) = 0 from the reference posture (clipped into the ranges)."""
    from .equilibrium import static_equilibrium

    lo = np.array([b[0] for b in problem.coordinate_bounds])
    hi = np.array([b[1] for b in problem.coordinate_bounds])
    q0 = np.array([j.ref for j in problem.coupled.independent_joints]) if getattr(problem, "coupled", None) \
        else (lo + hi) / 2
    guess = problem.initial_state(np.clip(q0, lo, hi), activation=0.0)
    x, info = static_equilibrium(implicit, guess)
    if not info["converged"]:
        raise ScenarioError(f"{problem.name}: no passive equilibrium (max |f| = {info['residual']:.3g} "
                            f"after {info['method']})")
    return x, info


def choose_level(problem, implicit, x_rest) -> tuple[float, np.ndarray | None]:
    """The largest level of :data:`LEVELS` whose held posture stays in range (see module
    docstring); (level, its equilibrium) or (smallest level, None) if none does."""
    from .equilibrium import static_equilibrium

    rest = _range_use(problem, x_rest)
    for level in LEVELS:
        x, info = static_equilibrium(implicit, x_rest, np.full(problem.n_muscles, level))
        if info["converged"] and _in_range(rest, _range_use(problem, x)):
            return level, x
    return LEVELS[-1], None


def _in_range(rest, held) -> bool:
    """Every coordinate held within MARGIN of its range, or, where it rested outside the
    margin already (on a limit), no further out than it rested."""
    inside = (held >= MARGIN) & (held <= 1 - MARGIN)
    out = lambda u: np.maximum(0, np.maximum(MARGIN - u, u - (1 - MARGIN)))  # noqa: E731
    rested_out = out(rest) > 0
    return bool(np.all(inside | (rested_out & (out(held) <= out(rest) + 1e-9))))


def paper000_scenarios(problem, x_rest, level, *, note=""):
    """``ramp`` and ``ramp_short`` builders for ``problem.scenarios``."""
    n = problem.n_muscles
    x0 = tuple(float(v) for v in x_rest)

    def make(name, ramp_end, hold_end, duration):
        def build(p):
            sched = ExcitationSchedule(times=(0.0, ramp_end, hold_end, hold_end + 1e-3, duration),
                                       values=((0.0,) * n, (level,) * n, (level,) * n, (0.0,) * n, (0.0,) * n))
            return Scenario(name=name, duration=duration, initial_state=x0, excitation=sched,
                            description=(f"paper 000's test: from the passive equilibrium, all "
                                         f"excitations ramp to {level:g} by {ramp_end} s, hold to "
                                         f"{hold_end} s, switch off; {duration} s. {note}").strip())
        return build
    return {"ramp": make("ramp", 0.2, 2.0, 4.0), "ramp_short": make("ramp_short", 0.1, 0.5, 1.0)}


def with_default_scenarios(problem):
    """``problem`` with the default scenarios (the same frozen problem, scenarios filled)."""
    from .forms import build_implicit

    implicit = build_implicit(problem)
    x_rest, info = passive_equilibrium(problem, implicit)
    level, x_hold = choose_level(problem, implicit, x_rest)
    rest = _range_use(problem, x_rest)
    note = (f"Level {level:g}: the largest of {list(LEVELS)} whose held posture keeps every "
            f"coordinate in range" + ("" if x_hold is not None else " (none did: the smallest)")
            + f"; at rest coordinates use {rest.min():.2f} to {rest.max():.2f} of their ranges"
            + (f", held {_range_use(problem, x_hold).min():.2f} to {_range_use(problem, x_hold).max():.2f}"
               if x_hold is not None else "") + ".")
    scenarios = paper000_scenarios(problem, x_rest, level, note=note)
    problem.scenarios.clear()
    problem.scenarios.update(scenarios)
    object.__setattr__(problem, "_implicit_cache", implicit)
    return problem
