"""``mskbench validate --mjcf PATH``: the release battery of a user's own MuJoCo model.

It answers the releaser's question: does the model, with the integrator and timestep it
ships with (``<option integrator=... timestep=...>``), stay within the error budget, and
are its muscle paths, ranges and limits sound? Groups of checks in order of cost (every
threshold and its source in :data:`THRESHOLDS` and in the report):

``span``, ``moment_arms``
    At the start and 24 configurations uniform in the joints' ranges: every actuator has
    a moment arm about some hinge/slide joint, and MuJoCo's ``actuator_moment`` equals
    central differences of ``actuator_length`` (tendon wrapping included).
``length_range``
    Every muscle's ``lengthrange`` covers its lengths when each joint moves through its
    range alone.
``operating_range``, ``joint_limits``
    Over each scenario (an RK4 run at 0.1 ms): each muscle's normalised length stays in
    its ``range`` (slack or over-stretched fibres named with time and value), and no
    joint is driven past its range.
``timestep``
    Per scenario, a reference (MuJoCo RK4 at 10 us, converged when RK4 at twice its step
    is within ``convergence_tol_deg`` of it on every coordinate; see :func:`_sweep`); every MuJoCo integrator
    over 1-2-5 steps from 20 us to 20 ms (and the shipped timestep), divergence from
    MuJoCo's warnings; the shipped integrator and timestep judged against the budget;
    per integrator the max stable step ("≥" where it is the sweep's edge), the
    recommended timestep (largest stable step within budget, every smaller one too) and
    its CPU cost per simulated second; error-vs-step and cost-vs-error figures.

A failed path check (``span``, ``moment_arms``) skips the sweep, saying so (``full``
runs it anyway). Scenarios: every actuator at 0.5 for 1 s, paper 000's ramp shape in 1 s,
and a user's file (:func:`load_scenario_file`). Results go to ``DIR/results.sqlite``
(suite ``validate``: the same check rows as ``--osim``) and ``DIR/validate-<model>.html``
(:func:`reports.validation.mjcf_page`); ``mskbench validate`` exits 1 on a failure.
"""

from __future__ import annotations

import csv
import math
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import mujoco
import numpy as np

from mskbench.formulations.kernels.library import NO_KERNELS
from mskbench.formulations.mjcf_import.errors import mujoco_message
from mskbench.formulations.mjcf_import.fitting import JUMP_MM, path_jumps
from mskbench.formulations.mjcf_import.errors import length_range_hint
from mskbench.formulations.mjcf_import.options import MJCFImportError
from mskbench.formulations.mjcf_import.spec import (clear_callbacks, compile_spec, drop_joint_references,
                                                     floating_roots, model_file_problem, non_finite_numbers,
                                                     read_spec)
from mskbench.formulations.model.scenario import ExcitationSchedule, Scenario
from mskbench.formulations.mujoco.base import MuJoCoModelForm
from mskbench.formulations.skeletons.coupled import couplings_from_mujoco
from mskbench.reports.format import at_least as _edge

from ..methods import METHODS, simulate
from ..results.store import ResultRow
from .checks import Check, GroupClock, check_rows, checks_json, guarded, headline, skipped

#: MuJoCo actuator dynamics/gain/bias types the validator handles (not 'user').
_DYN = {"none", "integrator", "filter", "filterexact", "muscle"}
_GAIN = {"fixed", "affine", "muscle"}
_BIAS = {"none", "affine", "muscle"}
REFERENCE_STEP = 1e-5
#: The longest scenario the battery simulates, s (its RK4 reference at REFERENCE_STEP keeps
#: every millisecond: 60 s is 6 million steps).
MAX_SCENARIO_S = 60.0
STEPS = (2e-5, 5e-5, 1e-4, 2e-4, 5e-4, 1e-3, 2e-3, 5e-3, 1e-2, 2e-2)


class MJCFError(ValueError):
    """A user's MJCF file cannot be validated; the message names the file and element."""


@dataclass(eq=False)
class UserMJCFForm(MuJoCoModelForm):
    """A user's compiled MJCF model as a MuJoCo form (:mod:`formulations.mujoco.base`): its
    state is MuJoCo's own (qpos, qvel, act), its muscles MuJoCo's, and it has no callbacks."""

    name: str
    path: str
    model: object
    data: object
    angle_indices: tuple
    translation_indices: tuple = ()
    shipped_timestep: float = 0.002
    shipped_integrator: str = "mjINT_EULER"
    start_qpos: tuple = ()
    start_act: tuple = ()
    #: What was done to the file before validating it (a floating base welded), in words.
    preparation: tuple = ()
    variant = "user"
    _cache: dict = field(default_factory=dict)

    @property
    def n_states(self):
        return self.model.nq + self.model.nv + self.model.na

    @property
    def n_controls(self):
        return self.model.nu

    @property
    def act_slots(self) -> tuple:
        m = self.model
        return tuple(range(m.nq + m.nv, m.nq + m.nv + m.na))

    @property
    def excitation_actuators(self) -> tuple:
        return tuple(range(self.model.nu))

    def install(self, backend: str = "vm"):
        """A user's model has no callbacks of ours: clear MuJoCo's (either backend)."""
        self.uninstall()

    def kernels(self):
        """Nothing to compile: the model is MuJoCo's alone (the C step loop still applies)."""
        return NO_KERNELS

    def state(self, template=None):
        d = self.data
        return np.concatenate([d.qpos, d.qvel, d.act])

    def set_state(self, x):
        m = self.model
        self.data.qpos[:] = x[:m.nq]
        self.data.qvel[:] = x[m.nq:m.nq + m.nv]
        self.data.act[:] = x[m.nq + m.nv:]


