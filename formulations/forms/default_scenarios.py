"""Default scenarios for imported models: paper 000's test at a level that keeps joints in range.

Every imported model (and the ``chain`` family) gets

- ``ramp``: paper 000's test (section 3.2): from the passive equilibrium, all excitations
  ramp to a level e by 0.2 s, hold until 2.0 s, switch off (in 1 ms), continue to 4.0 s;
- ``ramp_short``: the same shape in 1 s (ramp by 0.1 s, hold to 0.5 s), for quick runs.

Paper 000 gives no level. The level is chosen, in this order:

1. **uniform**: the largest e of :data:`LEVELS`, at least :data:`MIN_UNIFORM_LEVEL`, whose
   static equilibrium f(x, 0, e) = 0, reached by pseudo-transient continuation from the
   passive one (:func:`formulations.forms.equilibrium.static_equilibrium`, i.e. where the held
   posture settles), has every coordinate within its range with a margin of
   :data:`MARGIN` (a coordinate that rests on a limit, as a hand under gravity, may stay
   there): co-contraction then moves joints towards that posture without driving them
   into their limits;
2. **a per-muscle pattern** (:func:`posture_pattern`, static optimisation) when no
   uniform level that large does: the excitations nearest :data:`PATTERN_BASE` holding a
   posture between rest and mid-range, if the system settles there from rest (measured:
   ``chain_n4_m2`` and ``myolegs`` take this; the uniform levels allowed only 0.02 and
   0.01);
3. **uniform, touching limits softly**: the largest e whose held joints go at most
   :data:`SOFT_LIMIT` of their range beyond a limit (measured: ``myohand`` and
   ``myoarm``, where every uniform level from 0.05 drives fingers into their limits as
   flexors outweigh extensors, and the patterns' postures are not where the fingers
   settle from rest: the held equilibria found are not reached);
4. otherwise the smallest level, said so.

What was chosen and where the equilibria lie in the ranges is in the scenario's
description; a model whose passive equilibrium cannot be found raises
:class:`ScenarioError` naming the residual.
"""

from __future__ import annotations

from dataclasses import replace

import casadi as ca
import numpy as np

from .equilibrium import static_equilibrium
from .builders import build_implicit
from ..model.problem import COORDINATE_UNITS
from ..model.scenario import ExcitationSchedule, Scenario

LEVELS = (0.5, 0.3, 0.2, 0.1, 0.05, 0.02, 0.01)
#: Beyond a limit by at most this share of the range, a held joint touches it softly (the
#: limit torques are smooth springs; the last resort of :func:`with_default_scenarios`).
SOFT_LIMIT = 0.05
#: Uniform levels below this do not move a model enough: the per-muscle pattern is used.
MIN_UNIFORM_LEVEL = 0.1
#: lambda of the pattern's target posture q_rest + lambda (q_mid - q_rest), tried in order.
PATTERN_STEPS = (0.5, 0.25, 0.1)
#: The co-contraction the pattern's excitations stay close to.
PATTERN_BASE = 0.1
#: Weight of the excitations' distance to PATTERN_BASE against the posture's to its target.
PATTERN_WEIGHT = 0.01
#: The default scenarios' durations, s (known before a model is loaded: suites check steps).
DURATIONS = {"ramp": 4.0, "ramp_short": 1.0}
MARGIN = 0.02


class ScenarioError(RuntimeError):
    """No passive equilibrium: the model cannot start paper 000's test at rest."""


def _range_use(problem, x) -> np.ndarray:
    lo = np.array([b[0] for b in problem.coordinate_bounds])
    hi = np.array([b[1] for b in problem.coordinate_bounds])
    return (np.asarray(x)[:problem.n_dof] - lo) / (hi - lo)


#: Within this share of its range from a limit (or beyond it), a coordinate rests on its
#: limit: the limit torques, not the model, hold it there.
AT_LIMIT = 0.005


def _quantity(problem, i, value) -> str:
    """Coordinate ``i``'s value in its unit: deg for a rotation, mm for a translation."""
    unit, scale = COORDINATE_UNITS[problem.coordinate_kinds[i]]
    return f"{scale * value:.4g} {unit}"


