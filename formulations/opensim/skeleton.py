"""OpenSim models' skeletons as :class:`~formulations.skeletons.tree.RigidBodyTree` expressions.

:func:`read_opensim_model` runs ``formulations/opensim/model_worker.py`` in its own process (opensim
cannot be imported beside casadi) and caches its reply (the model's structure and
OpenSim's own dynamics at random states, for the checks) as JSON under the cache root,
keyed by the model file's SHA-256, the request and the worker's source.
:func:`tree_from_opensim` turns the structure into a tree:

- each OpenSim body becomes one tree body whose frame is its parent joint's child frame
  (its mass properties and stations are moved into that frame; equal to the body frame
  when the child offset is the identity, as in DAS3);
- a ``WeldJoint`` is a fixed offset; a ``CustomJoint`` is a chain of hinges, one per
  rotation axis whose function is ``LinearFunction`` of one coordinate with slope +-1
  (the sequence body-fixed, each axis in the frame reached so far), with constant
  translations folded into the offset (OpenSim applies them in the parent frame before
  the rotation). Anything else (splines, coupled or scaled coordinates, moving
  translations) is refused with the joint's name;
- inertia about the centre of mass is diagonalised into principal moments and axes.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import casadi as ca
import numpy as np

from ..skeletons.coupled import CoupledTree, Coupling
from ..skeletons.tree import Body, Joint, RigidBodyTree
from ..support.cache import cache_directory, check_cache_root
from . import functions as F
from .files import check_osim_file
from .process import run_worker

WORKER = Path(__file__).with_name("model_worker.py")


class OpenSimModelError(ValueError):
    """An OpenSim model holds something the reader does not translate (named in the message)."""


def _sha(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def read_opensim_model(path, *, samples: int = 0, seed: int = 0, spread: float = 0.25,
                       stations=(), postures=(), python: str | None = None, timeout: float = 600.0) -> dict:
    """The worker's reply for model ``path`` (see ``formulations/opensim/model_worker.py``), cached.

    Its ``warnings`` are OpenSim's own (each once). Raises ``FileNotFoundError`` naming the
    file, :class:`~formulations.opensim.files.OpenSimFileError` for a file refused before
    OpenSim reads it (:func:`~formulations.opensim.files.check_osim_file`), ``ValueError``
    with OpenSim's message in one line when it cannot load the file, ``RuntimeError`` with
    the worker's message (and the install hint when opensim is missing)."""
    path = check_osim_file(path)
    request = {"model": path, "samples": int(samples), "seed": int(seed), "spread": float(spread),
               "stations": [[b, [float(v) for v in p]] for b, p in stations],
               "postures": [[float(v) for v in q] for q in postures]}
    key = hashlib.sha256(json.dumps({"file": _sha(path), "worker": _sha(WORKER),
                                     "request": {k: v for k, v in request.items() if k != "model"}},
                                    sort_keys=True).encode()).hexdigest()[:20]
    cached = cache_directory("opensim_models") / f"{Path(path).stem}-{key}.json"
    if cached.is_file():
        try:
            return json.loads(cached.read_text())
        except (OSError, ValueError):  # a truncated cache file is read again from OpenSim
            pass
    proc = run_worker(WORKER, request, f"OpenSim model worker on {path!r}", python, timeout)
    reply = json.loads(proc.stdout)
    # OpenSim's own warnings (a missing geometry file: the dynamics do not need it), once each
    reply["warnings"] = list(dict.fromkeys(line.split("]", 1)[1].strip() for line in proc.stderr.splitlines()
                                           if line.startswith("[warning]")))
    check_cache_root()
    cached.parent.mkdir(parents=True, exist_ok=True)
    tmp = cached.with_suffix(f".tmp{os.getpid()}")
    tmp.write_text(json.dumps(reply))
    os.replace(tmp, cached)
    return reply


def _inverse(X):
    R, p = X[:3, :3], X[:3, 3]
    out = np.eye(4)
    out[:3, :3], out[:3, 3] = R.T, -R.T @ p
    return out


