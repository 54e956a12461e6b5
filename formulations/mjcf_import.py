"""Any MJCF musculoskeletal model as a mskbench problem.

:func:`import_mjcf` turns a MuJoCo model (hinge and slide joints; a free base is welded;
``<muscle>`` actuators on tendons) into a :class:`ImportedProblem`, from which the
explicit, implicit and MuJoCo forms are built like any built-in problem's:

1. **Model preparation** (``mujoco.MjSpec``): free joints are welded where the file puts
   the body (``weld_free_joints``), keyframes dropped, and contact disabled: contact is
   out of scope for the forms, and every form of an imported model runs without it.
2. **Skeleton**: the kinematic tree with MuJoCo's conventions
   (:mod:`formulations.skeleton3d`), joint couplings (``mjEQ_JOINT``) eliminated into
   independent coordinates (:mod:`formulations.coupled`), joint damping, stiffness and
   armature as MuJoCo has them. Joint limits, which MuJoCo enforces as soft constraints,
   become smooth limit torques on the independent coordinates (stiffness M_jj / T^2 and
   damping 2 M_jj / T beyond the range, T = ``limit_time_constant``, MuJoCo's default
   solref time constant; M_jj the coordinate's inertia in the reference posture).
3. **Muscle paths**: MuJoCo's tendons (with wrapping) are the ground truth; the forms use
   smooth surrogates, polynomials of total degree ``path_degree`` in the independent
   coordinates each tendon spans (|dL/dq| > 0.1 mm anywhere), fitted by least squares to
   MuJoCo's lengths and moment arms (``ten_J``, mapped through the couplings) at random
   postures within the joint ranges. Their errors on held-out random postures are in
   :attr:`ImportedProblem.path_fits` (per muscle, mm). MuJoCo's own path may jump where
   its wrapping switches (MyoSuite's hand and arm have such tendons: myohand's RI2 by 10
   mm, myoarm's SUP by 27 mm): :func:`path_jumps` finds them from pairs of nearby postures
   and each fit records its largest jump. No smooth surrogate follows a jump (the fit's
   length error there is about half of it), and the matched MuJoCo variant, which uses
   MuJoCo's exact length, meets it as a step in the muscle's length.
4. **Muscles**: by default each MuJoCo muscle is MuJoCo's own muscle model, exactly
   (:mod:`formulations.muscles.mujoco_muscle`): the forms integrate the user's model, and
   differ from MuJoCo's by the path surrogates alone. With ``muscle="degroote2016"`` each
   becomes a De Groote 2016 muscle instead (:func:`map_muscle`; what does and does not
   map is listed there), with a rigid or a compliant tendon (``tendon``), for the papers'
   reformulations.

The fitted surrogates are cached on disk (``MSKBENCH_CACHE``, as the kernels), keyed by
the compiled model itself (MuJoCo's binary model, which holds every included file and
mesh) and the options: a second import fits nothing.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
import re
import stat
import time
import unicodedata
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import casadi as ca
import numpy as np

from .ccompile import cache_directory, check_cache_root
from .coupled import CoupledTree, Coupling
from .muscles.degroote2016 import DEGROOTE2016_CURVES, DeGrooteMuscle
from .muscles.mujoco_muscle import muscle_from_mujoco, peak_force
from .notices import notice
from .paths import PolynomialPath
from .problem import Actuator, MusclePath, Problem
from .skeleton3d import tree_from_mujoco

IMPORT_FORMAT = 5


class MJCFImportError(ValueError):
    """An MJCF model cannot be imported; the message names the file, the element and the fix."""


@dataclass(frozen=True)
class ImportOptions:
    """How an MJCF model is imported (see module docstring).

    Attributes
    ----------
    muscle : {"mujoco", "degroote2016"}
        ``mujoco`` (the default): MuJoCo's own muscle model, exactly as the file has it
        (:mod:`formulations.muscles.mujoco_muscle`; rigid tendons): the forms integrate
        the user's model. ``degroote2016``: each muscle mapped onto a De Groote 2016 muscle
        (:func:`map_muscle`), for the papers' reformulations, with rigid or compliant tendons.
    tendon : {"compliant", "rigid"} or None
        None: ``rigid`` for MuJoCo's muscles (they have no other), ``compliant`` for De
        Groote's.
    weld_free_joints : bool
        Weld floating bases (a ``free`` joint, or a root body's slide/hinge/ball joints
        giving it translation: :func:`floating_roots`) where the file places them;
        otherwise they are refused.
    path_degree : int
        Highest total degree of the path polynomials (each muscle's is chosen by
        validation error, :func:`fit_paths`).
    fit_postures, test_postures : int
        Random postures for fitting (0: 40 per polynomial term of the widest muscle, at
        least 600) and for the held-out errors.
    fiber_damping : float
        Normalised fiber damping of the compliant muscles (as ``stiff_arm``: the explicit
        form then needs no activation guard and equals the implicit one).
    limit_time_constant : float
        T of the joint-limit torques, s.
    seed : int
    edge_share : float
        Share of the fitting postures drawn on the edges and corners of the ranges
        (:func:`edge_postures`) rather than inside them. Measured side by side over the
        ramp (matched variant against the forms' reference, the same scenario each time):
        myohand, which holds its fingers on their limits, 1.13 / 0.68 / 0.43 deg RMS at
        0 / 0.1 / 0.25; myoelbow 0.305 / 0.315 / 0.324; MyoConverter's Arm26 0.476 / 0.467 /
        0.554 (and at 0.25 myohand's passive equilibrium was no longer found): 0.1.
    """

    muscle: str = "mujoco"
    tendon: str | None = None
    weld_free_joints: bool = True
    path_degree: int = 6
    fit_postures: int = 0
    test_postures: int = 300
    fiber_damping: float = 0.01
    limit_time_constant: float = 0.02
    seed: int = 0
    edge_share: float = 0.1

    def __post_init__(self):
        if self.muscle not in MUSCLE_MODELS:
            raise ValueError(f"ImportOptions.muscle must be one of {', '.join(map(repr, MUSCLE_MODELS))}, "
                             f"got {self.muscle!r}")
        if self.tendon is None:
            object.__setattr__(self, "tendon", "rigid" if self.muscle == "mujoco" else "compliant")
        if self.tendon not in ("compliant", "rigid"):
            raise ValueError(f"ImportOptions.tendon must be 'compliant' or 'rigid', got {self.tendon!r}")
        if self.muscle == "mujoco" and self.tendon != "rigid":
            raise ValueError("ImportOptions: MuJoCo's muscles have rigid tendons (tendon='compliant' "
                             "needs muscle='degroote2016': --muscle degroote2016 --tendon compliant)")
        if not (isinstance(self.path_degree, int) and 1 <= self.path_degree <= 6):
            raise ValueError(f"ImportOptions.path_degree must be an integer in 1..6, got {self.path_degree!r}")
        for name in ("test_postures", "fit_postures"):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= 0):
                raise ValueError(f"ImportOptions.{name} must be a whole number >= 0, got {v!r}")
        if not (isinstance(self.edge_share, (int, float)) and 0 <= self.edge_share < 1):
            raise ValueError(f"ImportOptions.edge_share must be in [0, 1), got {self.edge_share!r}")
        if not self.limit_time_constant > 0 or not self.fiber_damping >= 0:
            raise ValueError("ImportOptions.limit_time_constant must be > 0 and fiber_damping >= 0")


#: Muscle models an import can give the forms (:attr:`ImportOptions.muscle`).
MUSCLE_MODELS = ("mujoco", "degroote2016")


@dataclass(frozen=True)
class PathFit:
    """A muscle's path surrogate and its held-out errors.

    Attributes
    ----------
    muscle : str
    coordinates : tuple of int
        Independent coordinates the tendon spans.
    exponents : tuple of tuple of int
        Monomials, one exponent per spanned coordinate.
    coefficients : tuple of float
        In scaled coordinates z = (q - centre) / half_width.
    centre, half_width : tuple of float
    rms_length_mm, max_length_mm, rms_moment_arm_mm, max_moment_arm_mm : float
        Errors on held-out postures against MuJoCo's lengths and moment arms.
    min_length_m, max_length_m : float
        MuJoCo's shortest and longest length of the tendon over every sampled posture.
    max_jump_mm : float
        The largest jump found in MuJoCo's own length of the tendon (:func:`path_jumps`);
        below :data:`JUMP_MM` the path is taken as continuous.
    jump_at : tuple of float
        The spanned coordinates (``coordinates`` order) midway across that jump.
    edge_max_length_mm, edge_max_moment_arm_mm : float
        Largest errors at the edges and corners of the ranges (:func:`edge_postures`),
        where a polynomial fitted inside is worst.
    edge_moment_arm_share : float
        ``edge_max_moment_arm_mm`` over the muscle's largest |moment arm| there.
    """

    muscle: str
    coordinates: tuple
    exponents: tuple
    coefficients: tuple
    centre: tuple
    half_width: tuple
    rms_length_mm: float
    max_length_mm: float
    rms_moment_arm_mm: float
    max_moment_arm_mm: float
    min_length_m: float = math.nan
    max_length_m: float = math.nan
    max_jump_mm: float = math.nan
    jump_at: tuple = ()
    edge_max_length_mm: float = math.nan
    edge_max_moment_arm_mm: float = math.nan
    edge_moment_arm_share: float = math.nan

    @property
    def over_thresholds(self) -> str:
        """What of this fit is over :data:`FIT_LENGTH_MM` or :data:`FIT_MOMENT_ARM_SHARE`
        at the edges and corners of the ranges ('' if neither)."""
        out = []
        if self.edge_max_length_mm > FIT_LENGTH_MM:
            out.append(f"length off by up to {self.edge_max_length_mm:.3g} mm")
        if self.edge_moment_arm_share > FIT_MOMENT_ARM_SHARE:
            out.append(f"moment arm off by up to {self.edge_max_moment_arm_mm:.3g} mm "
                       f"({100 * self.edge_moment_arm_share:.0f} % of its largest)")
        return ", ".join(out)

    @property
    def discontinuous(self) -> bool:
        """MuJoCo's path of this muscle jumps by more than :data:`JUMP_MM`."""
        return self.max_jump_mm > JUMP_MM

    @property
    def polynomial(self) -> PolynomialPath:
        """The surrogate as a :class:`~formulations.paths.PolynomialPath`."""
        return PolynomialPath(self.coordinates, self.exponents, self.coefficients, self.centre,
                              self.half_width)

    def length(self, q):
        """The surrogate length of the path (m) at independent coordinates q (expressions)."""
        return self.polynomial.length(q)


@dataclass(frozen=True)
class ImportedProblem(Problem):
    """A :class:`Problem` from an MJCF model, with where it came from and how well it fits.

    Attributes (beyond Problem's)
    ----------
    source : str
        The MJCF file.
    options : ImportOptions
    model_key : str
        SHA-256 of the prepared compiled model (MuJoCo's binary format).
    path_fits : tuple of PathFit
    muscle_notes : tuple of str
        What of MuJoCo's muscle model does not map onto the De Groote muscles.
    preparation : tuple of str
        What was changed in the model (welded joints, contact disabled, couplings).
    tendon_ids : tuple of int
        MuJoCo tendon of each muscle (the matched MuJoCo variant uses its exact length).
    actuator_ids : tuple of int
        MuJoCo actuator of each muscle.
    qpos_index, qvel_index : tuple of int
        Where each independent coordinate sits in MuJoCo's qpos and qvel.
    import_s : float
        Wall time :func:`import_mjcf` took (model preparation, path fits or their cache,
        muscles), s.
    fits_from_cache : bool
        The path fits were read from the cache rather than fitted.
    warnings : tuple of str
        What the import found that may make the numbers describe something other than the
        user meant: coordinates resting on their limits, path fits over the thresholds,
        paths MuJoCo itself makes jump (printed by ``mskbench import``, in ``mskbench list``).
    """

    source: str = ""
    options: ImportOptions = field(default_factory=ImportOptions)
    model_key: str = ""
    path_fits: tuple = ()
    muscle_notes: tuple = ()
    preparation: tuple = ()
    tendon_ids: tuple = ()
    actuator_ids: tuple = ()
    qpos_index: tuple = ()
    qvel_index: tuple = ()
    coupled: CoupledTree | None = None
    import_s: float = math.nan
    fits_from_cache: bool = False
    warnings: tuple = ()

    def mujoco_model(self):
        """The prepared MuJoCo model (welded, contact off), compiled anew."""
        return prepare_model(self.source, self.options)[1]


# -- model preparation -------------------------------------------------------------------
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


def length_range_hint(spec, message: str) -> str:
    """MuJoCo's "Lengthrange computation did not converge in actuator N" with the actuator's
    name and the fix (an explicit ``lengthrange`` on it, read with ``<compiler><lengthrange
    useexisting="true"/></compiler>``); other messages unchanged."""
    m = re.search(r"[Ll]ength ?range computation did not converge in actuator (\d+)", message)
    if not m:
        return message
    i = int(m.group(1))
    acts = list(spec.actuators)
    name = acts[i].name if 0 <= i < len(acts) and acts[i].name else f"number {i}"
    return (f"MuJoCo's search for the length range of actuator {name!r} did not converge ({message}); give "
            f"that muscle an explicit lengthrange=\"MIN MAX\" (m) and keep it with <compiler><lengthrange "
            f"useexisting=\"true\"/></compiler>, or widen <lengthrange timeconst/tolrange/inttotal>")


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


def mujoco_message(exc: Exception) -> str:
    """MuJoCo's parse or compile error in one line: ``"Error: X\nElement name 'a', id 1,
    line 1"`` -> ``"X (element name 'a', id 1, line 1)"``."""
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    if not lines:
        return type(exc).__name__
    head = re.sub(r"^(XML )?Error:\s*", "", lines[0])
    where = "; ".join(lines[1:])
    return f"{head} ({where[:1].lower()}{where[1:]})" if where else head


def read_spec(path: str):
    """``MjSpec.from_file(path)`` with MuJoCo's warnings held back while it parses (its
    "XML contains a 'NaN'" is :func:`non_finite_numbers`' to report, in one line)."""
    import mujoco

    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda message: None)
    try:
        return mujoco.MjSpec.from_file(path)
    finally:
        mujoco.set_mju_user_warning(previous)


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


def model_key(model, options: ImportOptions) -> str:
    import mujoco

    size = mujoco.mj_sizeModel(model)
    buf = np.zeros(size, dtype=np.uint8)
    mujoco.mj_saveModel(model, None, buf)
    h = hashlib.sha256(buf.tobytes())
    h.update(json.dumps(asdict(options), sort_keys=True).encode())
    h.update(f"format {IMPORT_FORMAT} mujoco {mujoco.__version__}".encode())
    return h.hexdigest()


def read_couplings(model) -> tuple:
    """The active mjEQ_JOINT equalities as :class:`Coupling` (others refused)."""
    import mujoco

    name = lambda j: mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)  # noqa: E731
    out = []
    for e in range(model.neq):
        kind = mujoco.mjtEq(model.eq_type[e])
        if not model.eq_active0[e]:
            continue
        if kind != mujoco.mjtEq.mjEQ_JOINT:
            raise MJCFImportError(f"equality {e} is {kind.name}; only joint couplings (mjEQ_JOINT) "
                                  f"can be eliminated into independent coordinates")
        j2 = model.eq_obj2id[e]
        out.append(Coupling(name(model.eq_obj1id[e]), name(j2) if j2 >= 0 else None,
                            tuple(float(c) for c in model.eq_data[e, :5])))
    return tuple(out)


