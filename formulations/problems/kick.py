"""``kick``: the 2-DOF, 5-muscle kicking leg of Stelzer & von Stryk (paper 002).

Every number here is from paper 002 section 5: muscle lengths eq. 14, moment arms
eq. 15, passive joint torques eq. 16, segment data eq. 17, muscle parameters Fig. 5
(taken there from Spägele 1998). Eq. 14 prints the first line as ``l_2``; it is
muscle 1's length (the second line is l_2).

Conventions (the paper leaves them unstated; chosen here)
---------------------------------------------------------
- q1 = hip flexion, q2 = knee flexion, rad. At q = 0 thigh and shank hang straight
  down; gravity 9.81 m/s^2 acts downward. Hip flexion swings the thigh forward
  (counterclockwise, joint sign +1); knee flexion swings the shank back relative to the
  thigh (joint sign -1). This matches the paper's box q2 >= -0.05 (no more than 3 deg
  of hyperextension) and its kick from (0.1, 0.15) to (0.8, -0.05): hip flexes, knee
  extends.
- Moment-arm signs: eq. 15 gives magnitudes. The sign of each comes from eq. 14 by
  virtual work: a muscle that shortens as q_j grows drives q_j positive. So muscle 1
  (iliopsoas-like) and 3 (rectus-femoris-like) flex the hip, 4 (hamstrings) extends the
  hip and flexes the knee, 2 (vasti) extends the knee, 5 (short biceps head) flexes it.
  (Eq. 15's magnitudes are not exactly -dl/dq of eq. 14, and muscle 3 has no knee arm
  although its length depends on q2: both as published.)
- Passive torques eq. 16. The hip line is restoring as printed. The knee line's elastic
  terms, taken as a flexion torque, would push the knee away from every equilibrium
  (d tau / d q2 > 0 everywhere); they are restoring when read as a knee *extension*
  moment, which is how we apply them (tau_knee = -elastic(q2)). The knee's damping
  term is applied as printed (dissipative on q2). With this reading the passive leg
  hangs at q = (0.041, 0.129) rad (2.3 deg hip, 7.4 deg knee
  flexion), stable, its slowest mode a 0.5 Hz hip swing damped in about 4 s (see tests).
"""

from __future__ import annotations

import casadi as ca

from ..muscles.spagele import SpageleMuscle
from ..model.problem import Actuator, MusclePath, Problem
from ..skeletons.planar import PlanarChain, Segment

# Segment data, paper 002 eq. 17 (mass kg, inertia about the joint kg m^2, com m, length m).
THIGH = Segment("thigh", mass=8.692, inertia=0.480, com_distance=0.189, length=0.447)
SHANK = Segment("shank", mass=15.492, inertia=4.700, com_distance=0.501, length=0.538)

SKELETON = PlanarChain(segments=(THIGH, SHANK), joint_names=("hip_flexion", "knee_flexion"),
                       joint_signs=(1.0, -1.0), gravity=9.81)

# Paper 002 Fig. 5, one column per muscle: (b2, k0, k1, k2, k3, k4, k5, k6, l0, c3, c4, vmax, Fmax).
_FIG5 = {
    "muscle1": (7.46, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.258, 0.50, 0.09, -1.6, 4800.0),
    "muscle2": (7.61, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.309, 0.33, 0.02, -0.5, 5300.0),
    "muscle3": (8.37, 257.1, 5.393, 90.4, 0.58, 0.0, 0.0, 0.0, 0.500, 0.33, 0.08, -2.0, 1200.0),
    "muscle4": (7.46, 378.0, 64.7, 23.95, 0.48, 0.0068, 239.8, 0.53, 0.486, 0.50, 0.10, -1.8, 1500.0),
    "muscle5": (7.61, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.085, 0.50, 0.03, -0.5, 700.0),
}
# Fig. 5 rows equal for all muscles.
_B1, _B3, _C1, _C2 = 7.23, 1.0, 0.017, 0.015

MUSCLES = tuple(
    SpageleMuscle(name=name, b1=_B1, b2=b2, b3=_B3, k0=k0, k1=k1, k2=k2, k3=k3, k4=k4, k5=k5,
                  k6=k6, c1=_C1, c2=_C2, c3=c3, c4=c4, rest_length=l0, max_velocity=vmax,
                  max_isometric_force=fmax)
    for name, (b2, k0, k1, k2, k3, k4, k5, k6, l0, c3, c4, vmax, fmax) in _FIG5.items())


