"""gait2d: paper 000's planar gait model (section 4, Fig. 6), with gait2dc's ground contact.

Paper 000 (van den Bogert, Blana, Heinrich 2011) solves its optimal control examples on a
planar model of 7 segments, 9 DOF and 16 Hill muscles, tracking Winter's normal gait. This
is its implicit descendant by the same author, ``gait2dc`` of BioMAC-Sim-Toolbox
(mad-lab-fau, commit 9bc6ced, Apache-2.0), written anew from its parameter sheet
(``data/gait2d_parameters.json``, the published numbers with their source) and the
equations of ``gait2dc.c``, ``gait2dc_dyn.al`` and ``contact.al``:

- Skeleton (a :class:`~formulations.skeletons.tree.RigidBodyTree`, x forward, y up): the
  trunk (head, arms and trunk) on a floating base, its origin at the hip:
  ``pelvis_tx``, ``pelvis_ty`` (m) and ``pelvis_tilt``; a thigh, shank and foot per side
  on ``hip_flexion``, ``knee_angle`` and ``ankle_angle`` (rad, counterclockwise positive
  with the model facing +x: hip flexion, knee extension beyond straight, dorsiflexion).
  Gravity follows the sheet's slope.
- Muscles: 16 :class:`~formulations.muscles.gait2dc_muscle.Gait2dcMuscle`, eight per side,
  on paths of constant moment arms, L = L0 - sum_j d_j q_j.
- Passive joint moments per joint: -K1 (q - phi0) - K2 (softpos(q - max, D) -
  softpos(min - q, D)) - B qd, softpos(x, x0) = (x + sqrt(x^2 + x0^2)) / 2.
- Ground contact: heel and toe points per foot, gait2dc's deformable contact with four
  states each (:mod:`formulations.model.contact`).
- Air drag on the trunk's centre of mass, off by default (``air_drag=True``: the sheet's
  coefficient and wind).

State: x = [q (9), qd (9), (Lce, a) per muscle (32), (x, y, Fx, Fy) per contact point (16)]:
66 states, 16 excitations. gait2dc orders the muscle states by kind (16 Lce, then 16 a),
and scales its equations of motion by -1/100 (they are (Fr + Fr*)/100); the test that
compares the two (``tests/test_gait2d.py``) permutes and scales accordingly.

The prosthesis (``prosthesis=True``, paper 000's "amputated" model, Fig. 6): the right
ankle muscles (gastrocnemius, soleus, tibialis anterior) removed, and the right ankle a
linear spring of 5 kN m/rad about 0 (the sheet's JointK1 and JointPhi0).
"""

from __future__ import annotations

import json
import math
from functools import lru_cache
from pathlib import Path

import casadi as ca

from ..model.contact import ContactPoint, GroundContact
from ..model.problem import Actuator, MusclePath, Problem
from ..model.scenario import ExcitationSchedule, Scenario
from ..muscles.gait2dc_muscle import Gait2dcMuscle
from ..skeletons.tree import Body, Joint, RigidBodyTree

DATA = Path(__file__).with_name("data") / "gait2d_parameters.json"

COORDINATES = ("pelvis_tx", "pelvis_ty", "pelvis_tilt", "hip_flexion_r", "knee_angle_r", "ankle_angle_r",
               "hip_flexion_l", "knee_angle_l", "ankle_angle_l")
#: The sheet's joints, in its order, as coordinate indices (joint moments act on q[3:9]).
JOINT_COORDINATES = {"R.Hip": 3, "R.Knee": 4, "R.Ankle": 5, "L.Hip": 6, "L.Knee": 7, "L.Ankle": 8}
ARM_COLUMNS = ("dRhip", "dRknee", "dRankle", "dLhip", "dLknee", "dLankle")
#: Body indices of the skeleton (the feet carry the contact points: sheet segment 0 right, 1 left).
BODIES = ("trunk", "thigh_r", "shank_r", "foot_r", "thigh_l", "shank_l", "foot_l")
FEET = {0: BODIES.index("foot_r"), 1: BODIES.index("foot_l")}
PROSTHESIS_REMOVED = ("R.Gastroc", "R.Soleus", "R.TibialisAnt")
PROSTHESIS_STIFFNESS = 5000.0   # N m/rad (paper 000, section 4: 5 kN m/rad)

#: Coordinate ranges the model is meant for (tests and random states): the sheet's joint
#: ranges, the base within a stride of the origin.
COORDINATE_BOUNDS = ((-1.0, 1.0), (0.6, 1.2), (-0.5, 0.5),
                     *([(-0.7, 0.9), (-1.6, 0.0), (-0.6, 0.5)] * 2))