def load_user_mjcf(path: str, weld: bool = True) -> UserMJCFForm:
    """Load and check ``path``; :class:`MJCFError` names the file and element on failure.

    A floating base (a free joint, or joints giving the root body translation, as
    MyoConverter writes an OpenSim pelvis: :func:`formulations.mjcf_import.spec.floating_roots`)
    is welded at the pose the file gives it, as ``mskbench import`` does (with what names
    its joints rewritten, and the keyframes without them), so that ``validate`` and
    ``import`` judge one model; ``weld=False`` (``--no-weld``) keeps it. The form's
    ``preparation`` says what was done."""
    problem = model_file_problem(path)
    if problem:
        raise MJCFError(f"--mjcf {path!r} {problem}")

    clear_callbacks()  # compiling muscles simulates: no form's callback may run there
    try:
        spec = read_spec(path)
        bad = non_finite_numbers(spec)
    except ValueError as exc:
        raise MJCFError(f"--mjcf {path!r}: MuJoCo could not read it: {mujoco_message(exc)}") from None
    if bad:  # compiled, a muscle's length-range search on them would never end
        raise MJCFError(f"--mjcf {path!r}: numbers that are not finite (NaN or infinite) in "
                        f"{'; '.join(bad[:5])}{' ...' if len(bad) > 5 else ''}; give finite values")
    try:
        model = mujoco.MjModel.from_xml_path(path)
    except ValueError as exc:
        raise MJCFError(f"--mjcf {path!r}: MuJoCo could not load it: {length_range_hint(spec, mujoco_message(exc))}") from None
    preparation = []
    roots = floating_roots(spec) if weld else []
    if roots:
        removed = {j for r in roots for j in r.joints}
        qs, vs = [], []
        for j in removed:
            jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)
            width = {int(mujoco.mjtJoint.mjJNT_FREE): (7, 6), int(mujoco.mjtJoint.mjJNT_BALL): (4, 3)}.get(
                int(model.jnt_type[jid]), (1, 1))
            qs += range(int(model.jnt_qposadr[jid]), int(model.jnt_qposadr[jid]) + width[0])
            vs += range(int(model.jnt_dofadr[jid]), int(model.jnt_dofadr[jid]) + width[1])
        try:
            drop_joint_references(spec, removed, preparation, path)
        except MJCFImportError as exc:
            raise MJCFError(str(exc).replace("MJCF file", "--mjcf", 1)) from None
        for key in spec.keys:  # the keyframes without the welded joints' entries
            if len(key.qpos) == model.nq:
                key.qpos = np.delete(np.asarray(key.qpos), qs)
            if len(key.qvel) == model.nv:
                key.qvel = np.delete(np.asarray(key.qvel), vs)
        for root in roots:
            for j in root.joints:
                spec.delete(spec.joint(j))
            preparation.append(f"floating base of body {root.body!r} welded at the pose the file gives it, as "
                               f"`mskbench import` does: {root.describe()} (--no-weld keeps it)")
        try:
            model = compile_spec(spec)
        except ValueError as exc:
            raise MJCFError(f"--mjcf {path!r}: MuJoCo could not compile it with its floating base welded: "
                            f"{length_range_hint(spec, mujoco_message(exc))} (--no-weld keeps the base)") from None
    if model.nu == 0:
        raise MJCFError(f"--mjcf {path!r}: the model has no <actuator> elements; the validator "
                        f"excites actuators, so add at least one.")
    for i in range(model.nu):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, i) or f"#{i}"
        dyn = mujoco.mjtDyn(model.actuator_dyntype[i]).name.removeprefix("mjDYN_").lower()
        gain = mujoco.mjtGain(model.actuator_gaintype[i]).name.removeprefix("mjGAIN_").lower()
        bias = mujoco.mjtBias(model.actuator_biastype[i]).name.removeprefix("mjBIAS_").lower()
        if dyn not in _DYN or gain not in _GAIN or bias not in _BIAS:
            raise MJCFError(f"--mjcf {path!r}: actuator {name!r} has dyntype={dyn!r}, "
                            f"gaintype={gain!r}, biastype={bias!r}; the validator handles dyntype "
                            f"{sorted(_DYN)}, gaintype {sorted(_GAIN)}, biastype {sorted(_BIAS)} "
                            f"(user callbacks are not part of the file).")
    hinges = [int(model.jnt_qposadr[j]) for j in range(model.njnt)
              if int(model.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_HINGE)]
    slides = [int(model.jnt_qposadr[j]) for j in range(model.njnt)
              if int(model.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_SLIDE)]
    if not hinges and not slides:
        raise MJCFError(f"--mjcf {path!r}: no hinge or slide <joint>; nothing to measure errors on.")
    name = os.path.splitext(os.path.basename(path))[0]
    d = mujoco.MjData(model)
    if model.nkey:
        mujoco.mj_resetDataKeyframe(model, d, 0)
    return UserMJCFForm(name=name, path=path, model=model, data=mujoco.MjData(model),
                        angle_indices=tuple(hinges), translation_indices=tuple(slides),
                        shipped_timestep=float(model.opt.timestep),
                        shipped_integrator=mujoco.mjtIntegrator(int(model.opt.integrator)).name,
                        start_qpos=tuple(float(v) for v in d.qpos), start_act=tuple(float(v) for v in d.act),
                        preparation=tuple(preparation))


def default_scenarios(form: UserMJCFForm) -> list[Scenario]:
    m = form.model
    d = mujoco.MjData(m)
    if m.nkey:
        mujoco.mj_resetDataKeyframe(m, d, 0)
        start = "keyframe 0"
    else:
        start = "qpos0"
    x0 = tuple(float(v) for v in np.concatenate([d.qpos, d.qvel, d.act]))
    nu = m.nu
    const = Scenario("constant_0.5", f"every actuator excited 0.5 for 1 s from {start}", 1.0, x0,
                     ExcitationSchedule((0.0,), ((0.5,) * nu,)))
    ramp = Scenario("ramp", f"paper 000's ramp shape in 1 s from {start}: excitations up to 1 at "
                    f"0.2 s, held to 0.6 s, off", 1.0, x0,
                    ExcitationSchedule((0.0, 0.2, 0.6, 0.601, 1.0),
                                       ((0.0,) * nu, (1.0,) * nu, (1.0,) * nu, (0.0,) * nu,
                                        (0.0,) * nu)))
    return [const, ramp]


@dataclass
class _GridReference:
    """States of an RK4 run on its own grid, with the interface error code expects."""

    t: np.ndarray
    x: np.ndarray
    angle_indices: tuple
    step: float
    translation_indices: tuple = ()

    def _error(self, t, x, idx):
        k = np.rint(np.asarray(t) / self.step).astype(int)
        ok = np.isclose(k * self.step, t, rtol=0, atol=1e-9) & (k < self.t.size)
        return np.asarray(x)[ok][:, list(idx)] - self.x[k[ok]][:, list(idx)]

    def angles_deg_error(self, t, x):
        """Errors of the hinge coordinates, deg."""
        return np.degrees(self._error(t, x, self.angle_indices))

    def translations_mm_error(self, t, x):
        """Errors of the slide coordinates, mm."""
        return 1e3 * self._error(t, x, self.translation_indices)


def mujoco_methods() -> list[str]:
    return [n for n, c in METHODS.items() if c.form_kind == "mujoco"]


GROUPS = ("span", "moment_arms", "continuity", "length_range", "operating_range", "joint_limits", "couplings",
          "timestep")
#: Groups whose failure skips the timestep sweep (unless ``full``): a path that crosses no
#: joint or whose moment arms are not the derivative of its length is a broken model.
PREREQUISITES = ("span", "moment_arms")