def _quat(R) -> tuple:
    """(w, x, y, z) of a proper rotation matrix."""
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_matrix(R).as_quat()
    return (float(w), float(x), float(y), float(z))


def _principal(inertia6, R_into):
    """Principal moments and axes (as a quaternion in the tree frame) of an OpenSim inertia
    [Ixx Iyy Izz Ixy Ixz Iyz] about the centre of mass, the body frame rotated by R_into."""
    xx, yy, zz, xy, xz, yz = inertia6
    I = R_into @ np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]) @ R_into.T
    if not np.any(I):
        return (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0)
    w, V = np.linalg.eigh(I)
    if np.linalg.det(V) < 0:
        V[:, 2] = -V[:, 2]
    return tuple(float(v) for v in w), _quat(V)


def _hinges(joint) -> tuple[list, np.ndarray]:
    """The hinge chain and the constant translation (parent offset frame) of a CustomJoint."""
    name = joint["name"]
    hinges, shift = [], np.zeros(3)
    for k, ax in enumerate(joint["transform_axes"]):
        f, coords = ax["function"], ax["coordinates"]
        axis = np.asarray(ax["axis"], float)
        if f["class"] == "Constant" or not coords:
            value = f.get("value")
            if value is None:
                raise OpenSimModelError(f"joint {name!r}: transform axis {k} has a {f['class']} of no "
                                        f"coordinate; only Constant ones are read")
            if k < 3 and value != 0.0:
                raise OpenSimModelError(f"joint {name!r}: rotation axis {k + 1} is a nonzero constant "
                                        f"({value:g} rad); give it a fixed offset frame instead")
            shift += value * axis if k >= 3 else 0.0
            continue
        if k >= 3:
            raise OpenSimModelError(f"joint {name!r}: translation axis {k - 2} moves with coordinate "
                                    f"{coords}; only rotations are read as joints")
        if len(coords) != 1 or f["class"] != "LinearFunction" or abs(abs(f["slope"]) - 1.0) > 1e-12:
            raise OpenSimModelError(f"joint {name!r}: rotation axis {k + 1} is a {f['class']} of "
                                    f"{coords}; only LinearFunction of one coordinate with slope 1 or "
                                    f"-1 is read")
        sign = 1.0 if f["slope"] > 0 else -1.0
        # angle = slope q + intercept = sign (q - ref)
        hinges.append(Joint(name=coords[0], kind="hinge", axis=tuple(float(v) for v in sign * axis),
                            ref=float(-sign * f["intercept"])))
    return hinges, shift


def _tree_order(reply: dict) -> tuple[list, dict]:
    """The bodies parent first, and each body's joint (refused: a closed loop, a body not
    reached from ground)."""
    by_child = {}
    for j in reply["joints"]:
        if j["child"] in by_child:
            raise OpenSimModelError(f"body {j['child']!r} is the child of two joints (a closed loop)")
        by_child[j["child"]] = j
    order, seen = [], {"ground"}
    while len(order) < len(by_child):
        grown = [c for c, j in by_child.items() if c not in seen and j["parent"] in seen]
        if not grown:
            raise OpenSimModelError("the joints do not form a tree rooted at ground: "
                                    f"{sorted(set(by_child) - seen)} are not reached")
        for c in grown:
            order.append(c)
            seen.add(c)
    return order, by_child