@lru_cache(maxsize=None)
def parameters() -> dict:
    """The parameter sheet (``data/gait2d_parameters.json``)."""
    return json.loads(DATA.read_text())


def body_mass(par: dict | None = None) -> float:
    """Total mass, kg (trunk and two legs)."""
    s = (par or parameters())["segments"]
    return s["HAT"]["mass"] + 2 * (s["Thigh"]["mass"] + s["Shank"]["mass"] + s["Foot"]["mass"])


def skeleton(par: dict | None = None) -> RigidBodyTree:
    """The 7-segment, 9-DOF planar skeleton (module docstring)."""
    par = par or parameters()
    seg, gen = par["segments"], par["general"]
    slope = math.radians(gen["Slope"])
    z = (0.0, 0.0, 1.0)

    def body(name, parent, pos, s, joints):
        inertia = seg[s]["inertia"]  # about the centre of mass; only Izz acts in the plane
        return Body(name=name, parent=parent, pos=pos, quat=(1.0, 0.0, 0.0, 0.0), mass=seg[s]["mass"],
                    ipos=(seg[s]["com_x"], seg[s]["com_y"], 0.0), iquat=(1.0, 0.0, 0.0, 0.0),
                    inertia=(inertia, inertia, inertia), joints=joints)

    bodies = [body("trunk", -1, (0.0, 0.0, 0.0), "HAT",
                   (Joint("pelvis_tx", "slide", axis=(1.0, 0.0, 0.0)),
                    Joint("pelvis_ty", "slide", axis=(0.0, 1.0, 0.0)),
                    Joint("pelvis_tilt", "hinge", axis=z)))]
    for side in ("r", "l"):
        thigh = len(bodies)
        bodies += [body(f"thigh_{side}", 0, (0.0, 0.0, 0.0), "Thigh", (Joint(f"hip_flexion_{side}", "hinge", axis=z),)),
                   body(f"shank_{side}", thigh, (0.0, -seg["Thigh"]["length"], 0.0), "Shank",
                        (Joint(f"knee_angle_{side}", "hinge", axis=z),)),
                   body(f"foot_{side}", thigh + 1, (0.0, -seg["Shank"]["length"], 0.0), "Foot",
                        (Joint(f"ankle_angle_{side}", "hinge", axis=z),))]
    g = gen["Gravity"]
    return RigidBodyTree(bodies=tuple(bodies), gravity=(-g * math.sin(slope), -g * math.cos(slope), 0.0),
                         name="gait2d")


def muscles(par: dict | None = None, removed=()) -> tuple:
    """The sheet's muscles on their constant-moment-arm paths, but ``removed``."""
    par = par or parameters()
    out = []
    for m in par["muscles"]:
        if m["name"] in removed:
            continue
        muscle = Gait2dcMuscle(name=m["name"], fmax=m["Fmax"], lceopt=m["Lceopt"], width=m["Width"],
                               peeslack=m["PEEslack"], seeslack=m["SEEslack"], kpee=m["kPEE"],
                               umax=m["umax"], vmax=m["Vmax"], tact=m["Tact"], tdeact=m["Tdeact"],
                               gmax=m["Gmax"], arel=m["Arel"])
        arms = tuple(m[c] for c in ARM_COLUMNS)
        out.append(Actuator(muscle, MusclePath(length=_length(m["L0"], arms), moment_arms=_arms(arms))))
    return tuple(out)


def _length(L0, arms):
    def length(q):
        return L0 - sum(d * q[3 + j] for j, d in enumerate(arms) if d)
    return length


def _arms(arms):
    def moment_arms(q):
        return [0.0] * 3 + list(arms)
    return moment_arms


def _softpos(x, x0):
    return 0.5 * (ca.sqrt(x * x + x0 * x0) + x)


def joint_ranges(par: dict | None = None, prosthesis: bool = False) -> dict:
    """Per sheet joint: (min, max, K2, D, B, K1, phi0) in rad, N m/rad, rad, N m s/rad, N m/rad, rad."""
    par = par or parameters()
    out = {}
    for j in par["joints"]:
        k1 = PROSTHESIS_STIFFNESS if prosthesis and j["name"] == "R.Ankle" else j["JointK1"]
        out[j["name"]] = (math.radians(j["MinAngle"]), math.radians(j["MaxAngle"]), j["JointK2"],
                          math.radians(j["JointD"]), j["JointB"], k1, math.radians(j["JointPhi0"]))
    return out