#: name -> (value, unit, source), as in :data:`bench.validate.osim.THRESHOLDS`.
THRESHOLDS = {
    "budget_deg": (1.0, "deg RMS", "the user's error budget (--budget, default 1 deg RMS on the hinge "
                   "coordinates, and the same number in mm RMS on the slide coordinates): the shipped "
                   "timestep and every recommended one must stay within it"),
    "convergence_tol_deg": (0.01, "deg", "ours: the RK4 reference at 10 us must agree with RK4 at 5 us "
                            "to 0.01 deg, 1 % of the default budget"),
    "span_m": (1e-3, "m", "ours (as --osim): a moment arm below 1 mm about every hinge/slide joint at "
               "every sampled configuration means the path crosses no joint"),
    "moment_arm_m": (1e-4, "m", "virtual work: MuJoCo's actuator_moment is d(actuator_length)/dq; "
                     "central differences with h = 1e-6 rad err by ~1e-12 m on a smooth path, so 0.1 mm "
                     "means a wrong moment arm or a path discontinuity (wrapping side switch)"),
    "jump_mm": (JUMP_MM, "mm", "as the import's (formulations.mjcf_import.fitting.JUMP_MM): a length change "
                "between two nearby postures this much beyond what the moment arms predict (trapezoidal "
                "rule, good to ~1e-3 mm on smooth paths) is a jump in the path (a wrapping switch)"),
    "range_tolerance": (0.05, "of the range", "MuJoCo's own lengthrange computation converges to "
                        "tolrange = 0.05 of the range (mjLROpt, compiler/lengthrange): a muscle length "
                        "outside lengthrange, or a normalised length outside range, by more than that "
                        "is not round-off of the compiler's estimate"),
    "coupling_deg": (1.0, "deg (hinge), 1 mm (slide)", "ours: MuJoCo's joint couplings (mjEQ_JOINT) are "
                     "soft constraints (solref/solimp); a coupled joint more than 1 deg or 1 mm from where "
                     "its coupling puts it, under the model's own muscle forces, means the coupling does "
                     "not hold (a knee translation or a via-point body off its path)"),
    "joint_limit_deg": (1.0, "deg (hinge), 1 mm (slide)", "ours: MuJoCo's joint limits are soft "
                        "(solref/solimp); a joint driven more than 1 deg past its range by the model's own "
                        "actuators means the limit does not hold in this motion"),
}

#: Configurations sampled for the path checks: the start plus this many uniform in the
#: joints' ranges (seeded, so reruns agree).
N_SAMPLES = 24
_FD_STEP = 1e-6
#: The cheap run the range and limit checks read: MuJoCo RK4 at this step.
RANGE_STEP = 1e-4


def _t(name):
    return THRESHOLDS[name][0]


def _name(model, kind, i):
    return mujoco.mj_id2name(model, kind, i) or f"#{i}"


def _scalar_joints(model):
    """(joint id, qpos address, dof address) of every hinge and slide joint."""
    return [(j, int(model.jnt_qposadr[j]), int(model.jnt_dofadr[j])) for j in range(model.njnt)
            if int(model.jnt_type[j]) in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))]


def _muscles(model) -> list[int]:
    return [i for i in range(model.nu) if int(model.actuator_gaintype[i]) == int(mujoco.mjtGain.mjGAIN_MUSCLE)]


def _couplings(model) -> list[tuple[int, int, np.ndarray]]:
    """(dependent joint, independent joint or -1, polynomial coefficients) of every active
    joint coupling (``mjEQ_JOINT``, read by :func:`couplings_from_mujoco`): q1 - q1_0 = c0 +
    c1 d + ... + c4 d^4, d = q2 - q2_0, q_0 MuJoCo's qpos0 (engine_core_constraint.c)."""
    return [(c.dependent_id, c.independent_id, np.array(c.coefficients, float))
            for c in couplings_from_mujoco(model, refuse_others=False)]


def on_couplings(model, q) -> np.ndarray:
    """``q`` (qpos) with every coupled joint put where its coupling puts it (chains of
    couplings resolved by repeating, up to the number of couplings)."""
    q = np.array(q, float)
    cs = _couplings(model)
    for _ in range(max(1, len(cs))):
        before = q.copy()
        for j1, j2, c in cs:
            a1 = model.jnt_qposadr[j1]
            d = q[model.jnt_qposadr[j2]] - model.qpos0[model.jnt_qposadr[j2]] if j2 >= 0 else 0.0
            q[a1] = model.qpos0[a1] + c[0] + c[1] * d + c[2] * d ** 2 + c[3] * d ** 3 + c[4] * d ** 4
        if np.array_equal(q, before):
            break
    return q


def coupling_violation(model, q) -> np.ndarray:
    """|q1 - where its coupling puts it| of each coupling at qpos ``q`` (rad or m)."""
    fixed = on_couplings(model, q)
    return np.array([abs(q[model.jnt_qposadr[j1]] - fixed[model.jnt_qposadr[j1]]) for j1, _, _ in _couplings(model)])


def _free_joints(model):
    """:func:`_scalar_joints` that no coupling drives (the independent coordinates)."""
    dependent = {j1 for j1, _, _ in _couplings(model)}
    return [(j, qa, da) for j, qa, da in _scalar_joints(model) if j not in dependent]


def sample_configurations(form, n=N_SAMPLES, seed=0) -> np.ndarray:
    """qpos of the start (keyframe 0 or qpos0) and ``n`` configurations uniform in the
    limited independent scalar joints' ranges (unlimited hinges within +-pi; other
    coordinates as at the start), each on the coupled manifold: a joint a coupling drives
    (``mjEQ_JOINT``: a knee translation, a moving via-point body) is where the coupling
    puts it, not sampled alone at postures the model cannot reach."""
    m = form.model
    start = np.array(form.start_qpos, float)
    rng = np.random.default_rng(seed)
    out = [start]
    for _ in range(n):
        q = start.copy()
        for j, qa, _ in _free_joints(m):
            if m.jnt_limited[j]:
                q[qa] = rng.uniform(*m.jnt_range[j])
            elif int(m.jnt_type[j]) == 3:  # unlimited hinge
                q[qa] = rng.uniform(-math.pi, math.pi)
        out.append(on_couplings(m, q))
    return np.array(out)


def _dof_vector(model, dq) -> np.ndarray:
    """A qpos-space velocity ``dq`` of the scalar joints as a dof-space vector."""
    v = np.zeros(model.nv)
    for _, qa, da in _scalar_joints(model):
        v[da] = dq[qa]
    return v


def _lengths_and_moments(model, data, q):
    data.qpos[:] = q
    mujoco.mj_fwdPosition(model, data)
    moment = np.zeros((model.nu, model.nv))
    mujoco.mju_sparse2dense(moment, data.actuator_moment, data.moment_rownnz, data.moment_rowadr,
                            data.moment_colind)
    return data.actuator_length.copy(), moment