# Muscle lengths, paper 002 eq. 14 (m).
def _l1(q): return 0.287 - 0.0497 * q[0]
def _l2(q): return 0.300 + 0.0330 * q[1]
def _l3(q): return 0.517 + 0.045 * ca.cos(1.128 * q[0] + 0.748) + 0.033 * q[1]
def _l4(q): return 0.483 - 0.062 * ca.cos(1.047 * q[0] + 0.838) + 0.07 * ca.cos(1.076 * q[1] + 0.28)
def _l5(q): return 0.088 + 0.019 * ca.cos(1.16 * q[1] + 0.464)


# Moment arms, paper 002 eq. 15 (m), signed as the module docstring explains:
# (hip_flexion, knee_flexion).
def _r1(q): return [0.024 + 0.0188 * q[0], 0]
def _r2(q): return [0, -(0.036 + 0.03 * ca.exp(-4.33 * (0.17 - q[1]) ** 2))]
def _r3(q): return [0.052 * ca.cos(q[0] - 0.63) - 0.002, 0]
def _r4(q): return [-(0.037 * ca.cos(1.309 * q[0] - 0.916) + 0.026),
                    0.058 * (q[1] + 0.685) ** 2 * ca.exp(-1.187 * q[1])]
def _r5(q): return [0, 0.055]


PATHS = tuple(MusclePath(length=L, moment_arms=r)
              for L, r in ((_l1, _r1), (_l2, _r2), (_l3, _r3), (_l4, _r4), (_l5, _r5)))


def passive_elastic(q):
    """Elastic parts of paper 002 eq. 16 as printed, N m: (hip, knee)."""
    hip = 0.8 * ca.exp(-3.41 * q[0]) + 0.084 * ca.exp(-15 * q[0]) - 0.753 * ca.exp(2.55 * q[0])
    knee = 1.25e-7 * ca.exp(8.5 * q[1]) - 6.3 * ca.exp(-2.9 * q[1]) - 20.1 * ca.exp(-16.1 * q[1]) + 2.1
    return hip, knee


def passive_damping(q):
    """Damping coefficients of paper 002 eq. 16, N m s/rad: (hip, knee)."""
    return (7.9 * ca.exp(-2.72 * q[0]) + 0.09 * ca.exp(1.8 * q[0]),
            0.3 * ca.exp(1.02 * q[1]) + 1.85 * ca.exp(-3.43 * q[1]))


def passive_torque(q, qd):
    """Passive joint torques on (hip_flexion, knee_flexion), N m (module docstring)."""
    (e_hip, e_knee), (d_hip, d_knee) = passive_elastic(q), passive_damping(q)
    return [e_hip - d_hip * qd[0], -e_knee - d_knee * qd[1]]


#: Paper 002 eqs. 18-20.
INITIAL_COORDINATES = (0.1, 0.15)
FINAL_COORDINATES = (0.8, -0.05)
COORDINATE_BOUNDS = ((0.0, 1.5), (-0.05, 1.5))


def _kick_ramp(problem: Problem):
    return problem.ramp_scenario(
        "kick_ramp", INITIAL_COORDINATES, levels={0: 0.4, 1: 0.2, 2: 0.4}, baseline=0.0,
        ramp_end=0.05, hold_end=0.25, duration=0.5,
        description="from paper 002's start posture, hip flexors ramp to 0.4 and the knee extensor to 0.2 "
                    "in 50 ms, hold to 0.25 s, switch off; 0.5 s")


def build(muscles=MUSCLES, name: str = "kick", description: str | None = None) -> Problem:
    """The kicking leg; ``muscles`` may replace the Spägele muscles (same order and paths)."""
    return Problem(
        name=name,
        description=description or "2-DOF 5-muscle kicking leg (Stelzer & von Stryk, paper 002), "
                                   "Spägele muscles, rigid tendons",
        skeleton=SKELETON,
        actuators=tuple(Actuator(m, p) for m, p in zip(muscles, PATHS)),
        passive_torque=passive_torque,
        coordinate_bounds=COORDINATE_BOUNDS,
        scenarios={"kick_ramp": _kick_ramp},
    )