def at_limits(problem, x) -> list[tuple[int, str]]:
    """(coordinate, "name at V (its lower limit L)") of each coordinate of ``x`` resting on
    a limit (:data:`AT_LIMIT`)."""
    out = []
    use = _range_use(problem, x)
    coupled = getattr(problem, "coupled", None)
    limited = ([j.range is not None for j in coupled.independent_joints] if coupled is not None
               else [True] * problem.n_dof)
    for i, u in enumerate(use):
        if AT_LIMIT < u < 1 - AT_LIMIT or not limited[i]:  # an unlimited joint has no limit to rest on
            continue
        side = 0 if u <= AT_LIMIT else 1
        out.append((i, f"{problem.coordinate_names[i]} at {_quantity(problem, i, float(x[i]))} (its "
                       f"{('lower', 'upper')[side]} limit "
                       f"{_quantity(problem, i, problem.coordinate_bounds[i][side])})"))
    return out


def passive_equilibrium(problem, implicit):
    """(x_eq, info) of f(x, 0, 0) = 0 from the reference posture (clipped into the ranges).

    A rest posture with a translation on its limit is the body fallen onto its joint-limit
    springs (a floating base kept with ``--no-weld``, nothing holding it up): refused,
    naming the coordinates. Rotations resting on a limit (a forearm hanging on its elbow
    stop) are allowed and listed in ``info["at_limits"]``."""
    lo = np.array([b[0] for b in problem.coordinate_bounds])
    hi = np.array([b[1] for b in problem.coordinate_bounds])
    q0 = np.array([j.ref for j in problem.coupled.independent_joints]) if getattr(problem, "coupled", None) \
        else (lo + hi) / 2
    guess = problem.initial_state(np.clip(q0, lo, hi), activation=0.0)
    x, info = static_equilibrium(implicit, guess)
    limits = at_limits(problem, x)
    if not info["converged"]:
        r = np.abs(np.asarray(implicit.newton_system(x, np.zeros_like(x), np.zeros(problem.n_muscles),
                                                     1.0, 0.0)[0], float)).ravel()
        k = int(np.argmax(r))
        names, n = problem.state_names, problem.n_dof
        row = (f"{problem.coordinate_names[k]}'s velocity (not at rest)" if k < n else
               f"the equation of motion of {problem.coordinate_names[k - n]}" if k < 2 * n else
               f"the equation of {names[k]}")
        beyond = [problem.coordinate_names[i] for i, _ in limits]
        if getattr(problem, "opensim_coordinates", ()):   # an OpenSim import: its muscles are the file's
            fix = (f"; nothing holds {', '.join(beyond)} up under gravity: hold them (`mskbench import "
                   f"{getattr(problem, 'source', 'MODEL.osim')} --hold {' '.join(beyond)}`)" if beyond else "")
        else:
            fix = ("; with compliant tendons, import with rigid ones (--tendon rigid) or with MuJoCo's own "
                   "muscles (--muscle mujoco)" if any(len(a.muscle.state_names) > 1 for a in problem.actuators)
                   else "")
        raise ScenarioError(
            f"{problem.name}: no passive equilibrium: the largest residual, {r[k]:.3g}, is in {row} "
            f"after {info['method']}" + (f"; where it stopped, {'; '.join(t for _, t in limits)}"
                                         if limits else "") + fix)
    slides = [t for i, t in limits if problem.coordinate_kinds[i] == "translation"]
    if slides:
        raise ScenarioError(
            f"{problem.name}: at rest the body lies on its joint-limit springs: {'; '.join(slides)}. "
            f"Nothing holds it up (contact is off in the forms): weld its floating base (drop "
            f"--no-weld), or give the model a support (an equality or a spring) that holds it")
    info = dict(info, at_limits=tuple(t for _, t in limits))
    return x, info


def _muscle_state_bounds(problem):
    """Bounds of the muscle states in the pattern's NLP (activation in [0, 1], normalised
    fiber length where the fiber-tendon equilibrium is defined)."""
    lo, hi = [], []
    for a in problem.actuators:
        for name in a.muscle.state_names:
            if name == "activation":
                lo.append(0.0), hi.append(1.0)
            elif name == "fiber_length_norm":
                w = getattr(a.muscle, "fiber_width", 0.0) / a.muscle.optimal_fiber_length
                lo.append(max(1.001 * w, 0.05)), hi.append(3.0)
            else:
                lo.append(-np.inf), hi.append(np.inf)
    return np.array(lo), np.array(hi)