def path_checks(form, samples) -> tuple[list, list]:
    """(span checks, moment-arm checks): every actuator's moment arms (MuJoCo's
    actuator_moment) at ``samples`` against central differences of its length."""
    m = form.model
    d = mujoco.MjData(m)
    joints = _free_joints(m)
    coupled = bool(_couplings(m))
    worst = np.zeros(m.nu)
    where = [""] * m.nu
    peak = np.zeros(m.nu)
    peak_at = [""] * m.nu
    for k, q in enumerate(samples):
        _, moment = _lengths_and_moments(m, d, q)
        for j, qa, da in joints:
            qp, qm = q.copy(), q.copy()
            qp[qa] += _FD_STEP
            qm[qa] -= _FD_STEP
            if coupled:  # along the coupled manifold: the joints it drives move with it
                qp, qm = on_couplings(m, qp), on_couplings(m, qm)
            lp, _ = _lengths_and_moments(m, d, qp)
            lm, _ = _lengths_and_moments(m, d, qm)
            fd = (lp - lm) / (2 * _FD_STEP)
            # the moment arm about the independent coordinate: MuJoCo's per-dof moments
            # through the couplings (hinge and slide qpos and dof coincide one to one)
            dq = (qp - qm) / (2 * _FD_STEP)
            arm = moment[:, da] if not coupled else moment @ _dof_vector(m, dq)
            diff = np.abs(arm - fd)
            jn = _name(m, mujoco.mjtObj.mjOBJ_JOINT, j)
            for i in np.flatnonzero(diff > worst):
                worst[i] = diff[i]
                where[i] = (f"{jn} at sample {k}: actuator_moment {arm[i] * 1000:.4f} mm, "
                            f"d(length)/dq {fd[i] * 1000:.4f} mm")
            r = np.abs(arm)
            for i in np.flatnonzero(r > peak):
                peak[i] = r[i]
                peak_at[i] = jn
    span_m, tol = _t("span_m"), _t("moment_arm_m")
    joint_names = ", ".join(_name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j, _, _ in joints)
    span, arms = [], []
    for i in range(m.nu):
        a = _name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, i)
        ok = peak[i] > span_m
        span.append(Check("span", "actuator spans a joint", a, float(peak[i]), f"> {span_m:g}", "m", ok,
                          f"largest moment arm {peak[i] * 1000:.2f} mm about {peak_at[i]}" if ok else
                          f"moment arm below {span_m * 1000:g} mm about every hinge/slide joint "
                          f"({joint_names}) at all {len(samples)} sampled configurations: its path "
                          f"does not cross them"))
        arms.append(Check("moment_arms", "actuator_moment = d(length)/dq", a, float(worst[i]),
                          f"<= {tol:g}", "m", worst[i] <= tol,
                          f"worst {where[i]} ({len(samples)} configurations)" if where[i] else
                          f"{len(samples)} configurations"))
    return span, arms


def continuity_checks(form, seed: int = 0) -> list:
    """Every muscle's path continuous over the independent joints' ranges (on the coupled
    manifold): :func:`formulations.mjcf_import.fitting.path_jumps` on MuJoCo's own actuator lengths
    and moment arms, the jump named with its size and the posture midway across it."""
    m = form.model
    d = mujoco.MjData(m)
    joints = _free_joints(m)
    bounds = [tuple(m.jnt_range[j]) if m.jnt_limited[j] else (-math.pi, math.pi) for j, _, _ in joints]
    start = np.array(form.start_qpos, float)
    coupled = bool(_couplings(m))

    def sample(z):
        q = start.copy()
        q[[qa for _, qa, _ in joints]] = z
        q = on_couplings(m, q) if coupled else q
        L, moment = _lengths_and_moments(m, d, q)
        if not coupled:
            return L, moment[:, [da for _, _, da in joints]]
        arms = []
        for k, (_, qa, _) in enumerate(joints):
            qp, qm = q.copy(), q.copy()
            qp[qa] += _FD_STEP
            qm[qa] -= _FD_STEP
            arms.append(moment @ _dof_vector(m, (on_couplings(m, qp) - on_couplings(m, qm)) / (2 * _FD_STEP)))
        return L, np.array(arms).T

    muscles = _muscles(m)
    if not joints or not muscles:
        return []
    found = path_jumps(sample, bounds, muscles, np.random.default_rng(seed))
    names = [_name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j, _, _ in joints]
    out = []
    for i, (jump, at) in zip(muscles, found):
        a = _name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, i)
        mm = 1e3 * jump
        ok = mm <= JUMP_MM
        where = ", ".join(f"{n} {v:.3g}" for n, v in zip(names, at) if abs(v) > 0 or len(names) < 6)
        out.append(Check("continuity", "path continuous", a, mm, f"<= {JUMP_MM:g}", "mm", ok,
                         f"largest jump {mm:.3g} mm (no wrapping switch)" if ok else
                         f"the path jumps by {mm:.3g} mm near ({where}): its wrapping switches side there "
                         f"(check the wrapping objects' side sites); its force jumps with it"))
    return out


def length_range_checks(form, n_points: int = 21) -> list:
    """Every muscle's ``lengthrange`` against the lengths its path takes when each joint it
    spans moves through its range alone (the others at the start pose): MuJoCo scales the
    muscle's optimal length by lengthrange, so lengths outside it put the muscle outside
    its ``range`` (slack or over-stretched) in motions that only move one joint."""
    m = form.model
    d = mujoco.MjData(m)
    start = np.array(form.start_qpos, float)
    tol = _t("range_tolerance")
    lo = np.full(m.nu, np.inf)
    hi = np.full(m.nu, -np.inf)
    at_lo, at_hi = [""] * m.nu, [""] * m.nu
    for j, qa, da in _free_joints(m):
        if not m.jnt_limited[j]:
            continue
        jn = _name(m, mujoco.mjtObj.mjOBJ_JOINT, j)
        for v in np.linspace(*m.jnt_range[j], n_points):
            q = start.copy()
            q[qa] = v
            L, _ = _lengths_and_moments(m, d, on_couplings(m, q))
            for i in np.flatnonzero(L < lo):
                lo[i], at_lo[i] = L[i], f"{jn} = {v:.3g}"
            for i in np.flatnonzero(L > hi):
                hi[i], at_hi[i] = L[i], f"{jn} = {v:.3g}"
    out = []
    for i in _muscles(m):
        a = _name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, i)
        lr0, lr1 = (float(v) for v in m.actuator_lengthrange[i])
        if not lr1 > lr0:
            out.append(Check("length_range", "lengthrange covers the joints' ranges", a, None, f"<= {tol:g}",
                             "of the range", False, f"lengthrange {lr0:g}-{lr1:g} m is empty"))
            continue
        excess = max(lr0 - lo[i], hi[i] - lr1, 0.0) / (lr1 - lr0)
        ok = excess <= tol
        why = f"lengths {lo[i]:.5f}-{hi[i]:.5f} m over single-joint sweeps, lengthrange {lr0:.5f}-{lr1:.5f} m"
        if not ok:
            side = (f"below it at {at_lo[i]}" if lr0 - lo[i] >= hi[i] - lr1 else f"above it at {at_hi[i]}")
            why += f": {excess:.3g} of the range {side}"
        out.append(Check("length_range", "lengthrange covers the joints' ranges", a, float(excess),
                         f"<= {tol:g}", "of the range", ok, why))
    return out