# -- muscles ------------------------------------------------------------------------------
#: Shortest tendon slack length, as a fraction of the muscle's shortest path length.
MIN_SLACK_FRACTION = 0.05

MUJOCO_MUSCLE_NOTES = (
    "MuJoCo's own muscle model, as MuJoCo evaluates it (mju_muscleGain, mju_muscleBias, "
    "mju_muscleDynamics: piecewise-quadratic force-length with lmin/lmax, force-velocity with "
    "vmax/fvmax, passive fpmax, range, force or scale/acc0, timeconst and tausmooth): rigid "
    "tendons, no pennation; the forms differ from MuJoCo's model by the path surrogates only",
)

#: What of MuJoCo's muscle model does not map onto De Groote's (``muscle="degroote2016"``).
MUSCLE_NOTES = (
    "MuJoCo's piecewise-quadratic active force-length curve (lmin, lmax) is replaced by De "
    "Groote's three Gaussian-like terms (their width is fixed, not set by lmin/lmax)",
    "MuJoCo's force-velocity curve (vmax, fvmax) by De Groote's asinh curve: vmax maps "
    "(v_max in optimal lengths per second); fvmax does not (De Groote's eccentric plateau is 1.79)",
    "MuJoCo's passive force (fpmax, reached at (1 + lmax)/2) by De Groote's exponential passive "
    "curve, zero at the optimal length: fpmax does not map",
    "activation: MuJoCo's first-order dynamics with tau_act, tau_deact (and tausmooth) by De "
    "Groote's eqs. 1-2 with the same two time constants; tausmooth does not map",
    "force: MuJoCo's F0 (force, or scale / acc0) maps to F_max; the optimal fiber length is "
    "MuJoCo's L0 = (lengthrange1 - lengthrange0) / (range1 - range0) and the tendon slack length "
    "lengthrange0 - range0 L0, so the rigid-tendon fiber length equals MuJoCo's normalised length",
    "compliant tendons (tendon='compliant') add De Groote's tendon curve (kT = 35) and fiber "
    "damping; MuJoCo's tendons are rigid, and MuJoCo muscles have no pennation (none is added)",
    "where that slack length would be below 5 % of the shortest path length (MuJoCo's length "
    "range too wide for its range), the tendon is that short and the optimal fiber length puts "
    "MuJoCo's mid-range at the same normalised length (0.9); such muscles are listed as remapped",
    "where MuJoCo's length range (lengthrange, computed by MuJoCo at compile time or given in "
    "the file) does not cover the tendon's lengths sampled over the joint ranges (by more than "
    "2 % of its width), it is widened to cover them before the mapping above: a fiber must "
    "stay longer than zero at every posture the forms may reach; listed as remapped",
)


