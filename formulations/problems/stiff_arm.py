"""``stiff_arm``: a planar arm-shoulder chain with paper 000's kind of stiffness.

Paper 000 (van den Bogert et al. 2011, section 3.2) reports that its shoulder-arm model
needed ~2 microsecond steps with an explicit solver, "the main (but not the only) reason"
being "the stiff and short conoid ligament, which connects the coracoid process of the
scapula to the clavicle, and controls the axial rotation of the clavicle which has a very
low moment of inertia", with scapulothoracic contact of 20 kN/m. This problem has those
ingredients in a plane (frontal plane, x lateral, y up, gravity 9.81 m/s^2 down):

segments (tree; inertia about the joint)
  0 ``clavicle_rotation``: the clavicle's axial-rotation lever, pivoting on the thorax at
    (0.13, 0) m; 15 mm lever, inertia 3e-8 kg m^2, centre of mass on the axis.
  1 ``scapula_rotation``: the scapula, pivoting on the thorax at (0.16, 0) m, 0.7 kg,
    glenoid 0.10 m below the pivot, inertia 3.25e-3 kg m^2.
  2 ``shoulder_abduction``: humerus on the glenoid, 2.0 kg, 0.30 m, com 0.13 m.
  3 ``elbow_flexion``: forearm and hand on the humerus, 1.5 kg, 0.28 m, com 0.15 m.

passive elements
  - conoid ligament from the lever's tip to the scapula's coracoid point (12 mm below and
    30 mm medial of the scapular pivot): rest length 4 mm, force
    k eps log(1 + exp(d / eps)) with k = 80 N/mm (paper 000's order) and a 0.5 mm toe
    (eps), plus Kelvin-Voigt damping c = k tau with tau = 1 ms (ligament viscosity);
  - scapulothoracic contact: a point of the scapula (90 mm along, 20 mm medial) pressed
    against the thorax wall x = 0.142 m with k = 20 kN/m (paper 000), same smooth toe;
  - sternoclavicular capsule on the lever: 5 N m/rad about q = 0, 1e-3 N m s/rad;
  - soft joint limits (1 N m at the limit, 20-fold per 0.15 rad beyond) and 0.05 N m s/rad
    damping on the shoulder and elbow.

muscles (De Groote 2016, compliant tendons, fiber damping 0.01 so the explicit form
needs no activation guard and stays equal to the implicit form down to zero activation):
trapezius (thorax -> scapula), deltoid (scapula -> humerus), pectoralis (thorax ->
humerus), biceps (coracoid -> forearm), triceps (scapula -> olecranon); straight-line
paths, moment arms from virtual work (-dl/dq). F_max and l_opt are chosen as typical
values of these muscles (Klein Breteler et al. 1999 order of magnitude); the tendon slack
length puts the unloaded fiber at its optimal length in the hanging posture q = 0.

Why it is stiff, and how that was chosen
----------------------------------------
The lever's fast mode is overdamped: the conoid's damping c r^2 = 0.018 N m s/rad acting
on 3e-8 kg m^2 gives an eigenvalue of about -c r^2 / I = -6e5 1/s, so RK4 (stability
interval 2.8/|lambda|) needs steps of a few microseconds, as paper 000 reports for its
explicit solver. A real clavicle's axial inertia is about 3e-6 kg m^2 (0.16 kg, 6 mm
radius); we use a lighter lever because a planar model lacks the 3D couplings and the
138 muscles that made the paper's model that stiff. The eigenvalues are measured in the
tests; the step sizes in the benchmark.

Scenarios (paper 000's test)
  - ``ramp``: from the passive equilibrium (f(x, 0, 0) = 0, found by
    :func:`formulations.forms.equilibrium.static_equilibrium`), all excitations ramp to 1 at
    0.2 s, hold to 2.0 s, switch off, run to 4.0 s;
  - ``ramp_short``: the same shape compressed to 0.2 s (ramp 0.05 s, hold to 0.1 s) for
    the quick suite.
"""

from __future__ import annotations

import math
from functools import lru_cache

import casadi as ca