def _normalised_lengths(model, lengths):
    """MuJoCo's normalised muscle length (engine_util_misc.c, mju_muscleGain):
    range0 + (L - lengthrange0) / L0 with L0 = (lengthrange1 - lengthrange0) / (range1 - range0)."""
    idx = _muscles(model)
    lr = model.actuator_lengthrange[idx]
    g = model.actuator_gainprm[idx]
    L0 = (lr[:, 1] - lr[:, 0]) / np.maximum(g[:, 1] - g[:, 0], 1e-12)
    return g[:, 0] + (lengths[:, idx] - lr[:, 0]) / np.maximum(L0, 1e-12)


def range_runs(form, scenarios) -> dict:
    """Per scenario: times, joint positions and actuator lengths (every ms) of an RK4 run at
    RANGE_STEP."""
    m = form.model
    d = mujoco.MjData(m)
    out = {}
    for sc in scenarios:
        res = simulate(form, "mujoco_rk4", sc, RANGE_STEP, time_limit=120.0, output_step=10 * RANGE_STEP)
        L = np.empty((res.t.size, m.nu))
        for k, x in enumerate(res.x):
            d.qpos[:] = x[:m.nq]
            mujoco.mj_fwdPosition(m, d)
            L[k] = d.actuator_length
        out[sc.name] = (res.t, res.x[:, :m.nq], L)
    return out


def operating_range_checks(form, runs) -> list:
    m = form.model
    tol = _t("range_tolerance")
    normalised = {sc: (t, _normalised_lengths(m, L)) for sc, (t, _, L) in runs.items()}
    out = []
    for col, i in enumerate(_muscles(m)):
        a = _name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, i)
        r0, r1, lmin, lmax = (float(v) for v in m.actuator_gainprm[i][[0, 1, 4, 5]])
        w = r1 - r0
        worst, why, value = 0.0, "", None
        lo_all, hi_all = math.inf, -math.inf
        for sc, (t, lengths) in normalised.items():
            n = lengths[:, col]
            if not np.all(np.isfinite(n)):
                continue
            k_lo, k_hi = int(np.argmin(n)), int(np.argmax(n))
            lo_all, hi_all = min(lo_all, n[k_lo]), max(hi_all, n[k_hi])
            for k, excess, side in ((k_lo, (r0 - n[k_lo]) / w, "below"), (k_hi, (n[k_hi] - r1) / w, "above")):
                if excess > worst:
                    worst, value = excess, float(n[k])
                    extra = ("; below lmin " + f"{lmin:g}: no active force (slack)" if n[k] < lmin else
                             "; above lmax " + f"{lmax:g}: over-stretched" if n[k] > lmax else "")
                    why = (f"{side} its range {r0:.3g}-{r1:.3g}: {n[k]:.3f} at t = {t[k]:.3f} s in "
                           f"{sc}{extra}")
        ok = worst <= tol
        out.append(Check("operating_range", "normalised length within its range", a,
                         value if value is not None else (hi_all if math.isfinite(hi_all) else None),
                         f"{r0:.3g}-{r1:.3g} +- {tol:g} of it", "l_opt", ok,
                         why if not ok else (f"{lo_all:.3f}-{hi_all:.3f} (range {r0:.3g}-{r1:.3g})"
                                             if math.isfinite(lo_all) else "no finite lengths")))
    return out


def coupling_checks(form, runs) -> list:
    """Every active joint coupling (``mjEQ_JOINT``) held over the scenario runs: the
    coupled joint's largest distance from where the coupling puts it, with when."""
    m = form.model
    out = []
    # every coupling's violation at every output time, once per run
    violations = {sc: np.array([coupling_violation(m, qk) for qk in q]) for sc, (_, q, _) in runs.items()}
    for e, (j1, j2, _) in enumerate(_couplings(m)):
        hinge = int(m.jnt_type[j1]) == int(mujoco.mjtJoint.mjJNT_HINGE)
        thr = math.radians(_t("coupling_deg")) if hinge else 1e-3
        name = _name(m, mujoco.mjtObj.mjOBJ_JOINT, j1)
        driver = _name(m, mujoco.mjtObj.mjOBJ_JOINT, j2) if j2 >= 0 else "a constant"
        worst, why = 0.0, ""
        for sc, (t, _, _) in runs.items():
            v = violations[sc][:, e]
            k = int(np.argmax(v))
            if v[k] > worst:
                worst = float(v[k])
                why = f"at t = {t[k]:.3f} s in {sc}"
        value = math.degrees(worst) if hinge else 1e3 * worst
        unit = "deg" if hinge else "mm"
        out.append(Check("couplings", "coupled joint where its coupling puts it", name, value,
                         f"<= {_t('coupling_deg'):g}", unit, worst <= thr,
                         f"{value:.3g} {unit} off its coupling to {driver} {why}" if worst > 0 else
                         f"coupled to {driver}; exact in every run"))
    return out


def joint_limit_checks(form, runs) -> list:
    m = form.model
    out = []
    for j, qa, _ in _scalar_joints(m):
        if not m.jnt_limited[j]:
            continue
        hinge = int(m.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_HINGE)
        thr = math.radians(_t("joint_limit_deg")) if hinge else 1e-3
        lo, hi = m.jnt_range[j]
        worst, why = 0.0, ""
        for sc, (t, q, _) in runs.items():
            pen = np.maximum(lo - q[:, qa], q[:, qa] - hi)
            k = int(np.argmax(pen))
            if pen[k] > worst:
                worst = float(pen[k])
                side = "lower" if q[k, qa] < lo else "upper"
                why = (f"{math.degrees(worst) if hinge else worst * 1000:.3g} {'deg' if hinge else 'mm'} past "
                       f"its {side} limit at t = {t[k]:.3f} s in {sc}")
        value = math.degrees(worst) if hinge else worst * 1000
        shown = (math.degrees(lo), math.degrees(hi), "deg") if hinge else (lo, hi, "m")
        out.append(Check("joint_limits", "joint stays within its range", _name(m, mujoco.mjtObj.mjOBJ_JOINT, j),
                         value, f"<= {_t('joint_limit_deg'):g}", "deg" if hinge else "mm", worst <= thr,
                         why or "within {:.4g}-{:.4g} {}".format(*shown)))
    return out


