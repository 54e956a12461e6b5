"""Model preparation with ``mujoco.MjSpec``: the file checked, floating bases welded (or
kept with ``--no-weld``), keyframes dropped, contact disabled, and the spec compiled with
MuJoCo's global callbacks cleared."""

from __future__ import annotations

import contextlib
import os
import stat
from dataclasses import dataclass

import numpy as np

from .errors import length_range_hint, mujoco_message
from .options import ImportOptions, MJCFImportError


def model_file_problem(path) -> str | None:
    """What is wrong with ``path`` as a model file (None: a readable, non-empty file). MuJoCo
    itself reads a file it may not open as empty, so this is checked first."""
    path = os.fspath(path)
    if os.path.isdir(path):
        return "is a directory; give the path of an MJCF (.xml) model file"
    if not os.path.exists(path):
        return "does not exist; give the path of an MJCF (.xml) model"
    if not stat.S_ISREG(os.stat(path).st_mode):
        return "is not a regular file (a FIFO, socket or device); give the path of an MJCF (.xml) model file"
    try:
        with open(path, "rb") as fh:
            empty = not fh.read(1)
    except OSError as exc:
        return f"cannot be read ({exc.strerror or exc}); give this user read permission"
    if empty:
        return "is empty (0 bytes); give the path of an MJCF (.xml) model"
    return None


def prepare_model(path: str, options: ImportOptions):
    """(MjSpec, compiled MjModel, notes) of ``path`` prepared as the module docstring says."""
    import mujoco

    problem = model_file_problem(path)
    if problem:
        raise MJCFImportError(f"MJCF file {path!r} {problem}")
    try:
        spec = read_spec(path)
    except ValueError as exc:
        raise MJCFImportError(f"MJCF file {path!r}: MuJoCo could not read it: {mujoco_message(exc)}") from None
    bad = non_finite_numbers(spec)
    if bad:
        raise MJCFImportError(f"MJCF file {path!r}: numbers that are not finite (NaN or infinite) in "
                              f"{'; '.join(bad[:5])}{' ...' if len(bad) > 5 else ''}; give finite values")
    notes = []
    balls = [j.name for j in spec.joints if j.type == mujoco.mjtJoint.mjJNT_BALL]
    if balls:
        raise MJCFImportError(f"MJCF file {path!r}: ball joints {balls} are not supported by the "
                              f"forms (their positions are quaternions); replace each by three hinges")
    for root in floating_roots(spec):
        free = any(k == "free" for k in root.kinds)
        if not options.weld_free_joints:
            if free:
                raise MJCFImportError(
                    f"MJCF file {path!r}: free joint {root.joints[0]!r} of body {root.body!r}: the forms "
                    f"need positions without quaternions; weld it (drop --no-weld) or replace it by three "
                    f"slides and three hinges")
            notes.append(f"floating base of body {root.body!r} kept (--no-weld): {root.describe()}; "
                         f"contact is off, so only the model's own springs and limits hold it up")
            continue
        drop_joint_references(spec, set(root.joints), notes, path)
        for j in root.joints:
            spec.delete(spec.joint(j))
        notes.append(f"floating base of body {root.body!r} welded at the pose the file gives it: "
                     f"{root.describe()} (--no-weld keeps them)")
    for k in list(spec.keys):
        spec.delete(k)
    spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    notes.append("contact disabled (out of scope for the forms; every form runs without it)")
    try:
        model = compile_spec(spec)
    except ValueError as exc:
        raise MJCFImportError(f"MJCF file {path!r}: MuJoCo could not compile it: "
                              f"{length_range_hint(spec, mujoco_message(exc))}") from None
    return spec, model, notes