from ..muscles.degroote2016 import DeGrooteMuscle
from ..model.problem import Actuator, MusclePath, Problem
from ..model.scenario import ExcitationSchedule, Scenario
from ..forms.default_scenarios import rest_state
from ..skeletons.planar import PlanarChain, Segment

GLENOID = (0.10, 0.04)  # humeral joint on the scapula (along, across), m: lateral of the pivot
LEVER = Segment("clavicle_lever", mass=0.01, inertia=2e-8, com_distance=0.0, length=0.015)
SCAPULA = Segment("scapula", mass=0.7, inertia=0.7 * 0.05 ** 2 + 1.5e-3, com_distance=0.05, length=0.10)
HUMERUS = Segment("humerus", mass=2.0, inertia=2.0 * 0.13 ** 2 + 0.013, com_distance=0.13, length=0.30)
FOREARM = Segment("forearm", mass=1.5, inertia=1.5 * 0.15 ** 2 + 0.012, com_distance=0.15, length=0.28)

SKELETON = PlanarChain(
    segments=(LEVER, SCAPULA, HUMERUS, FOREARM),
    joint_names=("clavicle_rotation", "scapula_rotation", "shoulder_abduction", "elbow_flexion"),
    joint_signs=(1.0, 1.0, 1.0, 1.0),
    parents=(-1, -1, 1, 2),
    joint_locations=((0.13, 0.0), (0.16, 0.0), GLENOID, None),
)

CONOID_STIFFNESS = 80e3      # N/m (paper 000: "stiff and short conoid ligament"; 80 N/mm)
CONOID_REST = 0.0036         # m
CONOID_TAU = 1e-3            # s, Kelvin-Voigt time constant (damping = stiffness * tau)
CORACOID = (0.015, -0.034)   # on the scapula (along, across), m: 4 mm medial of the lever tip
CONTACT_STIFFNESS = 20e3     # N/m (paper 000: scapulothoracic contact)
CONTACT_POINT = (0.09, -0.02)
THORAX_WALL_X = 0.1405       # m
TOE = 5e-4                   # m, smoothing of ligament and contact onset
CAPSULE = (50.0, 1e-3)       # N m/rad, N m s/rad
RANGES = {2: (-0.3, 2.8), 3: (0.0, 2.5)}  # shoulder, elbow soft limits, rad


def _softplus_force(k, d):
    return k * TOE * ca.log1p(ca.exp(d / TOE))


def _tip(q):
    return SKELETON.point(q, 0, LEVER.length)


def conoid_length(q):
    (x1, y1), (x2, y2) = _tip(q), SKELETON.point(q, 1, *CORACOID)
    return ca.sqrt((x1 - x2) ** 2 + (y1 - y2) ** 2)


def contact_penetration(q):
    return THORAX_WALL_X - SKELETON.point(q, 1, *CONTACT_POINT)[0]


def passive_torque(q, qd):
    """Conoid, contact, capsule and joint-limit generalised forces, N m."""
    L = conoid_length(q)
    Ld = ca.jtimes(L, q, qd)
    taut = 1 / (1 + ca.exp(-(L - CONOID_REST) / TOE))  # smooth onset of the damping too
    F_lig = _softplus_force(CONOID_STIFFNESS, L - CONOID_REST) + CONOID_STIFFNESS * CONOID_TAU * Ld * taut
    tau = -ca.jacobian(L, q).T * F_lig       # a tension F does virtual work -F dL
    d = contact_penetration(q)
    tau = tau - ca.jacobian(d, q).T * _softplus_force(CONTACT_STIFFNESS, d)  # wall pushes +x
    extra = [-CAPSULE[0] * q[0] - CAPSULE[1] * qd[0], 0]
    for j in (2, 3):
        lo, hi = RANGES[j]
        extra.append(ca.exp(20 * (lo - q[j])) - ca.exp(20 * (q[j] - hi)) - 0.05 * qd[j])
    tau = tau + ca.vertcat(*extra)
    return [tau[i] for i in range(4)]