def shipped_method(form) -> str | None:
    """The registry name of the integrator the file sets (``<option integrator=...>``)."""
    for n in mujoco_methods():
        if METHODS[n].mj_integrator == form.shipped_integrator:
            return n
    return None


def _sweep(form, sc, base, steps, budget_deg, convergence_tol_deg, rows, log):
    """References and the step sweep of one scenario: (reference check, outcomes by method)."""
    # The reference's error is estimated by RK4 at twice its step, a run the sweep makes
    # anyway (20 us). MuJoCo's RK4 converges at first order here (activation and limits:
    # halving 20 -> 10 -> 5 us on myoelbow's ramp moved it 0.00125 then 0.000625 deg, on
    # myofinger's 0.0029 then 0.0014), where |x(2h) - x(h)| is the error of x(h) itself;
    # it over-estimates a higher order's. Against a run at h/2 (until 2026-12-25) the same
    # difference is half the error at first order, at twice the cost of the run at 2h.
    coarse_step = 2 * REFERENCE_STEP
    ref_run = simulate(form, "mujoco_rk4", sc, REFERENCE_STEP)
    coarse = simulate(form, "mujoco_rk4", sc, coarse_step, time_limit=120.0)
    converged, diff = False, math.inf
    ref = _GridReference(ref_run.t, ref_run.x, form.angle_indices, REFERENCE_STEP, form.translation_indices)
    by_unit = {}
    if coarse.status == ref_run.status == "ok":
        # a translation's agreement in mm is judged as an angle's in deg (:data:`THRESHOLDS`)
        for unit, err in (("deg", ref.angles_deg_error(coarse.t, coarse.x)),
                          ("mm", ref.translations_mm_error(coarse.t, coarse.x))):
            if err.size:
                by_unit[unit] = float(np.max(np.abs(err)))
        diff = max(by_unit.values(), default=0.0)
        converged = diff <= convergence_tol_deg
    shown = " and ".join(f"{v:.3g} {u}" for u, v in by_unit.items()) or f"{diff:.3g}"
    msg = (f"RK4 at {REFERENCE_STEP:g} s vs {coarse_step:g} s: {shown} (tolerance {convergence_tol_deg} "
           f"{units_of(form)})")
    for unit in (by_unit or {"deg" if form.angle_indices else "mm": None}):
        v = by_unit.get(unit)
        rows.append(ResultRow(case_id=f"{form.name}/{sc.name}/reference", method="mujoco_rk4_reference",
                              metric=f"ref_agreement_{unit}", value=v if v is not None and math.isfinite(v) else None,
                              unit=unit, status="ok" if converged else "not_converged", message=msg, **base))
    # our own reference missing its tolerance says nothing of the model: inconclusive
    check = Check("timestep", "reference converged", sc.name, diff if math.isfinite(diff) else None,
                  f"<= {convergence_tol_deg:g}", units_of(form), converged, msg, inconclusive=not converged)
    log(f"  {sc.name}: reference {'converged' if converged else 'NOT converged'} ({shown})")
    shipped = shipped_method(form)
    outcomes = {}
    for method in mujoco_methods():
        hs = sorted(set(steps) | ({form.shipped_timestep} if method == shipped else set()))
        outcomes[method] = []
        for h in hs:
            res = (coarse if method == "mujoco_rk4" and math.isclose(h, coarse_step, rel_tol=1e-12)
                   else simulate(form, method, sc, h, time_limit=120.0))
            stable, rms, mx, rms_mm, mx_mm = res.status == "ok", None, None, None, None
            if stable and ref_run.status == "ok":
                err = ref.angles_deg_error(res.t, res.x)
                if err.size:
                    rms, mx = float(np.sqrt(np.mean(err ** 2))), float(np.max(np.abs(err)))
                err = ref.translations_mm_error(res.t, res.x)
                if err.size:
                    rms_mm, mx_mm = float(np.sqrt(np.mean(err ** 2))), float(np.max(np.abs(err)))
            cost = res.cpu_s / sc.duration if res.n_steps else None
            cid = f"{form.name}/{sc.name}/mujoco-user/{method}/h={h:g}"
            b = dict(base, params=dict(base["params"], step_s=h), case_id=cid, method=method,
                     status=res.status, message=res.message)
            rows.append(ResultRow(metric="stable", value=float(stable), unit="1", **b))
            if rms is not None:
                rows.append(ResultRow(metric="rms_error_deg", value=rms, unit="deg", **b))
                rows.append(ResultRow(metric="max_abs_error_deg", value=mx, unit="deg", **b))
            if rms_mm is not None:
                rows.append(ResultRow(metric="rms_translation_error_mm", value=rms_mm, unit="mm", **b))
                rows.append(ResultRow(metric="max_translation_error_mm", value=mx_mm, unit="mm", **b))
            if res.n_steps:
                rows.append(ResultRow(metric="cpu_s_per_step", value=res.cpu_s / res.n_steps, unit="s", **b))
                rows.append(ResultRow(metric="cpu_s_per_sim_s", value=cost, unit="s/s", **b))
            outcomes[method].append({"step_s": h, "stable": stable, "rms_deg": rms, "rms_mm": rms_mm,
                                     "cpu_s_per_sim_s": cost,
                                     "status": res.status, "message": res.message})
    return check, outcomes, converged


def units_of(form) -> str:
    """The units a budget or a tolerance of ``form``'s coordinates is in: deg on hinges, mm
    on slides (the same number), each named where the model has it."""
    kinds = [u for u, idx in (("deg", form.angle_indices), ("mm", form.translation_indices)) if idx]
    return " or ".join(kinds) if kinds else "deg"


def _within(o, budget) -> bool:
    """An outcome's rotations within ``budget`` deg RMS and its translations within ``budget``
    mm RMS (at least one of them measured)."""
    measured = [v for v in (o.get("rms_deg"), o.get("rms_mm")) if v is not None]
    return bool(measured) and all(v <= budget for v in measured)


def _shown_rms(o) -> str:
    return ", ".join(f"{o[k]:.3g} {u} RMS" for k, u in (("rms_deg", "deg"), ("rms_mm", "mm"))
                     if o.get(k) is not None)


def summarise(method, outcomes, budget_deg, sweep_max) -> dict:
    """Max stable step (``at_edge``: the largest swept step, so really >=), the recommended
    timestep (largest stable step within budget with every smaller one stable and within),
    the RMS and CPU per simulated second there."""
    prefix = []
    for o in outcomes:
        if not o["stable"]:
            break
        prefix.append(o)
    max_stable = prefix[-1]["step_s"] if prefix else None
    safe = None
    for o in prefix:
        if _within(o, budget_deg):
            safe = o
        else:
            break
    return {"method": method, "max_stable_step_s": max_stable,
            "max_stable_at_edge": max_stable is not None and max_stable >= sweep_max,
            "recommended_timestep_s": safe["step_s"] if safe else None,
            "recommended_at_edge": safe is not None and safe["step_s"] >= sweep_max,
            "rms_at_recommended_deg": safe["rms_deg"] if safe else None,
            "rms_at_recommended_mm": safe.get("rms_mm") if safe else None,
            "cpu_s_per_sim_s_at_recommended": safe["cpu_s_per_sim_s"] if safe else None}