def drop_joint_references(spec, removed: set, notes: list, path: str) -> None:
    """Remove or rewrite every element of ``spec`` that refers to a joint in ``removed``
    (joints about to be welded at the file's pose, where they sit at their reference
    position), each with a note: a joint coupling whose dependent joint goes is removed;
    one whose independent joint goes keeps its dependent joint where the coupling puts it
    at that pose (MuJoCo's y - y0 = c0 + c1 (x - x0) + ... with x = x0: the coupling
    without a second joint, y - y0 = c0); actuators and sensors on such a joint are
    removed. A fixed tendon through such a joint is refused (its length would change by a
    constant the file's actuators are set for), naming the tendon and the fix."""
    import mujoco

    for eq in list(spec.equalities):
        if eq.type != mujoco.mjtEq.mjEQ_JOINT:
            continue
        if eq.name1 in removed:
            notes.append(f"equality {eq.name or '(unnamed)'!r} removed: it couples joint {eq.name1!r}, welded")
            spec.delete(eq)
        elif eq.name2 in removed:
            c0 = float(eq.data[0])
            notes.append(f"equality {eq.name or '(unnamed)'!r}: joint {eq.name1!r} coupled to {eq.name2!r}, "
                         f"which is welded, is held where the coupling puts it at the welded pose "
                         f"(offset {c0:g} from its reference)")
            eq.name2 = ""
            data = eq.data.copy()
            data[1:5] = 0.0
            eq.data = data
    for act in list(spec.actuators):
        if act.trntype in (mujoco.mjtTrn.mjTRN_JOINT, mujoco.mjtTrn.mjTRN_JOINTINPARENT) and act.target in removed:
            notes.append(f"actuator {act.name or '(unnamed)'!r} removed: it drives joint {act.target!r}, welded")
            spec.delete(act)
    for sensor in list(spec.sensors):
        if sensor.objtype == mujoco.mjtObj.mjOBJ_JOINT and sensor.objname in removed:
            notes.append(f"sensor {sensor.name or '(unnamed)'!r} removed: it reads joint {sensor.objname!r}, "
                         f"welded")
            spec.delete(sensor)
    for tendon in spec.tendons:
        through = [w.target.name for w in tendon.path
                   if w.type == mujoco.mjtWrap.mjWRAP_JOINT and w.target is not None and w.target.name in removed]
        if through:
            raise MJCFImportError(
                f"MJCF file {path!r}: fixed tendon {tendon.name or '(unnamed)'!r} runs through joint(s) "
                f"{', '.join(map(repr, through))} of a floating base that the import welds; keep the base "
                f"with --no-weld, or take those joints out of the tendon")


@dataclass(frozen=True)
class FloatingRoot:
    """A body the file lets float: its joints (on it, and on massless bodies leading to it
    from the world) give it translation (see :func:`floating_roots`)."""

    body: str
    joints: tuple
    kinds: tuple

    @property
    def translations(self) -> int:
        return sum({"slide": 1, "free": 3}.get(k, 0) for k in self.kinds)

    @property
    def rotations(self) -> int:
        return sum({"hinge": 1, "ball": 3, "free": 3}.get(k, 0) for k in self.kinds)

    def describe(self) -> str:
        return (f"joints {', '.join(map(repr, self.joints))} ({self.translations} translations, "
                f"{self.rotations} rotations)")


#: A body without geoms, lighter than this (kg), with one child body passes its joints'
#: freedom on (the dummy bodies converters put between the world and a pelvis).
MASSLESS_KG = 1e-6


def floating_roots(spec) -> list[FloatingRoot]:
    """The floating bases of ``spec``: a ``free`` joint anywhere, or, on a body attached to
    the world (through massless single-child bodies), joints giving at least two
    translations, or a translation and a rotation. An OpenSim-style pelvis (slide + slide
    + hinge, or three slides and three hinges, as MyoConverter writes it) is one; a block
    on one slide (TugOfWar) or a cart under a pole is not."""
    import mujoco

    kinds = {mujoco.mjtJoint.mjJNT_FREE: "free", mujoco.mjtJoint.mjJNT_SLIDE: "slide",
             mujoco.mjtJoint.mjJNT_HINGE: "hinge", mujoco.mjtJoint.mjJNT_BALL: "ball"}
    out = []
    for top in spec.worldbody.bodies:
        body, joints = top, []
        while True:
            joints += [(j.name, kinds[j.type]) for j in body.joints]
            children = body.bodies
            if len(children) != 1 or body.mass > MASSLESS_KG or len(body.geoms):
                break
            body = children[0]
        root = FloatingRoot(body.name or "(unnamed)", tuple(n for n, _ in joints), tuple(k for _, k in joints))
        if "free" in root.kinds or root.translations >= 2 or (root.translations and root.rotations):
            out.append(root)
    nested = {j.name for j in spec.joints if j.type == mujoco.mjtJoint.mjJNT_FREE} - \
        {n for r in out for n in r.joints}
    for name in sorted(nested):  # free joints deeper in the tree float too
        j = spec.joint(name)
        out.append(FloatingRoot(j.parent.name or "(unnamed)", (name,), ("free",)))
    return out