def muscle_mapping(model, actuator: int, sampled=None) -> dict:
    """MuJoCo's parameters of muscle ``actuator`` and what :func:`map_muscle` makes of them."""
    m = map_muscle(model, actuator, ImportOptions(tendon="rigid"), sampled)
    g = model.actuator_gainprm[actuator]
    lr0, lr1 = (float(v) for v in model.actuator_lengthrange[actuator])
    return {"muscle": m.name, "F_max_N": m.max_isometric_force, "l_opt_m": m.optimal_fiber_length,
            "l_slack_m": m.tendon_slack_length, "v_max": m.max_contraction_velocity,
            "tau_act_s": m.curves.tau_activation, "tau_deact_s": m.curves.tau_deactivation,
            "remapped": is_remapped(model, actuator, m),
            "length_range_widened": length_range(model, actuator, sampled)[2],
            "sampled_length_range": list(sampled) if sampled is not None else None,
            "mujoco": {"range": [float(g[0]), float(g[1])], "lengthrange": [lr0, lr1],
                       "lmin": float(g[4]), "lmax": float(g[5]), "fpmax": float(g[7]),
                       "fvmax": float(g[8])}}


def is_remapped(model, actuator: int, muscle: DeGrooteMuscle) -> bool:
    """Whether :func:`map_muscle` moved ``muscle``'s optimal fiber length off MuJoCo's L0
    (a widened length range, or the shortest-tendon floor)."""
    g = model.actuator_gainprm[actuator]
    lr0, lr1 = (float(v) for v in model.actuator_lengthrange[actuator])
    return bool(abs(muscle.optimal_fiber_length - (lr1 - lr0) / (g[1] - g[0])) > 1e-12)