def validate_mjcf(path: str, *, budget_deg: float = 1.0, convergence_tol_deg: float = 0.01,
                  steps=STEPS, scenario_file: str | None = None, full: bool = False,
                  groups=GROUPS, log=print, weld: bool = True) -> dict:
    """Run the release battery; returns {"model", "checks", "passed", "headline", "summary",
    "sweeps", "rows", ...}. Bad input (the file, ``scenario_file``, budget) raises
    :class:`MJCFError` or ValueError naming it, before any simulation. ``weld``: a floating
    base welded as ``mskbench import`` welds it (:func:`load_user_mjcf`), said in the
    headline."""
    if not (isinstance(budget_deg, (int, float)) and math.isfinite(budget_deg) and budget_deg > 0):
        raise ValueError(f"--budget must be a finite number of degrees > 0, got {budget_deg!r}")
    unknown = [g for g in groups if g not in GROUPS]
    if unknown:
        raise ValueError(f"checks {unknown} are not known; choose from {', '.join(GROUPS)}")
    form = load_user_mjcf(path, weld=weld)
    for note in form.preparation:
        log(f"  preparation: {note}")
    scenarios = default_scenarios(form)
    if scenario_file:
        scenarios.append(load_scenario_file(scenario_file, form))
    clock = GroupClock()
    checks: list[Check] = []
    rows: list[ResultRow] = []
    base = dict(problem=form.name, form="mujoco", params={"file": path})
    log(f"validate {path}: {form.model.nq} coordinates, {form.model.nu} actuators, shipped "
        f"{form.shipped_integrator.removeprefix('mjINT_').lower()} at {form.shipped_timestep:g} s")
    if "span" in groups or "moment_arms" in groups:
        got = guarded(checks, clock, "span", lambda: path_checks(form, sample_configurations(form)))
        if got is not None:
            checks += [c for g, cs in zip(("span", "moment_arms"), got) if g in groups for c in cs]
    if "continuity" in groups:
        checks += guarded(checks, clock, "continuity", continuity_checks, form) or []
    if "length_range" in groups:
        checks += guarded(checks, clock, "length_range", length_range_checks, form) or []
    if "operating_range" in groups or "joint_limits" in groups or "couplings" in groups:
        runs = guarded(checks, clock, "operating_range", range_runs, form, scenarios)
        if runs is not None and "operating_range" in groups:
            checks += guarded(checks, clock, "operating_range", operating_range_checks, form, runs) or []
        if runs is not None and "joint_limits" in groups:
            checks += guarded(checks, clock, "joint_limits", joint_limit_checks, form, runs) or []
        if runs is not None and "couplings" in groups and _couplings(form.model):
            checks += guarded(checks, clock, "couplings", coupling_checks, form, runs) or []
    for g in GROUPS[:-1]:
        cs = [c for c in checks if c.group == g]
        if cs:
            log(f"  {g}: {sum(c.passed for c in cs)}/{len(cs)} pass")
    summary, sweeps = [], {}
    blockers = [c for c in checks if not c.passed and c.group in PREREQUISITES]
    if "timestep" in groups and blockers and not full:
        checks.append(skipped("timestep", "step sweep of every MuJoCo integrator", blockers))
        log(f"  timestep: skipped ({len(blockers)} path checks failed; --full runs it)")
    elif "timestep" in groups:
        shipped = shipped_method(form)
        for sc in scenarios:
            b = dict(base, params=dict(base["params"], scenario=sc.name))
            got = guarded(checks, clock, "timestep", _sweep, form, sc, b, steps, budget_deg,
                          convergence_tol_deg, rows, log)
            if got is not None:
                ref_check, outcomes, converged = got
                checks.append(ref_check)
                sweeps[sc.name] = outcomes
                for method, outs in outcomes.items():
                    s = summarise(method, outs, budget_deg, max(steps)) | {"scenario": sc.name}
                    summary.append(s)
                    bb = dict(b, case_id=f"{form.name}/{sc.name}/mujoco-user/{method}/summary", method=method)
                    rows.append(ResultRow(metric="max_stable_step_s", value=s["max_stable_step_s"], unit="s",
                                          status="ok" if s["max_stable_step_s"] else "unstable",
                                          message=(">= (the largest swept step)" if s["max_stable_at_edge"] else
                                                   "" if s["max_stable_step_s"] else "no swept step was stable"),
                                          **bb))
                    rows.append(ResultRow(metric="recommended_timestep_s", value=s["recommended_timestep_s"],
                                          unit="s", status="ok" if s["recommended_timestep_s"] else "not_converged",
                                          message=f"largest stable step within {budget_deg} {units_of(form)} RMS", **bb))
                    log(f"    {method}: max stable step {_edge(s['max_stable_step_s'], s['max_stable_at_edge'])} s, "
                        f"recommended {_edge(s['recommended_timestep_s'], s['recommended_at_edge'])} s")
                checks.append(_shipped_check(form, sc.name, outcomes.get(shipped), budget_deg, converged))
    passed = not any(c.failed for c in checks)
    head = headline(f"mskbench validate: {os.path.basename(path)}, {form.model.nq} coordinates, "
                    f"{form.model.nu} actuators, shipped {form.shipped_integrator.removeprefix('mjINT_').lower()} "
                    f"at {form.shipped_timestep:g} s, budget {budget_deg:g} {units_of(form)} RMS"
                    + "".join(f"; {n.split(' (')[0].split(', as ')[0]}" for n in form.preparation
                              if n.startswith("floating base")),
                    checks, GROUPS, clock.wall_s)
    rows += check_rows(form.name, "mujoco", checks)
    return {"model": form.name, "path": path, "rows": rows, "summary": summary, "sweeps": sweeps,
            "checks": checks, "passed": passed, "headline": head, "wall_s": dict(clock.wall_s),
            "budget_deg": budget_deg, "units": units_of(form), "preparation": list(form.preparation), "nq": form.model.nq, "nu": form.model.nu,
            "thresholds": dict(THRESHOLDS, budget_deg=(budget_deg,) + THRESHOLDS["budget_deg"][1:]),
            "shipped": {"method": shipped_method(form), "timestep_s": form.shipped_timestep},
            "groups": GROUPS, "reference_step_s": REFERENCE_STEP,
            "scenarios": [(sc.name, sc.description) for sc in scenarios]}