#: The spec's element lists whose numbers are checked, and how a default element is made.
_ELEMENTS = {"bodies": lambda s: s.worldbody.add_body(), "geoms": lambda s: s.worldbody.add_geom(),
             "joints": lambda s: s.worldbody.add_body().add_joint(), "sites": lambda s: s.worldbody.add_site(),
             "tendons": lambda s: s.add_tendon(), "actuators": lambda s: s.add_actuator()}


def _numbers(element) -> dict:
    """The float attributes of a spec element: name -> array."""
    import mujoco  # noqa: F401 - the element types come with it

    out = {}
    for name in dir(element):
        if name.startswith("_"):
            continue
        try:
            v = getattr(element, name)
        except Exception:  # noqa: BLE001 - write-only attributes
            continue
        if isinstance(v, float) or (isinstance(v, np.ndarray) and v.dtype.kind == "f"):
            out[name] = np.atleast_1d(np.asarray(v, float))
    return out


def non_finite_numbers(spec) -> list[str]:
    """Elements of ``spec`` with a number that is NaN or infinite where MuJoCo's default is
    finite (``pos="nan 0 0"``: MuJoCo would compile it, and a muscle's length-range search
    on it never ends): ``["body 'a': pos", ...]``."""
    import mujoco

    blank = mujoco.MjSpec()
    out = []
    for kind, make in _ELEMENTS.items():
        default = {k: np.all(np.isfinite(v)) for k, v in _numbers(make(blank)).items()}
        for element in getattr(spec, kind):
            for name, v in _numbers(element).items():
                if default.get(name, True) and not np.all(np.isfinite(v)):
                    out.append(f"{kind.rstrip('s').replace('bodie', 'body')} {element.name or '(unnamed)'!r}: {name}")
    return out


@contextlib.contextmanager
def mujoco_warnings_kept():
    """MuJoCo's warnings of the block kept in the yielded list instead of printed: where
    the code reports what they say itself (a parse's non-finite numbers, a run that
    diverges and is recorded so, or retried at a smaller step)."""
    import mujoco

    kept: list = []
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(kept.append)
    try:
        yield kept
    finally:
        mujoco.set_mju_user_warning(previous)


def read_spec(path: str):
    """``MjSpec.from_file(path)`` with MuJoCo's warnings held back while it parses (its
    "XML contains a 'NaN'" is :func:`non_finite_numbers`' to report, in one line)."""
    import mujoco

    with mujoco_warnings_kept():
        return mujoco.MjSpec.from_file(path)


def compile_spec(spec):
    """``spec.compile()`` with MuJoCo's global callbacks cleared first: compiling a model
    with muscles simulates it to find their length ranges, and a callback left installed
    by an earlier form (whose data may be gone) would run there. Every form installs its
    own callbacks again before it steps."""
    clear_callbacks()
    return spec.compile()


def clear_callbacks() -> None:
    """Unset MuJoCo's global callbacks (see :func:`compile_spec`)."""
    import mujoco

    for setter in (mujoco.set_mjcb_passive, mujoco.set_mjcb_act_dyn, mujoco.set_mjcb_act_bias,
                   mujoco.set_mjcb_act_gain, mujoco.set_mjcb_control):
        setter(None)