def length_range(model, actuator: int, sampled=None) -> tuple[float, float, bool]:
    """(lr0, lr1, widened): MuJoCo's length range of ``actuator``, widened to cover the
    ``sampled`` (min, max) tendon lengths over the joint ranges where they reach more than
    :data:`RANGE_TOLERANCE` of its width beyond it."""
    lr0, lr1 = (float(v) for v in model.actuator_lengthrange[actuator])
    if sampled is None or not all(math.isfinite(v) for v in sampled):
        return lr0, lr1, False
    tol = RANGE_TOLERANCE * (lr1 - lr0)
    if sampled[0] < lr0 - tol or sampled[1] > lr1 + tol:
        return min(lr0, float(sampled[0])), max(lr1, float(sampled[1])), True
    return lr0, lr1, False


#: Share of the length range by which the sampled lengths may exceed it before it is widened.
RANGE_TOLERANCE = 0.02


def map_muscle(model, actuator: int, options: ImportOptions, sampled=None) -> DeGrooteMuscle:
    """The De Groote muscle of MuJoCo muscle ``actuator`` (see :data:`MUSCLE_NOTES`);
    ``sampled``: MuJoCo's (shortest, longest) length of its tendon over the joint ranges."""
    import mujoco

    g = model.actuator_gainprm[actuator]
    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, actuator) or f"muscle{actuator}"
    r0, r1 = float(g[0]), float(g[1])
    F0 = peak_force(model, actuator)
    lr0, lr1, _ = length_range(model, actuator, sampled)
    if not (r1 > r0 and lr1 > lr0 and F0 > 0):
        raise MJCFImportError(f"muscle {name!r}: range {r0, r1}, lengthrange {lr0, lr1}, force {F0}: "
                              f"expected range1 > range0, lengthrange1 > lengthrange0 and a positive force")
    L0 = (lr1 - lr0) / (r1 - r0)
    slack = lr0 - r0 * L0
    if slack < MIN_SLACK_FRACTION * lr0:
        # MuJoCo's normalisation leaves no tendon (the length range is too wide for its
        # range): keep a short tendon and put MuJoCo's mid-range at the same normalised
        # fiber length (0.9 with the default range 0.75-1.05).
        slack = MIN_SLACK_FRACTION * lr0
        L0 = (0.5 * (lr0 + lr1) - slack) / (0.5 * (r0 + r1))
    dyn = model.actuator_dynprm[actuator]
    curves = replace(DEGROOTE2016_CURVES, name=f"degroote2016 (tau {dyn[0]:g}, {dyn[1]:g} s)",
                     tau_activation=float(dyn[0]), tau_deactivation=float(dyn[1]))
    return DeGrooteMuscle(name=name, max_isometric_force=F0, optimal_fiber_length=L0,
                          tendon_slack_length=slack, max_contraction_velocity=float(g[6]),
                          rigid_tendon=options.tendon == "rigid", curves=curves,
                          fiber_damping=0.0 if options.tendon == "rigid" else options.fiber_damping)