# Muscle attachments: (segment or -1 for thorax, along, across) in m.
_ATTACH = {
    "trapezius": ((-1, 0.06, 0.12), (1, 0.0, 0.02)),
    "deltoid": ((1, 0.0, 0.025), (2, 0.12, 0.012)),
    "pectoralis": ((-1, 0.02, -0.12), (2, 0.06, -0.012)),
    "biceps": ((1, 0.012, -0.03), (3, 0.04, -0.015)),
    "triceps": ((1, 0.08, 0.015), (3, -0.02, 0.012)),
}
#: (F_max N, l_opt m, alpha_opt rad).
_MUSCLE = {
    "trapezius": (600.0, 0.10, 0.0),
    "deltoid": (1100.0, 0.10, 0.26),
    "pectoralis": (800.0, 0.12, 0.0),
    "biceps": (600.0, 0.12, 0.0),
    "triceps": (800.0, 0.10, 0.17),
}
FIBER_DAMPING = 0.01


def _ground_or_segment(q, spec):
    seg, along, across = spec
    if seg < 0:
        return along, across
    return SKELETON.point(q, seg, along, across)


def _path(name):
    a, b = _ATTACH[name]

    def length(q):
        (x1, y1), (x2, y2) = _ground_or_segment(q, a), _ground_or_segment(q, b)
        return ca.sqrt((x1 - x2) ** 2 + (y1 - y2) ** 2)
    return MusclePath(length, points=(a, b))


PATHS = {name: _path(name) for name in _ATTACH}


def _muscles():
    out = []
    q0 = [0.0, 0.0, 0.0, 0.0]
    for name, (F0, lopt, alpha) in _MUSCLE.items():
        L0 = float(PATHS[name].length(q0))
        ls = L0 - lopt * math.cos(alpha)
        if ls <= 0:
            raise ValueError(f"stiff_arm muscle {name}: path too short for its fiber")
        out.append(DeGrooteMuscle(name=name, max_isometric_force=F0, optimal_fiber_length=lopt,
                                  tendon_slack_length=ls, pennation_angle_at_optimal=alpha,
                                  fiber_damping=FIBER_DAMPING))
    return tuple(out)


MUSCLES = _muscles()


@lru_cache(maxsize=None)
def passive_equilibrium() -> tuple[tuple, str]:
    """x_eq with f(x_eq, 0, 0) = 0 and how it was found (see formulations.forms.equilibrium)."""
    x, info = rest_state(_problem_without_scenarios(), [0.0, 0.0, 0.0, 0.0])
    if not info["converged"]:
        raise RuntimeError(f"stiff_arm: passive equilibrium not found ({info})")
    return x, f"{info['method']}; max |f| = {info['residual']:.2g}"


def _ramp(name, ramp_end, hold_end, duration):
    def make(problem):
        x0, how = passive_equilibrium()
        n = problem.n_muscles
        sched = ExcitationSchedule(times=(0.0, ramp_end, hold_end, hold_end + 1e-3, duration),
                                   values=((0.0,) * n, (1.0,) * n, (1.0,) * n, (0.0,) * n,
                                           (0.0,) * n))
        return Scenario(name=name, duration=duration, initial_state=x0, excitation=sched,
                        description=f"paper 000's test: from the passive equilibrium ({how}), "
                                    f"all excitations ramp to 1 by {ramp_end} s, hold to "
                                    f"{hold_end} s, switch off; {duration} s")
    return make


def _problem_without_scenarios() -> Problem:
    return Problem(
        name="stiff_arm",
        description="planar arm-shoulder chain with a light clavicle lever held by a stiff "
                    "conoid-like ligament and 20 kN/m scapulothoracic contact (paper 000 "
                    "section 3.2's stiffness)",
        skeleton=SKELETON,
        actuators=tuple(Actuator(m, PATHS[m.name]) for m in MUSCLES),
        passive_torque=passive_torque,
        coordinate_bounds=((-0.3, 0.3), (-0.3, 0.3), (-0.2, 2.0), (0.1, 2.0)),
    )


def build() -> Problem:
    p = _problem_without_scenarios()
    return Problem(name=p.name, description=p.description, skeleton=p.skeleton,
                   actuators=p.actuators, passive_torque=p.passive_torque,
                   coordinate_bounds=p.coordinate_bounds,
                   scenarios={"ramp": _ramp("ramp", 0.2, 2.0, 4.0),
                              "ramp_short": _ramp("ramp_short", 0.05, 0.1, 0.2)})