def passive_torque(par: dict | None = None, prosthesis: bool = False, air_drag: bool = False, tree=None):
    """(q, qd) -> the 9 generalised forces that are not the muscles' or the contact's: the joint
    ranges' moments and, with ``air_drag``, the drag on the trunk's centre of mass."""
    par = par or parameters()
    ranges = joint_ranges(par, prosthesis)
    gen = par["general"]
    tree = tree or skeleton(par)

    def torque(q, qd):
        out = [0.0] * 9
        for name, k in JOINT_COORDINATES.items():
            lo, hi, k2, d, b, k1, phi0 = ranges[name]
            out[k] = (-k1 * (q[k] - phi0) - k2 * (_softpos(q[k] - hi, d) - _softpos(lo - q[k], d))
                      - b * qd[k])
        if air_drag:
            Rs, ps = tree.poses(q)
            com = ps[0] + Rs[0] @ ca.DM(tree.bodies[0].ipos)
            airspeed = ca.jtimes(com, q, qd) - ca.DM([gen["Wind"], 0.0, 0.0])
            force = -gen["Air drag"] * ca.norm_2(airspeed) * airspeed
            drag = ca.jacobian(com, q).T @ force
            out = [out[k] + drag[k] for k in range(9)]
        return out
    return torque


#: gait2dc's default smoothing of the normal and friction conditions (its ``Set Lambda``).
SMOOTHING = 1e-6


def contact(par: dict | None = None, smoothing: float = SMOOTHING) -> GroundContact:
    """Heel and toe points of each foot (sheet section 3), the conditions smoothed by
    ``smoothing`` (lambda_x = lambda_y, BW^2)."""
    par = par or parameters()
    points = tuple(ContactPoint(name=c["name"], body=FEET[int(c["segment"])], x=c["X"], y=c["Y"],
                                k1=c["K1"], k2=c["K2"], angle=math.radians(c["A"]), damping=c["B"],
                                friction=c["C"], lambda_x=smoothing, lambda_y=smoothing)
                   for c in par["contact_points"])
    return GroundContact(points=points, bodyweight=body_mass(par) * par["general"]["Gravity"])


#: The landing scenario: the contact points' height at the start (m), the co-contraction held,
#: the duration (s).
LANDING_HEIGHT, LANDING_EXCITATION, LANDING_DURATION = 0.005, 0.1, 0.5


def _landing(problem: Problem) -> Scenario:
    """Standing posture (every joint at 0, feet flat), the contact points ``LANDING_HEIGHT``
    above the ground, every muscle excited at ``LANDING_EXCITATION`` from the start: the model
    drops, lands on heels and toes and settles (stiff contact at impact, then stance)."""
    seg = parameters()["segments"]
    height = seg["Thigh"]["length"] + seg["Shank"]["length"] + seg["Foot"]["ankle_height"] + LANDING_HEIGHT
    q = [0.0, height] + [0.0] * 7
    e = LANDING_EXCITATION
    x0 = problem.initial_state(q, activation=e)
    return Scenario(name="landing", duration=LANDING_DURATION, initial_state=tuple(float(v) for v in x0),
                    excitation=ExcitationSchedule(times=(0.0,), values=((e,) * problem.n_muscles,)),
                    description=f"standing, feet flat {LANDING_HEIGHT * 1e3:g} mm above the ground, every "
                                f"muscle at {e:g}: drops, lands and settles; {LANDING_DURATION:g} s")


def build(prosthesis: bool = False, air_drag: bool = False, smoothing: float = SMOOTHING) -> Problem:
    """gait2d (module docstring); ``prosthesis``: paper 000's below-knee prosthesis;
    ``smoothing``: the contact conditions' lambda (gait2dc's default 1e-6)."""
    par = parameters()
    tree = skeleton(par)
    name = "gait2d_prosthesis" if prosthesis else "gait2d"
    what = ("paper 000's gait model with a right below-knee prosthesis (ankle muscles removed, a "
            "5 kN m/rad ankle spring)" if prosthesis else "paper 000's gait model")
    return Problem(
        name=name,
        description=(f"{what}: 7 segments, 9 DOF (floating trunk, hips, knees, ankles), "
                     f"{16 - 3 * prosthesis} Hill muscles on constant moment arms, heel and toe contact "
                     f"per foot with gait2dc's implicit deformable contact"),
        skeleton=tree,
        actuators=muscles(par, PROSTHESIS_REMOVED if prosthesis else ()),
        passive_torque=passive_torque(par, prosthesis, air_drag, tree),
        coordinate_bounds=COORDINATE_BOUNDS,
        contact=contact(par, smoothing),
        scenarios={"landing": _landing},
    )
