"""An OpenSim model's forces that are not muscles, in the forms (issue 41, part 4).

Built, as generalised forces on their coordinate (OpenSim 4.6's equations, opensim-core
``OpenSim/Simulation/Model/CoordinateLimitForce.cpp`` and ``SpringGeneralizedForce.cpp``; the
code written here, tests/test_osim_forces.py checks both against OpenSim's own values at
random states):

- ``CoordinateLimitForce``: stiffness that rises from 0 to ``upper_stiffness`` over
  ``transition`` beyond ``upper_limit`` (and to ``lower_stiffness`` below ``lower_limit``) by
  Simbody's quintic step S(x) = 10 x^3 - 15 x^4 + 6 x^5, the force -K(q) (q - q_up) or
  K(q) (q_low - q), and damping -``damping`` (S_up + S_low) qdot. For a rotational coordinate
  the limits and transition are in degrees and the stiffness and damping per degree, as in
  the file; they are converted to radians here as OpenSim converts them. (OpenSim's damping
  gate is K(q) / K, undefined for a zero stiffness; here it is S itself, the same wherever
  OpenSim's is defined.) ``compute_dissipation_energy`` adds a state to OpenSim that moves
  nothing; it is not built.
- ``SpringGeneralizedForce``: -``stiffness`` (q - ``rest_length``) - ``viscosity`` qdot.

A force on a coordinate the import holds (a welded base, ``hold``) moves nothing, as in
OpenSim where that coordinate is locked; it is listed in the notes. A force on a coupled
coordinate acts through the coupling (J^T, as the forms map the skeleton's own forces).
Every other class (actuators, contact, ligaments, bushings ...) is listed as not built by the
import.
"""

from __future__ import annotations

import math

import casadi as ca

from ..muscles.mujoco_muscle import quintic_sigmoid

#: The classes built (module docstring).
BUILT = ("CoordinateLimitForce", "SpringGeneralizedForce")


def quintic_step(x, x0: float, x1: float):
    """Simbody's ``Function::Step`` from 0 at ``x0`` to 1 at ``x1`` (x0 < x1): MuJoCo's quintic
    sigmoid of (x - x0) / (x1 - x0)."""
    return quintic_sigmoid((x - x0) / (x1 - x0))


def limit_force(q, qd, p: dict, rotational: bool):
    """A CoordinateLimitForce's generalised force at q, qdot (SI units; ``p`` the file's
    properties)."""
    w = math.pi / 180 if rotational else 1.0
    q_up, q_low, trans = w * p["upper_limit"], w * p["lower_limit"], w * p["transition"]
    k_up, k_low, damp = p["upper_stiffness"] / w, p["lower_stiffness"] / w, p["damping"] / w
    s_up = quintic_step(q, q_up, q_up + trans)
    s_low = 1 - quintic_step(q, q_low - trans, q_low)
    return -k_up * s_up * (q - q_up) + k_low * s_low * (q_low - q) - damp * (s_up + s_low) * qd


def spring_force(q, qd, p: dict):
    """A SpringGeneralizedForce's generalised force."""
    return -p["stiffness"] * (q - p["rest_length"]) - p["viscosity"] * qd


class OpenSimForceError(ValueError):
    """A force of a class the import builds that it cannot read (named, with the fix)."""


def coordinate_forces(reply: dict, coupled, held: tuple, source: str = ""):
    """(passive(q, qd) or None, built names, not-built "name (class)" strings, notes) of the
    model worker's ``forces`` on the import's skeleton ``coupled`` (module docstring)."""
    motion = {c["name"]: c.get("motion", "") for c in reply["coordinates"]}
    joints = list(coupled.tree.joint_names)
    terms, built, not_built, notes = [], [], [], []
    for f in reply.get("forces", []):
        if not f.get("applies", True):
            continue
        name, cls = f["name"], f["class"]
        if cls not in BUILT:
            not_built.append(f"{name} ({cls})")
            continue
        coord = f.get("coordinate") or ""
        if coord in held:
            built.append(name)
            notes.append(f"{name} ({cls}) acts on {coord}, which is held: it moves nothing (OpenSim locks it)")
            continue
        if coord not in joints:
            raise OpenSimForceError(f"{source}: force {name!r} ({cls}) acts on coordinate {coord!r}, which the "
                                    f"model does not have (its coordinates: {', '.join(motion)}); fix the "
                                    f"force's <coordinate>")
        p = f.get("properties", {})
        if cls == "CoordinateLimitForce":
            rotational = motion.get(coord) == "1"   # OpenSim's Coordinate::Rotational
            terms.append((joints.index(coord), lambda q, qd, p=p, r=rotational: limit_force(q, qd, p, r)))
        else:
            terms.append((joints.index(coord), lambda q, qd, p=p: spring_force(q, qd, p)))
        built.append(name)
    if not terms:
        return None, tuple(built), tuple(not_built), tuple(notes)

    def passive(q, qd):
        phi = coupled.full_positions(q)
        J = ca.jacobian(phi, q)
        v = J @ qd
        tau = [0] * len(joints)
        for i, fn in terms:
            tau[i] = tau[i] + fn(phi[i], v[i])
        out = J.T @ ca.vertcat(*tau)
        return [out[i] for i in range(coupled.n_dof)]

    return passive, tuple(built), tuple(not_built), tuple(notes)