def tree_from_opensim(reply: dict, ranges: bool = True) -> tuple[RigidBodyTree, dict]:
    """(tree, frames) of a worker reply: ``frames[body]`` is the 4x4 transform from the
    OpenSim body's frame into its tree body's frame (for stations on it)."""
    bodies = {b["name"]: b for b in reply["bodies"]}
    coords = {c["name"]: c for c in reply["coordinates"]}
    order, by_child = _tree_order(reply)
    index = {name: i for i, name in enumerate(order)}
    frames, out = {"ground": np.eye(4)}, []
    for name in order:
        j = by_child[name]
        into = _inverse(np.asarray(j["child_offset"], float))  # X_tree_body
        frames[name] = into
        X = frames[j["parent"]] @ np.asarray(j["parent_offset"], float)  # parent offset in parent's tree frame
        if j["class"] == "WeldJoint":
            hinges, shift = [], np.zeros(3)
        elif j["class"] == "CustomJoint":
            hinges, shift = _hinges(j)
        else:
            raise OpenSimModelError(f"joint {j['name']!r} is a {j['class']}; only WeldJoint and "
                                    f"CustomJoint are read")
        if ranges:
            hinges = [Joint(name=h.name, kind="hinge", axis=h.axis, ref=h.ref,
                            range=tuple(coords[h.name]["range"])) for h in hinges]
        b = bodies[name]
        R_into = into[:3, :3]
        moments, iquat = _principal(b["inertia"], R_into)
        com = into[:3, :3] @ np.asarray(b["mass_center"], float) + into[:3, 3]
        pos = X[:3, 3] + X[:3, :3] @ shift
        out.append(Body(name=name, parent=index.get(j["parent"], -1), pos=tuple(float(v) for v in pos),
                        quat=_quat(X[:3, :3]), mass=float(b["mass"]), ipos=tuple(float(v) for v in com),
                        iquat=iquat, inertia=moments, joints=tuple(hinges)))
    tree = RigidBodyTree(tuple(out), gravity=tuple(reply["gravity"]), name="opensim")
    order_q = [c["name"] for c in reply["coordinates"]]
    if list(tree.joint_names) != order_q:
        raise OpenSimModelError(f"the tree's coordinates {list(tree.joint_names)} are not in the "
                                f"model's order {order_q}")
    return tree, frames


def station(frames: dict, body: str, point) -> np.ndarray:
    """A point given in OpenSim body ``body``'s frame, in its tree body's frame."""
    X = frames[body]
    return X[:3, :3] @ np.asarray(point, float) + X[:3, 3]


#: The OpenSim joint classes other than CustomJoint as the transform axes of the CustomJoint
#: each equals, (kind, axis in the joint frames, index of the coordinate): PinJoint turns
#: about z, SliderJoint slides along x, UniversalJoint turns about x then the new y,
#: GimbalJoint about x, y, z (body-fixed), PlanarJoint turns about z and slides along the
#: parent frame's x and y, FreeJoint is GimbalJoint's turns with three slides (OpenSim's
#: joint documentation; checked against OpenSim's mass matrix and body poses in
#: tests/test_osim_skeleton.py on a model with one of each).
JOINT_AXES = {
    "WeldJoint": (),
    "PinJoint": (("rotation", (0, 0, 1), 0),),
    "SliderJoint": (("translation", (1, 0, 0), 0),),
    "UniversalJoint": (("rotation", (1, 0, 0), 0), ("rotation", (0, 1, 0), 1)),
    "GimbalJoint": (("rotation", (1, 0, 0), 0), ("rotation", (0, 1, 0), 1), ("rotation", (0, 0, 1), 2)),
    "PlanarJoint": (("rotation", (0, 0, 1), 0), ("translation", (1, 0, 0), 1), ("translation", (0, 1, 0), 2)),
    "FreeJoint": (("rotation", (1, 0, 0), 0), ("rotation", (0, 1, 0), 1), ("rotation", (0, 0, 1), 2),
                  ("translation", (1, 0, 0), 3), ("translation", (0, 1, 0), 4), ("translation", (0, 0, 1), 5)),
}
IDENTITY = {"class": "LinearFunction", "slope": 1.0, "intercept": 0.0}