def _shipped_check(form, scenario, outs, budget_deg, converged) -> Check:
    h = form.shipped_timestep
    what = "shipped integrator and timestep within budget"
    label = f"{form.shipped_integrator.removeprefix('mjINT_').lower()} at {h:g} s"
    o = next((o for o in outs or [] if abs(o["step_s"] - h) <= 1e-12 * h), None)
    if o is None:
        return Check("timestep", what, scenario, None, f"<= {budget_deg:g}", "deg", False,
                     f"not computed: the shipped integrator {form.shipped_integrator} is not one the "
                     f"validator runs ({', '.join(mujoco_methods())})")
    if not o["stable"]:
        return Check("timestep", what, scenario, None, f"<= {budget_deg:g}", "deg", False,
                     f"{label} is not stable: {o['status']} ({o['message'][:200]})")
    unit = "deg" if o["rms_deg"] is not None else "mm"
    value = o["rms_deg"] if o["rms_deg"] is not None else o.get("rms_mm")
    if value is None or not converged:
        return Check("timestep", what, scenario, value, f"<= {budget_deg:g}", unit, False,
                     "not judged: the reference did not converge", inconclusive=True)
    ok = _within(o, budget_deg)
    return Check("timestep", what, scenario, value, f"<= {budget_deg:g}", unit, ok,
                 f"{label}: {_shown_rms(o)}, {o['cpu_s_per_sim_s']:.3g} CPU s per simulated s"
                 + ("" if ok else "; a smaller timestep or another integrator is needed (see the "
                                  "recommendations)"))


# -- a user's scenario --------------------------------------------------------------------------
def load_scenario_file(path: str, form) -> Scenario:
    """A scenario from ``path``: CSV (header ``time`` and one column per actuator, by name;
    piecewise-linear excitations between rows) or an MJCF file with a ``<keyframe>`` sequence
    (each ``<key time=... ctrl=...>``; the first key's ``qpos``, if given, is the start).
    Raises ValueError naming the file and what is wrong."""
    if not os.path.exists(path):
        raise ValueError(f"--scenario {path!r}: file does not exist")
    if not os.path.isfile(path):
        raise ValueError(f"--scenario {path!r}: not a regular file (a directory, FIFO or device); give a CSV "
                         f"or an MJCF file")
    m = form.model
    names = [_name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(m.nu)]
    qpos0 = np.array(form.start_qpos, float)
    stem = os.path.splitext(os.path.basename(path))[0]
    if path.lower().endswith(".xml"):
        times, values, qpos0 = _keyframes(path, m.nu, m.nq, qpos0)
    else:
        times, values = _csv_scenario(path, names)
    x0 = tuple(float(v) for v in np.concatenate([qpos0, np.zeros(m.nv), form.start_act]))
    if not all(math.isfinite(t) for t in times) or times[-1] <= 0:
        raise ValueError(f"--scenario {path!r}: the times must be finite and the last > 0 s (the scenario's end)")
    if times[-1] > MAX_SCENARIO_S:
        raise ValueError(f"--scenario {path!r}: it lasts {times[-1]:g} s; the validator simulates at most "
                         f"{MAX_SCENARIO_S:g} s (its reference steps at {REFERENCE_STEP:g} s): give a shorter one")
    try:
        sched = ExcitationSchedule(tuple(times), tuple(tuple(v) for v in values))
    except ValueError as exc:
        raise ValueError(f"--scenario {path!r}: {exc}") from None
    return Scenario(f"file:{stem}", f"excitations from {os.path.basename(path)} ({len(times)} breakpoints, "
                    f"{times[-1]:g} s)", float(times[-1]), x0, sched)


def _csv_scenario(path, names):
    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:  # -sig: a byte-order mark is not a column
            rows = [r for r in csv.reader(fh) if r and not r[0].lstrip().startswith("#")]
    except UnicodeDecodeError:
        raise ValueError(f"--scenario {path!r}: not a text file (it does not decode as UTF-8); give a CSV "
                         f"with a header (time, actuator names) or an MJCF file with a <keyframe>") from None
    except csv.Error as exc:
        raise ValueError(f"--scenario {path!r}: not a CSV file ({exc})") from None
    if len(rows) < 2:
        raise ValueError(f"--scenario {path!r}: expected a header (time, actuator names) and at least one row")
    header = [h.strip() for h in rows[0]]
    twice = sorted({h for h in header if header.count(h) > 1})
    if twice:
        raise ValueError(f"--scenario {path!r}: columns {twice} appear more than once; name each actuator once")
    if header[0] != "time":
        raise ValueError(f"--scenario {path!r}: the first column must be 'time', got {header[0]!r}")
    unknown = [h for h in header[1:] if h not in names]
    missing = [n for n in names if n not in header[1:]]
    if unknown or missing:
        raise ValueError(f"--scenario {path!r}: columns must name every actuator of the model once; "
                         + (f"unknown {unknown}; " if unknown else "") + (f"missing {missing[:10]}"
                         f"{' ...' if len(missing) > 10 else ''}" if missing else ""))
    col = [header.index(n) for n in names]
    times, values = [], []
    for k, r in enumerate(rows[1:], start=2):
        try:
            vals = [float(v) for v in r]
        except ValueError:
            raise ValueError(f"--scenario {path!r}, line {k}: not numbers: {r}") from None
        if len(vals) != len(header):
            raise ValueError(f"--scenario {path!r}, line {k}: {len(vals)} values, the header has {len(header)}")
        times.append(vals[0])
        values.append([vals[c] for c in col])
    return times, values


def _keyframes(path, nu, nq, qpos0):
    try:
        keys = list(ET.parse(path).getroot().iter("key"))
    except ET.ParseError as exc:
        raise ValueError(f"--scenario {path!r}: not valid XML: {exc}") from None
    if not keys:
        raise ValueError(f"--scenario {path!r}: no <keyframe><key .../></keyframe> elements")
    times, values = [], []
    for k, key in enumerate(keys):
        try:
            t = float(key.get("time", "0"))
            ctrl = [float(v) for v in key.get("ctrl", "").split()]
        except ValueError:
            raise ValueError(f"--scenario {path!r}: key {k} has a non-numeric time or ctrl") from None
        if len(ctrl) != nu:
            raise ValueError(f"--scenario {path!r}: key {k} has {len(ctrl)} ctrl values; the model has "
                             f"{nu} actuators")
        times.append(t)
        values.append(ctrl)
    q = keys[0].get("qpos")
    if q is not None:
        q = [float(v) for v in q.split()]
        if len(q) != nq:
            raise ValueError(f"--scenario {path!r}: key 0 has {len(q)} qpos values; the model has {nq}")
        qpos0 = np.array(q)
    return times, values, qpos0


def as_json(result: dict) -> dict:
    return {k: v for k, v in result.items() if k != "rows"} | {"checks": checks_json(result["checks"])}