def posture_pattern(problem, implicit, x_rest, base: float = PATTERN_BASE):
    """Per-muscle excitations holding a posture between rest and mid-range (see module
    docstring): (excitations, held state, lambda) or None if no lambda of
    :data:`PATTERN_STEPS` gives one whose held posture stays in range.

    For the target q* = q_rest + lambda (q_mid - q_rest), IPOPT finds the posture q (within
    the ranges' inner 1 - 2 MARGIN), the excitations e in [0, 1] and the muscle states s
    minimising  sum ((q - q*) / range)^2 + PATTERN_WEIGHT sum (e - base)^2  subject to
    static equilibrium f((q, 0, s), 0, e) = 0 (a joint no muscle spans goes where the
    others and gravity leave it). The posture the system then settles to from rest under
    e (:func:`~formulations.forms.equilibrium.static_equilibrium`) must keep every coordinate in
    range, as for a uniform level.
    """
    nq, nm, nx = problem.n_dof, problem.n_muscles, problem.n_states
    lo = np.array([b[0] for b in problem.coordinate_bounds])
    hi = np.array([b[1] for b in problem.coordinate_bounds])
    width = hi - lo
    q_rest = np.asarray(x_rest[:nq], float)
    rest = _range_use(problem, x_rest)
    q, s, e = ca.SX.sym("q", nq), ca.SX.sym("s", nx - 2 * nq), ca.SX.sym("e", nm)
    target = ca.SX.sym("target", nq)
    x = ca.vertcat(q, ca.DM.zeros(nq), s)
    g = implicit.residual(x, ca.DM.zeros(nx), e)[nq:]  # the first rows, qd - dq/dt, vanish
    f = ca.sumsqr((q - target) / width) + PATTERN_WEIGHT * ca.sumsqr(e - base)
    solver = ca.nlpsol("pattern", "ipopt", {"x": ca.vertcat(q, s, e), "p": target, "f": f, "g": g},
                       {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                        "show_eval_warnings": False,
                        "ipopt.max_iter": 500})
    inner_lo, inner_hi = lo + MARGIN * width, hi - MARGIN * width
    s_lo, s_hi = _muscle_state_bounds(problem)
    for lam in PATTERN_STEPS:
        q_star = np.clip(q_rest + lam * (0.5 * (lo + hi) - q_rest), inner_lo, inner_hi)
        guess = problem.initial_state(q_star, activation=base)
        w0 = np.concatenate([q_star, guess[2 * nq:], np.full(nm, base)])
        sol = solver(x0=w0, p=q_star, lbx=np.concatenate([inner_lo, s_lo, np.zeros(nm)]),
                     ubx=np.concatenate([inner_hi, s_hi, np.ones(nm)]), lbg=0, ubg=0)
        if not solver.stats()["success"]:
            continue
        ex = np.clip(np.asarray(sol["x"]).ravel()[nx - nq:], 0.0, 1.0)
        held, info = static_equilibrium(implicit, x_rest, ex)
        if info["converged"] and _in_range(rest, _range_use(problem, held)):
            return ex, held, lam
    return None


def choose_level(problem, implicit, x_rest, soft: bool = False) -> tuple[float, np.ndarray | None]:
    """The largest level of :data:`LEVELS` whose held posture stays in range (``soft``: at
    most :data:`SOFT_LIMIT` of the range beyond a limit; see module docstring); (level,
    its equilibrium) or (smallest level, None) if none does."""
    rest = _range_use(problem, x_rest)
    for level in LEVELS:
        x, info = static_equilibrium(implicit, x_rest, np.full(problem.n_muscles, level))
        held = _range_use(problem, x)
        if info["converged"] and (_touches_softly(rest, held) if soft else _in_range(rest, held)):
            return level, x
    return LEVELS[-1], None


def _touches_softly(rest, held) -> bool:
    """No coordinate held more than SOFT_LIMIT of its range beyond a limit (or than it rested)."""
    beyond = lambda u: np.maximum(0, np.maximum(-u, u - 1))  # noqa: E731
    return bool(np.all(beyond(held) <= np.maximum(beyond(rest), SOFT_LIMIT) + 1e-9))


def _in_range(rest, held) -> bool:
    """Every coordinate held within MARGIN of its range, or, where it rested outside the
    margin already (on a limit), no further out than it rested."""
    inside = (held >= MARGIN) & (held <= 1 - MARGIN)
    out = lambda u: np.maximum(0, np.maximum(MARGIN - u, u - (1 - MARGIN)))  # noqa: E731
    rested_out = out(rest) > 0
    return bool(np.all(inside | (rested_out & (out(held) <= out(rest) + 1e-9))))