def joint_axes(joint) -> list:
    """A joint's transform axes: (kind, axis, function, coordinates, label) in OpenSim's
    order (three rotations, then three translations for a CustomJoint)."""
    if joint["class"] == "CustomJoint":
        return [("rotation" if k < 3 else "translation", ax["axis"], ax["function"], ax["coordinates"],
                 f"rotation{k + 1}" if k < 3 else f"translation{k - 2}")
                for k, ax in enumerate(joint["transform_axes"])]
    if joint["class"] not in JOINT_AXES:
        raise OpenSimModelError(f"joint {joint['name']!r} is a {joint['class']}; the joints read are "
                                f"{', '.join(['CustomJoint', *JOINT_AXES])}")
    coords = joint["coordinates"]
    return [(kind, axis, IDENTITY, [coords[i]], f"{kind}{k + 1}")
            for k, (kind, axis, i) in enumerate(JOINT_AXES[joint["class"]])]


@dataclass(frozen=True)
class Composed:
    """outer(inner(x)): a function of a coordinate that a coupler constraint sets (picklable)."""

    outer: object
    inner: object

    def __call__(self, x):
        return self.outer(self.inner(x))


@dataclass(frozen=True)
class OpenSimSkeleton:
    """An OpenSim model's skeleton as the forms take it.

    Attributes
    ----------
    tree : CoupledTree
        Its independent coordinates are OpenSim's coordinates less the coupled and held ones,
        in the tree's order (each joint's translations before its rotations).
    frames : dict
        ``frames[body]``: the 4x4 transform from the OpenSim body's frame into its tree body's.
    notes : tuple of str
        What was changed or held (locked coordinates, a welded base, coupler constraints).
    """

    tree: CoupledTree
    frames: dict
    notes: tuple = ()
    virtual: dict = None

    def coordinate_values(self, q, names):
        """The OpenSim coordinates ``names`` as expressions of the independent ones ``q``
        (a coupled coordinate that is no joint of the tree through its coupling)."""
        phi = self.tree.full_positions(q)
        joints = list(self.tree.tree.joint_names)
        idx = {n: i for i, n in enumerate(self.tree.joint_names)}
        out = []
        for n in names:
            if n in joints:
                out.append(phi[joints.index(n)])
                continue
            c = (self.virtual or {})[n]
            out.append(c.function(q[idx[c.independent]] if c.independent is not None else 0.0))
        return ca.vertcat(*out)


