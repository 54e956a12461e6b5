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
import os
from pathlib import Path

import numpy as np

from ..support.cache import cache_directory, check_cache_root
from .process import run_worker
from ..skeletons.tree import Body, Joint, RigidBodyTree

WORKER = Path(__file__).with_name("model_worker.py")


class OpenSimModelError(ValueError):
    """An OpenSim model holds something the reader does not translate (named in the message)."""


def _sha(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def read_opensim_model(path, *, samples: int = 0, seed: int = 0, spread: float = 0.25,
                       stations=(), postures=(), python: str | None = None, timeout: float = 600.0) -> dict:
    """The worker's reply for model ``path`` (see ``formulations/opensim/model_worker.py``), cached.

    Raises ``FileNotFoundError`` naming the file, ``RuntimeError`` with the worker's
    message (and the install hint when opensim is missing)."""
    path = os.path.abspath(os.fspath(path))
    if not os.path.isfile(path):
        raise FileNotFoundError(f"OpenSim model {path!r} does not exist")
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


def tree_from_opensim(reply: dict, ranges: bool = True) -> tuple[RigidBodyTree, dict]:
    """(tree, frames) of a worker reply: ``frames[body]`` is the 4x4 transform from the
    OpenSim body's frame into its tree body's frame (for stations on it)."""
    bodies = {b["name"]: b for b in reply["bodies"]}
    by_child = {}
    for j in reply["joints"]:
        if j["child"] in by_child:
            raise OpenSimModelError(f"body {j['child']!r} is the child of two joints (a closed loop)")
        by_child[j["child"]] = j
    coords = {c["name"]: c for c in reply["coordinates"]}
    order, seen = [], {"ground"}
    while len(order) < len(by_child):
        grown = [c for c, j in by_child.items() if c not in seen and j["parent"] in seen]
        if not grown:
            raise OpenSimModelError("the joints do not form a tree rooted at ground: "
                                    f"{sorted(set(by_child) - seen)} are not reached")
        for c in grown:
            order.append(c)
            seen.add(c)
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
