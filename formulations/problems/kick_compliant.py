"""``kick_compliant``: the kicking leg of paper 002 with compliant-tendon De Groote muscles.

Same skeleton, paths (eq. 14 lengths, eq. 15 signed moment arms), passive torques and
maximal forces as :mod:`formulations.problems.kick`, imported from there. The muscles
are :class:`~formulations.muscles.degroote2016.DeGrooteMuscle` with compliant tendons
(kT = 35), so contraction dynamics — the stiff part of paper 000 — are present.

How fiber and tendon lengths are chosen
---------------------------------------
Spägele's lengths (eq. 14) and rest lengths l0 are whole muscle-tendon lengths: the
tension-length curve peaks at l = 1.1 l0. We split that optimum into fiber and tendon so
that the compliant unit, unloaded, has its fiber at optimal length exactly where the
Spägele muscle is at its optimum:

    l_opt cos(alpha_opt) + l_s = 1.1 l0,    l_s = ratio * l_opt,

with ``ratio`` (tendon slack / optimal fiber length) and ``alpha_opt`` of the
anatomically corresponding muscle of the gait2392 model (Delp et al. 1990, as in
opensim-models ``gait2392/subject01.osim``; the ratio is preserved by OpenSim's
scaling): iliacus 1.000 (7.0 deg), vastus lateralis 1.869 (5.0 deg), rectus femoris
2.719 (5.0 deg), semimembranosus 4.488 (15.0 deg), biceps femoris short head 0.514
(23.0 deg). F_max is Spägele's; v_max = 10 l_opt/s (paper 001).

One more condition: over the problem's coordinate box the fibers must stay within
0.5-1.5 l_opt in a rigid-tendon pass (otherwise the unit goes slack or the fiber
collapses inside the box). Where the ratio would violate it, l_opt is lengthened to the
smallest value that satisfies it,
l_opt = max((1.1 l0 - L_min) / (cos(alpha_opt) - 0.5), (L_max - 1.1 l0) / (1.5 - cos(alpha_opt))),
and l_s follows from the optimum condition. This changes muscle 1 (l_opt 0.142 -> 0.144 m)
and muscle 4 (hamstrings: 0.098 -> 0.248 m, since Spägele's box spans 0.18 m of
hamstring length).

Scenarios use a baseline excitation of 0.05 (resting tone) so the explicit form's
activation guard (a f_act >= 0.01) stays inactive and both forms solve the same model.
"""

from __future__ import annotations

import math

import numpy as np

from ..muscles.degroote2016 import DeGrooteMuscle
from ..model.problem import Problem
from . import kick

#: (ratio l_s / l_opt, alpha_opt in rad) from gait2392, per kick muscle.
GAIT2392_TENDON_RATIO = {
    "muscle1": (1.000, 0.12217305),   # iliacus
    "muscle2": (1.869, 0.08726646),   # vastus lateralis
    "muscle3": (2.719, 0.08726646),   # rectus femoris
    "muscle4": (4.488, 0.26179939),   # semimembranosus
    "muscle5": (0.514, 0.40142573),   # biceps femoris short head
}

TONE = 0.05


def path_length_range(path, bounds=kick.COORDINATE_BOUNDS, n: int = 31) -> tuple[float, float]:
    """Min and max of a path's length over a grid of the coordinate box, m."""
    grid = np.meshgrid(*[np.linspace(lo, hi, n) for lo, hi in bounds])
    lengths = [float(path.length(q)) for q in zip(*[g.ravel() for g in grid])]
    return min(lengths), max(lengths)


def compliant_muscle(spagele_muscle, path) -> DeGrooteMuscle:
    ratio, alpha = GAIT2392_TENDON_RATIO[spagele_muscle.name]
    optimum = 1.1 * spagele_muscle.rest_length
    l_min, l_max = path_length_range(path)
    c = math.cos(alpha)
    l_opt = max(optimum / (c + ratio), (optimum - l_min) / (c - 0.5), (l_max - optimum) / (1.5 - c))
    return DeGrooteMuscle(name=spagele_muscle.name,
                          max_isometric_force=spagele_muscle.max_isometric_force,
                          optimal_fiber_length=l_opt,
                          tendon_slack_length=optimum - l_opt * math.cos(alpha),
                          pennation_angle_at_optimal=alpha, max_contraction_velocity=10.0)


MUSCLES = tuple(compliant_muscle(m, p) for m, p in zip(kick.MUSCLES, kick.PATHS))


def _kick_ramp(problem: Problem):
    return problem.ramp_scenario(
        "kick_ramp", kick.INITIAL_COORDINATES, levels={0: 0.4, 1: 0.2, 2: 0.4}, baseline=TONE,
        ramp_end=0.05, hold_end=0.25, duration=0.5,
        description="from paper 002's start posture at 0.05 tone, hip flexors ramp to 0.4 and "
                    "the knee extensor to 0.2 in 50 ms, hold to 0.25 s, back to tone; 0.5 s")


def build() -> Problem:
    p = kick.build(MUSCLES, name="kick_compliant",
                   description="kicking leg of paper 002 with compliant-tendon De Groote 2016 "
                               "muscles (contraction dynamics present)")
    return Problem(name=p.name, description=p.description, skeleton=p.skeleton,
                   actuators=p.actuators, passive_torque=p.passive_torque,
                   coordinate_bounds=p.coordinate_bounds, scenarios={"kick_ramp": _kick_ramp})