def skeleton_from_opensim(reply: dict, *, ranges: bool = True, hold=()) -> OpenSimSkeleton:
    """The skeleton of a worker reply with every joint class of :data:`JOINT_AXES`, CustomJoint
    axes of any function :mod:`.functions` reads, and CoordinateCouplerConstraints.

    A transform axis that is +-(its coordinate) plus a constant is the coordinate's own joint
    (the first such axis of it); any other function of a coordinate (the knee's translations
    as splines of the knee angle, a second axis of the same coordinate) is a joint coupled to
    it (``<joint>_<axis>``, :class:`~formulations.skeletons.coupled.Coupling` with that
    function), and a coupler constraint couples its dependent coordinate to its independent
    one; couplings of a coupled coordinate are composed. Locked coordinates and those in
    ``hold`` are held at their default values (each with a note). Constant translations are
    folded into the joint's offset; a nonzero constant rotation, a function of two
    coordinates, an unread joint class or function is refused naming the joint and axis.
    """
    bodies = {b["name"]: b for b in reply["bodies"]}
    coords = {c["name"]: c for c in reply["coordinates"]}
    order, by_child = _tree_order(reply)
    index = {name: i for i, name in enumerate(order)}
    frames, out, couplings, primary, notes = {"ground": np.eye(4)}, [], {}, set(), []
    for name in order:
        j = by_child[name]
        into = _inverse(np.asarray(j["child_offset"], float))
        frames[name] = into
        X = frames[j["parent"]] @ np.asarray(j["parent_offset"], float)
        slides, hinges, shift = [], [], np.zeros(3)
        for kind, axis, f, cs, label in joint_axes(j):
            where = f"joint {j['name']!r} {label}"
            axis = np.asarray(axis, float)
            norm = float(np.linalg.norm(axis))
            try:
                value0 = float(F.value(f, 0.0))  # refuses a function it does not read
                constant = not cs or F.is_constant(f)
                slope = F.identity_slope(f)
            except (F.UnsupportedFunction, KeyError) as exc:
                raise OpenSimModelError(f"{where}: {exc}") from None
            if constant:
                if kind == "rotation" and value0 != 0.0:
                    raise OpenSimModelError(f"{where} is a nonzero constant ({value0:g} rad); give it a fixed "
                                            f"offset frame instead")
                if kind == "translation" and norm > 0:
                    shift += value0 * axis / norm
                continue
            if norm == 0:
                raise OpenSimModelError(f"{where} moves with {cs} about a zero axis")
            if len(cs) != 1:
                raise OpenSimModelError(f"{where} is a function of {len(cs)} coordinates {cs}; only "
                                        f"functions of one coordinate are read")
            axis = axis / norm
            c = cs[0]
            if c not in coords:
                raise OpenSimModelError(f"{where} moves with {c!r}, which is no coordinate of the model")
            jk = "hinge" if kind == "rotation" else "slide"
            target = hinges if kind == "rotation" else slides
            rng = tuple(coords[c]["range"]) if ranges else None
            if slope is not None and c not in primary:
                primary.add(c)
                target.append(Joint(name=c, kind=jk, axis=tuple(float(v) for v in slope * axis),
                                    ref=float(-slope * F.intercept(f)), range=rng))
            else:
                dep = f"{j['name']}_{label}"
                target.append(Joint(name=dep, kind=jk, axis=tuple(float(v) for v in axis)))
                couplings[dep] = (c, partial(F.expression, f))
        b = bodies[name]
        moments, iquat = _principal(b["inertia"], into[:3, :3])
        com = into[:3, :3] @ np.asarray(b["mass_center"], float) + into[:3, 3]
        pos = X[:3, 3] + X[:3, :3] @ shift
        out.append(Body(name=name, parent=index.get(j["parent"], -1), pos=tuple(float(v) for v in pos),
                        quat=_quat(X[:3, :3]), mass=float(b["mass"]), ipos=tuple(float(v) for v in com),
                        iquat=iquat, inertia=moments, joints=tuple(slides + hinges)))
    for con in reply.get("constraints", []):
        if not con.get("enforced", True):
            continue
        if con["class"] != "CoordinateCouplerConstraint":
            raise OpenSimModelError(f"constraint {con['name']!r} is a {con['class']}; only "
                                    f"CoordinateCouplerConstraint is read")
        if len(con["independent"]) != 1:
            raise OpenSimModelError(f"constraint {con['name']!r} couples {con['dependent']!r} to "
                                    f"{con['independent']}; only one independent coordinate is read")
        try:
            F.value(con["function"], 0.0)
        except (F.UnsupportedFunction, KeyError) as exc:
            raise OpenSimModelError(f"constraint {con['name']!r}: {exc}") from None
        couplings[con["dependent"]] = (con["independent"][0], partial(F.expression, con["function"]))
        notes.append(f"{con['dependent']} follows {con['independent'][0]} (coupler constraint {con['name']!r})")
    for c in coords.values():
        if c["name"] in hold or c.get("locked"):
            couplings[c["name"]] = (None, partial(_constant, float(c["default"])))
            notes.append(f"{c['name']} held at {c['default']:g} ({'locked in the file' if c.get('locked') else 'held'})")
    # a coordinate that drives no axis as itself (the patella's, moving only through splines of
    # it) is no joint of the tree: it must be set by a coupler, and its axes follow through it
    virtual = [c for c in coords if c not in primary]
    unset = [c for c in virtual if c not in couplings]
    if unset:
        raise OpenSimModelError(f"coordinate(s) {unset} drive no axis as +-(coordinate) + constant and no "
                                f"coupler constraint sets them; such a coordinate is not read")
    resolved = _resolved(couplings)
    tree = RigidBodyTree(tuple(out), gravity=tuple(reply["gravity"]), name="opensim")
    ct = CoupledTree(tree, tuple(c for c in resolved if c.dependent not in virtual))
    return OpenSimSkeleton(ct, frames, tuple(notes), {c.dependent: c for c in resolved if c.dependent in virtual})