def paper000_scenarios(problem, x_rest, levels, *, note=""):
    """``ramp`` and ``ramp_short`` builders for ``problem.scenarios``; ``levels``: one
    level for every muscle, or one per muscle."""
    n = problem.n_muscles
    e = tuple(float(v) for v in np.broadcast_to(np.asarray(levels, float), (n,)))
    x0 = tuple(float(v) for v in x_rest)
    uniform = len(set(e)) == 1
    what = (f"all excitations ramp to {e[0]:g}" if uniform else
            f"each muscle's excitation ramps to its own level (pattern, {min(e):.3g} to {max(e):.3g})")

    def make(name, ramp_end, hold_end, duration):
        def build(p):
            sched = ExcitationSchedule(times=(0.0, ramp_end, hold_end, hold_end + 1e-3, duration),
                                       values=((0.0,) * n, e, e, (0.0,) * n, (0.0,) * n))
            return Scenario(name=name, duration=duration, initial_state=x0, excitation=sched,
                            description=(f"paper 000's test: from the passive equilibrium, {what} "
                                         f"by {ramp_end} s, hold to {hold_end} s, switch off; "
                                         f"{duration} s. {note}").strip())
        return build
    return {"ramp": make("ramp", 0.2, 2.0, DURATIONS["ramp"]),
            "ramp_short": make("ramp_short", 0.1, 0.5, DURATIONS["ramp_short"])}


def rest_state(problem, coordinates) -> tuple[tuple, dict]:
    """The passive equilibrium f(x, 0, 0) = 0 of ``problem`` reached from ``coordinates``
    (rad) at rest with zero activation (:func:`~formulations.forms.equilibrium.static_equilibrium`
    on its implicit form): (state, report)."""
    guess = problem.initial_state(coordinates, activation=0.0)
    x, info = static_equilibrium(build_implicit(problem), guess)
    return tuple(float(v) for v in x), info


def with_default_scenarios(problem):
    """A copy of ``problem`` with the default scenarios (``dataclasses.replace``: the
    problem given is not changed)."""
    implicit = build_implicit(problem)
    x_rest, info = passive_equilibrium(problem, implicit)
    warnings = tuple(f"at rest {t}: the limit holds it there, not the model" for t in info["at_limits"])
    level, x_hold = choose_level(problem, implicit, x_rest)
    rest = _range_use(problem, x_rest)
    span = f"at rest coordinates use {rest.min():.2f} to {rest.max():.2f} of their ranges"
    levels, note = level, ""
    if x_hold is None or level < MIN_UNIFORM_LEVEL:
        found = posture_pattern(problem, implicit, x_rest)
        if found is not None:
            levels, x_hold, lam = found
            note = (f"No uniform level of {list(LEVELS)} at or above {MIN_UNIFORM_LEVEL:g} keeps "
                    f"every coordinate in range (the largest that does: "
                    f"{level if x_hold is not None else 'none'}), so each muscle has its own level: "
                    f"excitations near {PATTERN_BASE:g} holding a posture near the one {lam:g} of "
                    f"the way from rest to mid-range (static optimisation, IPOPT)")
        else:  # neither: the largest uniform level whose held joints touch limits softly
            soft, x_soft = choose_level(problem, implicit, x_rest, soft=True)
            if x_soft is not None and (x_hold is None or soft > level):
                strict = level if x_hold is not None else "none"
                levels, x_hold = soft, x_soft
                note = (f"Level {soft:g}: no level of {list(LEVELS)} at or above "
                        f"{MIN_UNIFORM_LEVEL:g} holds every coordinate inside its range (largest: "
                        f"{strict}), "
                        f"nor does a per-muscle pattern hold a stable posture there; {soft:g} is "
                        f"the largest whose held joints go at most {SOFT_LIMIT:g} of their range "
                        f"beyond a limit (touching it softly: the limit torques are smooth)")
    if not note:
        note = (f"Level {level:g}: the largest of {list(LEVELS)} whose held posture keeps every "
                f"coordinate in range" + ("" if x_hold is not None else " (none did, nor a per-muscle "
                                          "pattern: the smallest)"))
    note += f"; {span}" + (f", held {_range_use(problem, x_hold).min():.2f} to "
                           f"{_range_use(problem, x_hold).max():.2f}" if x_hold is not None else "") + "."
    extra = {"warnings": tuple(problem.warnings) + warnings} if hasattr(problem, "warnings") else {}
    return replace(problem, scenarios=paper000_scenarios(problem, x_rest, levels, note=note), **extra)
