"""``single_mtu``: one De Groote 2016 muscle-tendon unit flexing a hinged forearm.

The smallest problem with every ingredient (skeleton, activation and contraction
dynamics): a 1-DOF elbow-like hinge, gravity 9.81 m/s^2, a forearm-and-hand segment,
and one compliant-tendon flexor on a constant 3 cm moment arm.

Parameters: the muscle is gait2392's biceps femoris short head scaled to an elbow
flexor-like unit (F_max 1000 N, l_opt 0.12 m, l_s 0.20 m, alpha_opt 0.1 rad); the
segment is a 1.5 kg, 0.35 m forearm with its centre of mass at 0.17 m (about the
anthropometric forearm-and-hand of Winter's tables). These are illustrative choices for
unit tests and micro-benchmarks, not a model of a subject.

Path: l_MT(q) = 0.32 - 0.03 q, q = elbow flexion (0 = arm hanging straight), so the
moment arm is -dl/dq = 0.03 m by virtual work.
"""

from __future__ import annotations

import casadi as ca

from ..muscles.degroote2016 import DeGrooteMuscle
from ..model.problem import Actuator, MusclePath, Problem
from ..skeletons.planar import PlanarChain, Segment

FOREARM = Segment("forearm", mass=1.5, inertia=1.5 * 0.17 ** 2 + 0.0120, com_distance=0.17,
                  length=0.35)
SKELETON = PlanarChain(segments=(FOREARM,), joint_names=("elbow_flexion",), joint_signs=(1.0,))
MUSCLE = DeGrooteMuscle(name="flexor", max_isometric_force=1000.0, optimal_fiber_length=0.12,
                        tendon_slack_length=0.20, pennation_angle_at_optimal=0.1)
MOMENT_ARM = 0.03


def _length(q):
    return 0.32 - MOMENT_ARM * q[0]


#: Joint range of the hinge, rad, and its soft limits: exponential stiffening
#: (1 N m at the limit, growing 20-fold per 0.15 rad beyond it) plus 0.05 N m s/rad damping.
RANGE = (-0.2, 2.5)


def _passive(q, qd):
    lo, hi = RANGE
    limit = ca.exp(20 * (lo - q[0])) - ca.exp(20 * (q[0] - hi))
    return [limit - 0.05 * qd[0]]


def _flex(problem: Problem):
    return problem.ramp_scenario(
        "flex", (0.3,), levels={0: 0.15}, baseline=0.05, ramp_end=0.1, hold_end=0.5,
        duration=1.0, description="from 0.3 rad at 0.05 tone, excitation ramps to 0.15 in 0.1 s, "
                                  "holds to 0.5 s, back to tone; 1 s")


def build() -> Problem:
    return Problem(name="single_mtu",
                   description="one De Groote 2016 compliant MTU flexing a 1-DOF hinge",
                   skeleton=SKELETON, actuators=(Actuator(MUSCLE, MusclePath(_length)),),
                   passive_torque=_passive, coordinate_bounds=(RANGE,),
                   scenarios={"flex": _flex})