# -- path surrogates ----------------------------------------------------------------------
def _monomials(k: int, degree: int) -> tuple:
    return tuple(e for d in range(degree + 1) for e in itertools.product(range(d + 1), repeat=k)
                 if sum(e) == d)


class _Sampler:
    """MuJoCo tendon lengths and reduced moment arms at independent coordinates."""

    def __init__(self, model, coupled: CoupledTree):
        import mujoco

        self.m, self.d = model, mujoco.MjData(model)
        self.coupled = coupled
        q = ca.SX.sym("q", coupled.n_dof)
        phi = coupled.full_positions(q)
        self.phi = ca.Function("phi", [q], [phi, ca.jacobian(phi, q)])
        tree_names = coupled.tree.joint_names
        jid = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in tree_names]
        self.qadr = np.array([model.jnt_qposadr[j] for j in jid])
        self.vadr = np.array([model.jnt_dofadr[j] for j in jid])

    def __call__(self, q):
        import mujoco

        phi, J = (np.asarray(v) for v in self.phi(q))
        self.d.qpos[:] = self.m.qpos0
        self.d.qpos[self.qadr] = phi.ravel()
        mujoco.mj_kinematics(self.m, self.d)
        mujoco.mj_comPos(self.m, self.d)
        mujoco.mj_tendon(self.m, self.d)
        dense = np.zeros((self.m.ntendon, self.m.nv))
        mujoco.mju_sparse2dense(dense, self.d.ten_J, self.m.ten_J_rownnz, self.m.ten_J_rowadr,
                                self.m.ten_J_colind)
        # dL/dq_r = ten_J[:, dofs of the tree joints] @ dphi/dq_r
        return self.d.ten_length.copy(), dense[:, self.vadr] @ J


#: Pairs of nearby postures :func:`path_jumps` compares, and how far apart (a share of
#: each coordinate's range, uniformly at random in +-).
JUMP_PAIRS, JUMP_STEP = 2000, 0.02
#: A length change this much beyond the moment arms' prediction is a jump, mm. On paths
#: without one the trapezoidal prediction is good to about 1e-3 mm at these steps
#: (median over the muscles of MyoSuite's elbow, hand, arm and legs: 5e-4 to 3e-3 mm).
JUMP_MM = 0.1


def path_jumps(sample, bounds, tendons, rng, pairs: int = JUMP_PAIRS, step: float = JUMP_STEP):
    """(largest jump (m), posture midway across it) of each tendon in ``tendons``.

    ``sample(q)`` returns (lengths of every tendon, moment arms dL/dq [tendon, coordinate]).
    For each of ``pairs`` random postures q and a neighbour q' (each coordinate moved by
    up to ``step`` of its range), the jump is |L(q') - L(q) - (R(q) + R(q')) (q' - q) / 2|:
    the trapezoidal rule on the moment arms predicts a continuous path's change to third
    order in the step, so what remains is the path's jump between the two. A jump is found
    where some pair straddles it (on MyoSuite's jumping tendons 1-19 of 2000 pairs did);
    one no pair crosses is not.
    """
    bounds = np.asarray(bounds, float)
    width = bounds[:, 1] - bounds[:, 0]
    Q = bounds[:, 0] + rng.uniform(0, 1, (pairs, len(bounds))) * width
    Q2 = np.clip(Q + step * width * rng.uniform(-1, 1, Q.shape), bounds[:, 0], bounds[:, 1])
    a, b = [sample(q) for q in Q], [sample(q) for q in Q2]
    L1, L2 = np.array([v[0] for v in a]), np.array([v[0] for v in b])
    R = np.array([v[1] for v in a]) + np.array([v[1] for v in b])
    jump = np.abs(L2 - L1 - 0.5 * np.einsum("ntc,nc->nt", R, Q2 - Q))[:, list(tendons)]
    worst = np.argmax(jump, axis=0)
    return [(float(jump[k, i]), 0.5 * (Q[k] + Q2[k])) for i, k in enumerate(worst)]


#: A fit whose length is off by more than this (mm) at the edges and corners of the ranges,
#: or whose moment arm is off by more than this share of its largest there, is warned of.
FIT_LENGTH_MM, FIT_MOMENT_ARM_SHARE = 1.0, 0.05
#: Postures at the edges and corners of the ranges :func:`edge_postures` draws.
EDGE_POSTURES = 400