def _constant(v, x=None):
    return v


def _resolved(couplings: dict) -> list:
    """Couplings with every chain composed down to an independent coordinate."""
    out = []
    for dep, (ind, f) in couplings.items():
        seen = {dep}
        while ind is not None and ind in couplings:
            if ind in seen:
                raise OpenSimModelError(f"the couplings of {sorted(seen)} form a loop")
            seen.add(ind)
            ind, g = couplings[ind]
            f = Composed(f, g)
        out.append(Coupling(dep, ind, function=f))
    return out


def skeleton_checks(skeleton: OpenSimSkeleton, reply: dict) -> dict:
    """Our skeleton against OpenSim's at the reply's samples (``read_opensim_model(samples=N)``).

    Returns ``mass_matrix_rel``: max over samples of max |ours - J' M J| / max |J' M J|, M
    OpenSim's mass matrix over its coordinates and J = d(its coordinates)/d(ours) (the
    identity without coupler constraints and held coordinates); ``inverse_dynamics_rel``
    the same for inverse dynamics under gravity at the samples' speeds and accelerations
    (NaN with couplers or held coordinates, whose constraints OpenSim's random speeds do not
    meet, and where OpenSim's speeds are not the coordinates' rates: a FreeJoint);
    ``body_pose``: the largest difference of a body's origin (m) or rotation matrix entry
    from OpenSim's; ``samples``."""
    ct = skeleton.tree
    mine, theirs = list(ct.joint_names), [c["name"] for c in reply["coordinates"]]
    n = ct.n_dof
    q, qd, qdd = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("qdd", n)
    q_os = skeleton.coordinate_values(q, theirs)
    R, p = ct.tree.poses(ct.full_positions(q))
    bodies = [b.name for b in ct.tree.bodies]
    f = ca.Function("osim_checks", [q, qd, qdd], [ct.mass_matrix(q), ct.inverse_dynamics(q, qd, qdd),
                                                   ca.jacobian(q_os, q), ca.horzcat(*p), ca.horzcat(*R)])
    exact = len(mine) == len(theirs)
    pick = [theirs.index(c) for c in mine]
    m_rel, id_rel, pose = [], [], []
    for s in reply["samples"]:
        qs, qds, qdds = (np.asarray(s[k], float)[pick] for k in ("q", "qd", "qdd"))
        M, ID, J, P, Rs = (np.asarray(v) for v in f(qs, qds, qdds))
        # OpenSim's mass matrix is over its speeds u, qdot = N u (N = I but for a FreeJoint's
        # rotations): over the coordinates' rates it is N^-T M N^-1
        N = np.asarray(s.get("qdot_per_u", np.eye(len(theirs))))
        Ni = np.linalg.inv(N)
        Mo = J.T @ Ni.T @ np.asarray(s["mass_matrix"]) @ Ni @ J
        m_rel.append(np.abs(M - Mo).max() / np.abs(Mo).max())
        if exact and np.allclose(N, np.eye(len(theirs)), rtol=0, atol=1e-14):
            IDo = np.asarray(s["inverse_dynamics"])[pick]
            id_rel.append(np.abs(ID.ravel() - IDo).max() / max(np.abs(IDo).max(), 1e-300))
        for b, X in s["body_transforms"].items():
            if b not in bodies:
                continue
            k = bodies.index(b)
            W = np.eye(4)
            W[:3, :3], W[:3, 3] = Rs[:, 3 * k:3 * k + 3], P[:, k]
            W = W @ skeleton.frames[b]
            pose.append(np.abs(W[:3] - np.asarray(X)[:3]).max())
    return {"mass_matrix_rel": float(max(m_rel)) if m_rel else math.nan,
            "inverse_dynamics_rel": float(max(id_rel)) if id_rel else math.nan,
            "body_pose": float(max(pose)) if pose else math.nan, "samples": len(reply["samples"])}