def edge_postures(bounds, rng, n: int = EDGE_POSTURES) -> np.ndarray:
    """Postures on the boundary of the box of ranges: every corner (each coordinate at its
    lower or upper limit) where there are at most ``n / 2`` of them, else ``n / 2`` random
    corners; and ``n / 2`` edge postures (each coordinate at a limit with probability 1/2,
    the others uniform within range)."""
    bounds = np.asarray(bounds, float)
    k = len(bounds)
    lo, hi = bounds[:, 0], bounds[:, 1]
    if 2 ** k <= n // 2:
        corners = np.array(list(itertools.product((0, 1), repeat=k)), float)
    else:
        corners = rng.integers(0, 2, (n // 2, k)).astype(float)
    edges = rng.uniform(0, 1, (n // 2, k))
    at = rng.uniform(0, 1, edges.shape) < 0.5
    edges[at] = np.round(rng.uniform(0, 1, int(at.sum())))
    return lo + np.vstack([corners, edges]) * (hi - lo)


#: Most polynomial terms a path surrogate may have (degree is lowered until it fits).
MAX_TERMS = 210


def _design(data, t, span, exps, centre, half):
    """Rows of lengths and of moment arms (dL/dq_c of each spanned c) for tendon t;
    ``data`` is (Q [n, n_dof], L [n, ntendon], R [n, ntendon, n_dof])."""
    Q, L, R = data
    sp = list(span)
    E = np.array(exps, int).reshape(len(exps), len(span))
    Z = (Q[:, sp] - centre[sp]) / half[sp]                       # (n, k)
    AL = np.prod(Z[:, None, :] ** E[None, :, :], axis=2)          # (n, terms)
    blocks, yR = [], []
    for ci, c in enumerate(span):
        Ed = E.copy()
        Ed[:, ci] = np.maximum(Ed[:, ci] - 1, 0)
        blocks.append(E[:, ci] * np.prod(Z[:, None, :] ** Ed[None, :, :], axis=2) / half[c])
        yR.append(R[:, t, c])
    AR = np.vstack(blocks) if blocks else np.zeros((0, len(exps)))
    return AL, L[:, t], AR, (np.concatenate(yR) if yR else np.zeros(0))


def fit_paths(model, coupled: CoupledTree, tendons, names, options: ImportOptions) -> tuple:
    """A :class:`PathFit` per muscle (``tendons``: MuJoCo tendon ids, ``names``: muscles).

    The degree is, per muscle, the lowest of 1 .. ``path_degree`` (at most :data:`MAX_TERMS`
    terms) whose moment-arm error on a validation set, drawn apart from the fitting
    postures, is within 10 % of the best degree's; the recorded errors are on a third,
    held-out set.
    """
    rng = np.random.default_rng(options.seed)
    bounds = np.array([j.range if j.range is not None else (-math.pi, math.pi)
                       for j in coupled.independent_joints], float)
    sample = _Sampler(model, coupled)

    def postures(n):
        return bounds[:, 0] + rng.uniform(0, 1, (n, len(bounds))) * (bounds[:, 1] - bounds[:, 0])

    probe = [sample(q) for q in postures(200)]
    spans = [np.where(np.max(np.abs(np.array([p[1][t] for p in probe])), axis=0) > 1e-4)[0]
             for t in tendons]
    widest = max((min(len(_monomials(len(s), options.path_degree)), MAX_TERMS) for s in spans), default=1)
    n_fit = options.fit_postures or max(600, 40 * widest)
    def data(n, edges=0):
        Q = postures(n) if not edges else np.vstack([postures(n - edges), edge_postures(bounds, rng, edges)])
        out = [sample(q) for q in Q]
        return Q, np.array([o[0] for o in out]), np.array([o[1] for o in out])

    train = data(n_fit, int(round(options.edge_share * n_fit)))
    valid, test = data(max(100, options.test_postures // 2)), data(options.test_postures)
    EQ = edge_postures(bounds, rng)
    edge_out = [sample(q) for q in EQ]
    edge = (EQ, np.array([o[0] for o in edge_out]), np.array([o[1] for o in edge_out]))
    centre = bounds.mean(axis=1)
    half = np.maximum((bounds[:, 1] - bounds[:, 0]) / 2, 1e-6)
    jumps = path_jumps(sample, bounds, tendons, rng)
    fits = []
    for t, name, span, (jump, at) in zip(tendons, names, spans, jumps):
        span = tuple(int(c) for c in span)
        tried = []
        for degree in range(1, options.path_degree + 1):
            exps = _monomials(len(span), degree)
            if len(exps) > MAX_TERMS and tried:
                break
            AL, yL, AR, yR = _design(train, t, span, exps, centre, half)
            A, y = (np.vstack([AL, AR]), np.concatenate([yL, yR])) if len(AR) else (AL, yL)
            coef = np.linalg.lstsq(A, y, rcond=None)[0]
            VL, vL, VR, vR = _design(valid, t, span, exps, centre, half)
            err = np.sqrt(np.mean((VR @ coef - vR) ** 2)) if len(VR) else np.sqrt(np.mean((VL @ coef - vL) ** 2))
            tried.append((err, exps, coef))
        # the lowest degree within 10 % of the best validation error: fewer terms for about
        # the same accuracy (every term costs in each evaluation and its derivatives)
        floor = min(e for e, _, _ in tried)
        _, exps, coef = next(t for t in tried if t[0] <= 1.1 * floor + 1e-12)
        TL, tL, TR, tR = _design(test, t, span, exps, centre, half)
        eL = TL @ coef - tL
        eR = (TR @ coef - tR) if len(TR) else np.zeros(0)
        # the surrogate's moment arms about coordinates the tendon does not span are zero
        others = [c for c in range(coupled.n_dof) if c not in span]
        if others:
            eR = np.concatenate([eR, test[2][:, t, others].ravel()])
        eR = eR if eR.size else np.zeros(1)
        EL, eL_, ER, eR_ = _design(edge, t, span, exps, centre, half)
        edge_len = float(1e3 * np.max(np.abs(EL @ coef - eL_)))
        edge_ma = float(1e3 * np.max(np.abs(ER @ coef - eR_))) if len(ER) else 0.0
        biggest = float(1e3 * np.max(np.abs(edge[2][:, t, :]))) if edge[2].size else 0.0
        lengths = np.concatenate([train[1][:, t], valid[1][:, t], test[1][:, t]])
        fits.append(PathFit(name, span, tuple(tuple(int(k) for k in e) for e in exps),
                            tuple(float(c) for c in coef),
                            tuple(float(centre[c]) for c in span), tuple(float(half[c]) for c in span),
                            float(1e3 * np.sqrt(np.mean(eL ** 2))), float(1e3 * np.max(np.abs(eL))),
                            float(1e3 * np.sqrt(np.mean(eR ** 2))), float(1e3 * np.max(np.abs(eR))),
                            float(lengths.min()), float(lengths.max()), float(1e3 * jump),
                            tuple(float(at[c]) for c in span), edge_len, edge_ma,
                            edge_ma / biggest if biggest > 0 else 0.0))
    return tuple(fits)


def _fits_cache_path(key: str) -> Path:
    return cache_directory().parent / "imports" / f"{key[:24]}.json"


def _load_fits(key: str):
    """The cached path fits of ``key``; None (refit) when absent, and also when the file is
    not such a record (then one line says so)."""
    p = _fits_cache_path(key)
    try:
        doc = json.loads(p.read_text())
    except (FileNotFoundError, NotADirectoryError):
        return None
    except (OSError, ValueError, RecursionError) as exc:
        notice(f"path-fit cache {p}: unreadable ({type(exc).__name__}); fitting again")
        return None
    try:
        if not isinstance(doc, dict) or doc.get("key") != key or not isinstance(doc.get("fits"), list):
            raise TypeError("not a record of this model's fits")
        fits = tuple(PathFit(**{k: tuple(map(tuple, v)) if k == "exponents" else
                                (tuple(v) if isinstance(v, list) else v) for k, v in f.items()})
                     for f in doc["fits"])
        if not fits or not all(np.all(np.isfinite(np.asarray(f.coefficients, float))) for f in fits):
            raise TypeError("no fits, or fits with coefficients that are not finite")
    except (TypeError, ValueError, AttributeError) as exc:
        notice(f"path-fit cache {p}: {exc}; fitting again")
        return None
    return fits


def _store_fits(key: str, fits) -> None:
    check_cache_root()
    p = _fits_cache_path(key)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_suffix(f".tmp{os.getpid()}")
    tmp.write_text(json.dumps({"key": key, "fits": [asdict(f) for f in fits]}))
    os.replace(tmp, p)


# -- the problem --------------------------------------------------------------------------
def _softplus(x, eps):
    """eps log(1 + exp(x / eps)), without overflow (its derivative stays finite too)."""
    y = x / eps
    return eps * (ca.fmax(y, 0) + ca.log1p(ca.exp(-ca.fabs(y))))


def _sigmoid(x, eps):
    """1 / (1 + exp(-x / eps)) as (1 + tanh(x / 2 eps)) / 2, without overflow."""
    return 0.5 * (1 + ca.tanh(x / (2 * eps)))


def limit_torques(coupled: CoupledTree, T: float):
    """Smooth joint-limit torques on the independent coordinates (module docstring)."""
    q0 = np.array([j.ref for j in coupled.independent_joints])
    q = ca.SX.sym("q", coupled.n_dof)
    M0 = np.asarray(ca.Function("M", [q], [coupled.mass_matrix(q)])(q0))
    eps = 1e-3  # rad or m: width of the smooth onset

    def torque(qq, qd):
        out = []
        for i, j in enumerate(coupled.independent_joints):
            if j.range is None:
                out.append(0)
                continue
            lo, hi = j.range
            k, c = M0[i, i] / T ** 2, 2 * M0[i, i] / T
            below, above = lo - qq[i], qq[i] - hi
            out.append(k * (_softplus(below, eps) - _softplus(above, eps))
                       - c * (_sigmoid(below, eps) + _sigmoid(above, eps)) * qd[i])
        return out
    return torque


def _muscle_label(options: ImportOptions) -> str:
    if options.muscle == "mujoco":
        return "MuJoCo's muscles"
    return f"De Groote muscles, {options.tendon} tendons"


def import_mjcf(path: str, options: ImportOptions | None = None, *, name: str | None = None,
                cache: bool = True) -> ImportedProblem:
    """Import an MJCF model (see module docstring). ``name`` defaults to the file's stem."""
    import mujoco

    start = time.perf_counter()
    options = options or ImportOptions()
    path = os.path.abspath(os.fspath(path))
    spec, model, notes = prepare_model(path, options)
    name = name or identifier(Path(path).stem)
    muscles, tendons = [], []
    for a in range(model.nu):
        if mujoco.mjtDyn(model.actuator_dyntype[a]) != mujoco.mjtDyn.mjDYN_MUSCLE:
            continue
        if mujoco.mjtTrn(model.actuator_trntype[a]) != mujoco.mjtTrn.mjTRN_TENDON:
            an = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a)
            raise MJCFImportError(f"MJCF file {path!r}: muscle {an!r} acts on a "
                                  f"{mujoco.mjtTrn(model.actuator_trntype[a]).name}; the import "
                                  f"needs muscles on tendons (<muscle tendon=...>)")
        muscles.append(a)
        tendons.append(int(model.actuator_trnid[a, 0]))
    if not muscles:
        raise MJCFImportError(f"MJCF file {path!r} has no <muscle> actuators on tendons; a "
                              f"musculoskeletal problem needs at least one")
    couplings = read_couplings(model)
    coupled = CoupledTree(tree_from_mujoco(model, name), couplings)
    if couplings:
        notes.append(f"{len(couplings)} joint couplings eliminated: {coupled.n_dof} independent "
                     f"coordinates of {coupled.tree.nv}")
    key = model_key(model, options)
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a) or f"muscle{a}" for a in muscles]
    fits = _load_fits(key) if cache else None
    from_cache = fits is not None
    if fits is None:
        fits = fit_paths(model, coupled, tendons, names, options)
        if cache:
            _store_fits(key, fits)
    if options.muscle == "mujoco":
        mus = [muscle_from_mujoco(model, a, n) for a, n in zip(muscles, names)]
        early = [n for a, n in zip(muscles, names) if model.actuator_actearly[a]]
        if early:
            notes.append(f"actearly on {', '.join(early)}: MuJoCo computes their force from the "
                         f"activation at the end of each step, which no ODE has; the forms use the "
                         f"activation itself, so the native variant differs from them by that")
        muscle_notes = MUJOCO_MUSCLE_NOTES
    else:
        mus = [map_muscle(model, a, options, (f.min_length_m, f.max_length_m)) for a, f in zip(muscles, fits)]
        muscle_notes = MUSCLE_NOTES
    warnings = fit_warnings(fits, coupled, options)
    if options.muscle != "mujoco":
        remapped = [m.name for a, m in zip(muscles, mus) if is_remapped(model, a, m)]
        if remapped:
            warnings.append(f"muscles remapped (MuJoCo's length range does not give a De Groote muscle as "
                            f"it stands; see the muscle notes): {', '.join(remapped)}")
    limits = limit_torques(coupled, options.limit_time_constant)

    def passive(q, qd):
        damp = coupled.passive_joint_forces(q, qd)
        lim = limits(q, qd)
        return [damp[i] + lim[i] for i in range(coupled.n_dof)]

    jid = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in coupled.joint_names]
    bounds = tuple(j.range if j.range is not None else (-math.pi, math.pi)
                   for j in coupled.independent_joints)
    problem = ImportedProblem(
        name=name,
        description=(f"{Path(path).name}: {coupled.n_dof} coordinates, {len(mus)} muscles "
                     f"({_muscle_label(options)}), imported from MJCF"),
        skeleton=coupled,
        actuators=tuple(Actuator(m, MusclePath.from_polynomial(f.polynomial)) for m, f in zip(mus, fits)),
        passive_torque=passive, coordinate_bounds=bounds, scenarios={},
        source=path, options=options, model_key=key, path_fits=fits, muscle_notes=muscle_notes,
        preparation=tuple(notes), tendon_ids=tuple(tendons), actuator_ids=tuple(muscles),
        qpos_index=tuple(int(model.jnt_qposadr[j]) for j in jid),
        qvel_index=tuple(int(model.jnt_dofadr[j]) for j in jid), coupled=coupled,
        import_s=time.perf_counter() - start, fits_from_cache=from_cache, warnings=tuple(warnings))
    return problem


def fit_warnings(fits, coupled: CoupledTree, options: ImportOptions) -> list[str]:
    """One line per path fit over the thresholds at the edges and corners of the ranges, and
    per path MuJoCo itself makes jump, each with what to do."""
    out = []
    names = [j.name for j in coupled.independent_joints]
    for f in fits:
        over = f.over_thresholds
        if over:
            raise_degree = (f"raise the path degree (now {options.path_degree}, at most 6) or "
                            if options.path_degree < 6 else "")
            out.append(f"path fit of {f.muscle}: {over} at the edges and corners of the joint ranges "
                       f"(RMS inside {f.rms_moment_arm_mm:.3g} mm); {raise_degree}narrow the ranges of "
                       f"{', '.join(names[c] for c in f.coordinates)} to what the motions need")
        if f.discontinuous:
            at = ", ".join(f"{names[c]} {v:.3g}" for c, v in zip(f.coordinates, f.jump_at))
            out.append(f"MuJoCo's own path of {f.muscle} jumps by {f.max_jump_mm:.3g} mm near ({at}): its "
                       f"wrapping switches there; no smooth surrogate follows a jump, so the forms differ "
                       f"from MuJoCo's model near it (check the wrapping objects and side sites)")
    return out


#: The longest problem name (it becomes part of generated C names and file names).
MAX_NAME = 64
_NAME = re.compile(r"[A-Za-z][A-Za-z0-9]*(_[A-Za-z0-9]+)*_?")


def identifier(stem: str) -> str:
    """A problem name from a file stem: ASCII letters, digits and single underscores,
    starting with a letter, at most :data:`MAX_NAME` characters (what CasADi's function
    names and the compiled libraries' file names take)."""
    ascii_stem = unicodedata.normalize("NFKD", stem).encode("ascii", "ignore").decode()
    s = re.sub(r"_+", "_", re.sub(r"[^A-Za-z0-9]", "_", ascii_stem)).strip("_")
    s = s if s and s[0].isalpha() else f"m_{s}".rstrip("_")
    return s[:MAX_NAME].rstrip("_")


def name_problem(name: str) -> str | None:
    """Why ``name`` cannot name a problem (None: it can; see :func:`identifier`)."""
    if len(name) > MAX_NAME:
        return f"is {len(name)} characters long; use at most {MAX_NAME}"
    if not _NAME.fullmatch(name):
        return ("must be ASCII letters, digits and single underscores, starting with a letter "
                f"(e.g. {identifier(name)!r})")
    return None
