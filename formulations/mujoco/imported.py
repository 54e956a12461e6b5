"""The MuJoCo form of an imported MJCF problem (:mod:`formulations.mjcf_import.importer`).

- ``native``: the user's own model as imported (free base welded, contact disabled), with
  MuJoCo's muscles, joint limits and (soft) coupling constraints: its distance to our
  forms' reference is the model-form error of MuJoCo's muscle model plus that of the
  surrogate paths and of soft couplings;
- ``matched``: the same model with the problem's muscles (MuJoCo's own muscle model by
  default, or De Groote's) on MuJoCo's exact tendons (with
  their wrapping): each muscle a general actuator on its tendon whose force is its bias
  (our tendon force, through ``mjcb_act_bias``) and whose state is the activation
  (``mjcb_act_dyn``), plus, for a compliant tendon, a force-free actuator carrying the
  fiber length; MuJoCo's joint limits are replaced by the problem's limit torques
  (``mjcb_passive``); joint damping and the couplings stay MuJoCo's. It differs from our
  forms by the surrogate paths and the soft couplings only.

State layout (the problem's): [q_r, qd_r, muscle states], q_r the independent
coordinates; :meth:`MJCFMuJoCoForm.set_state` fills every joint of the tree through the
couplings. On the compiled backend the callbacks are C (``mujoco_tendon_callbacks.c``).
"""

from __future__ import annotations

import ctypes
import functools
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import mujoco
import numpy as np

from ..kernels import compiler
from ..kernels.library import C_SOURCES, NO_KERNELS, MskKernel, compile_functions
from ..mjcf_import.spec import compile_spec, mujoco_warnings_kept, prepare_model
from ..mjcf_import.limits import limit_torques
from ..skeletons.coupled import coupling_violations, couplings_from_mujoco
from .base import VARIANTS, MuJoCoModelForm
from ..kernels.numeric import NumericFunction


#: MuJoCo's warnings of a diverged run (it resets the state when one is raised).
DIVERGED_WARNINGS = (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQPOS,
                     mujoco.mjtWarning.mjWARN_BADQVEL)


def coupling_give(form, scenario, step: float) -> dict:
    """How far MuJoCo's soft joint couplings let the coupled joints of ``form`` (a MuJoCo
    form) give way over ``scenario``, run with MuJoCo's RK4 at ``step`` in this process:
    {'rotation' / 'translation': (largest |q_d - coupling(q_i)| in rad or m, the joint, the
    time)}; {} for a model without couplings. Our forms hold the couplings exactly, so this
    is part of the native variant's model-form error. A run that diverges (non-finite
    positions, or MuJoCo's bad-state warnings, after which MuJoCo resets the state) gives
    ``{'diverged': t}`` alone: its coupled joints grew without bound before MuJoCo noticed,
    so nothing measured in it is the couplings' give."""
    m, d = form.model, form.data
    couplings = couplings_from_mujoco(m, refuse_others=False)
    if not couplings:
        return {}
    form.install("vm")
    saved = (m.opt.integrator, m.opt.timestep)
    m.opt.integrator, m.opt.timestep = mujoco.mjtIntegrator.mjINT_RK4, step
    warned = lambda: sum(d.warning[int(w)].number for w in DIVERGED_WARNINGS)  # noqa: E731
    try:
        mujoco.mj_resetData(m, d)
        form.set_state(form.start_state(scenario.initial_state))
        worst = {}
        for k in range(int(round(scenario.duration / step))):
            form.set_excitation(scenario.excitation(k * step))
            mujoco.mj_step(m, d)
            if warned() or not np.all(np.isfinite(d.qpos)):
                return {"diverged": (k + 1) * step}
            for joint, kind, v in coupling_violations(m, d.qpos, couplings):
                if v > worst.get(kind, (-1.0,))[0]:
                    worst[kind] = (v, joint, (k + 1) * step)
    finally:
        m.opt.integrator, m.opt.timestep = saved
        form.uninstall()
    return worst


def first_stable_give(form, scenario, steps) -> tuple[dict, float, list]:
    """:func:`coupling_give` at the first of ``steps`` (s, largest first) whose run does not
    diverge: (give, that step, [(step, t) of each run that diverged before it]); where every
    one diverges, the last one's ``{'diverged': t}``. MuJoCo's warnings of the runs that
    diverge are kept back: the divergence is in the result."""
    diverged = []
    with mujoco_warnings_kept():
        for step in steps:
            give = coupling_give(form, scenario, step)
            if "diverged" not in give:
                break
            diverged.append((step, give["diverged"]))
    return give, step, diverged


def describe_give(give: dict) -> str:
    """:func:`coupling_give` in words: deg for rotations, mm for translations."""
    if "diverged" in give:
        return f"not measured: the native run diverged at t = {give['diverged']:.3f} s"
    parts = [f"{np.degrees(v) if kind == 'rotation' else 1e3 * v:.3g} {'deg' if kind == 'rotation' else 'mm'} "
             f"({joint} at t = {t:.3f} s)" for kind, (v, joint, t) in sorted(give.items())]
    return ("MuJoCo's soft joint couplings give way by up to " + " and ".join(parts)
            + "; the forms hold them exactly") if parts else ""


class MskTendonCallbackContext(ctypes.Structure):
    """``msk_tcb_context`` of mujoco_tendon_callbacks.c."""

    _fields_ = [("forces", MskKernel), ("limits", MskKernel), ("n_muscles", ctypes.c_int),
                ("n_states", ctypes.c_int), ("n_dof", ctypes.c_int)] + [
        (n, ctypes.c_void_p) for n in ("tendon", "state_act", "excite", "force_of", "state_of",
                                       "qidx", "vidx", "in_", "f", "xdot", "tau", "qv", "last")] + [
        ("valid", ctypes.c_int)]


#: Where this package's C sources are.
HERE = Path(__file__).resolve().parent


@functools.lru_cache(maxsize=None)
def tendon_callbacks_library():
    """The compiled tendon callbacks (mujoco_tendon_callbacks.c, built once), as a ctypes library."""
    sources = {"mujoco_tendon_callbacks.c": (HERE / "mujoco_tendon_callbacks.c").read_text(),
               "msk_kernel.h": (C_SOURCES / "msk_kernel.h").read_text()}
    built = compiler.build_library("msk-mujoco-tendon-callbacks", sources,
                                   **compiler.mujoco_build_args(C_SOURCES))
    return compiler.load_library(built, {"msk_tcb_install": (None, [ctypes.c_void_p]),
                                         "msk_tcb_uninstall": (None, [])})


@dataclass(eq=False)
class MJCFMuJoCoForm(MuJoCoModelForm):
    """An imported problem as a MuJoCo model (see module docstring)."""

    name: str
    variant: str
    problem: object
    model: mujoco.MjModel
    data: mujoco.MjData
    excitation_actuators: tuple
    act_slots: tuple
    forces: ca.Function | None = None     # matched: the muscles on MuJoCo's tendons
    limits: ca.Function | None = None     # matched: the joint-limit torques
    state_actuators: tuple = ()
    _phi: object = field(default=None, repr=False)
    _installed: str = ""
    _failures: int = 0
    _numeric: tuple = field(default=None, repr=False)
    _stamp: bytes = field(default=None, repr=False)
    _values: tuple = field(default=None, repr=False)
    _kernels: object = field(default=None, repr=False)
    _ctx: object = field(default=None, repr=False)

    @property
    def n_states(self) -> int:
        return self.problem.n_states

    @property
    def n_controls(self) -> int:
        return self.problem.n_muscles

    @property
    def angle_indices(self) -> tuple:
        return tuple(range(self.problem.n_dof))

    @property
    def qpos_index(self) -> tuple:
        return self.problem.qpos_index

    @property
    def qvel_index(self) -> tuple:
        return self.problem.qvel_index

    # -- state ---------------------------------------------------------------------------
    def state(self, template=None) -> np.ndarray:
        d, n = self.data, self.problem.n_dof
        x = np.array(template, float) if template is not None else np.zeros(self.n_states)
        x[:n] = d.qpos[list(self.qpos_index)]
        x[n:2 * n] = d.qvel[list(self.qvel_index)]
        x[list(self.act_slots)] = d.act
        return x

    def set_state(self, x) -> None:
        x = np.asarray(x, float)
        n = self.problem.n_dof
        phi, J = self._phi(x[:n])
        tree_q, tree_v = self._tree_index
        self.data.qpos[:] = self.model.qpos0
        self.data.qpos[tree_q] = np.asarray(phi).ravel()
        self.data.qvel[:] = 0
        self.data.qvel[tree_v] = np.asarray(J) @ x[n:2 * n]
        self.data.act[:] = x[list(self.act_slots)]

    def start_state(self, x0) -> np.ndarray:
        """x0 with, for ``matched``, each compliant muscle's fiber put in its fiber-tendon
        equilibrium on MuJoCo's exact tendon length at x0's posture.

        x0 (a scenario's start) is in equilibrium on the surrogate paths. A surrogate a few
        mm off MuJoCo's length is a tendon strain of several times the slack length on
        MyoSuite's short tendons (myohand's RI2: 6.1 mm on a 1.6 mm tendon), whose force
        overflows in the first step. The posture, velocities and activations are x0's.
        """
        x = np.array(x0, float)
        if self.variant != "matched":
            return x
        self.set_state(x)
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)
        mujoco.mj_tendon(self.model, self.data)
        lengths = self.data.ten_length[list(self.problem.tendon_ids)]
        for act, sl, L in zip(self.problem.actuators, self.problem.muscle_state_slices(), lengths):
            states = x[sl]
            if len(states) > 1:
                x[sl] = act.muscle.equilibrium_states(float(np.clip(states[0], 0.0, 1.0)), float(L))
        return x

    # -- callbacks -----------------------------------------------------------------------
    def _inputs(self, d):
        m = self.model
        ms = np.array([d.act[m.actuator_actadr[a]] for a in self.state_actuators])
        u = d.ctrl[list(self.excitation_actuators)]
        t = list(self.problem.tendon_ids)
        return ms, u, d.ten_length[t].copy(), d.ten_velocity[t].copy()

    def _evaluate(self, d):
        args = self._inputs(d)
        stamp = b"".join(a.tobytes() for a in args)
        if stamp != self._stamp:
            F, xdot, bad = self._numeric[0](*args)
            self._values, self._stamp = (F, xdot), stamp
            if bad[0] != 0:
                self._failures += 1
        return self._values

    def _act_dyn(self, m, d, i):
        k = self._state_of[i]
        return float(self._evaluate(d)[1][k]) if k >= 0 else 0.0

    def _act_bias(self, m, d, i):
        k = self._force_of[i]
        return float(-self._evaluate(d)[0][k]) if k >= 0 else 0.0

    def _passive(self, m, d):
        tau = self._numeric[1](d.qpos[list(self.qpos_index)], d.qvel[list(self.qvel_index)])
        d.qfrc_passive[list(self.qvel_index)] += tau

    def kernels(self):
        if self.variant != "matched":
            return NO_KERNELS
        if self._kernels is None:
            self._kernels = compile_functions(f"{self.name}_mujoco_matched",
                                              {"forces": self.forces, "limits": self.limits})
        return self._kernels

    def _context(self):
        if self._ctx is None:
            kl = self.kernels()
            p = self.problem
            ns, nm, n = len(self.state_actuators), p.n_muscles, p.n_dof
            keep = {k: np.ascontiguousarray(v, dtype=np.intc) for k, v in (
                ("tendon", p.tendon_ids), ("state_act", self.state_actuators),
                ("excite", self.excitation_actuators), ("force_of", self._force_of),
                ("state_of", self._state_of), ("qidx", self.qpos_index), ("vidx", self.qvel_index))}
            bufs = {k: np.zeros(max(v, 1)) for k, v in (("in_", ns + 3 * nm), ("f", nm), ("xdot", ns),
                                                         ("tau", n), ("qv", 2 * n), ("last", ns + 3 * nm))}
            ctx = MskTendonCallbackContext(kl["forces"].struct, kl["limits"].struct, nm, ns, n,
                                           *[keep[k].ctypes.data for k in ("tendon", "state_act", "excite",
                                                                            "force_of", "state_of", "qidx", "vidx")],
                                           *[bufs[k].ctypes.data for k in ("in_", "f", "xdot", "tau", "qv", "last")], 0)
            self._ctx = (ctx, keep, bufs, kl)
        return self._ctx[0]

    def inner_failures(self) -> int:
        if self._installed == "compiled" and self.variant == "matched":
            return ctypes.c_int.in_dll(tendon_callbacks_library(), "msk_tcb_failures").value
        return self._failures

    def inner_failures_address(self) -> int:
        if self._installed != "compiled" or self.variant != "matched":
            return 0
        return ctypes.addressof(ctypes.c_int.in_dll(tendon_callbacks_library(), "msk_tcb_failures"))

    def install(self, backend: str = "vm") -> None:
        """Install this form's callbacks (none for ``native``), global to MuJoCo."""
        self.uninstall()
        if self.variant == "matched":
            if backend == "compiled":
                tendon_callbacks_library().msk_tcb_install(ctypes.addressof(self._context()))
            else:
                if self._numeric is None:
                    self._numeric = (NumericFunction(self.forces), NumericFunction(self.limits))
                self._stamp = None
                mujoco.set_mjcb_act_dyn(self._act_dyn)
                mujoco.set_mjcb_act_bias(self._act_bias)
                mujoco.set_mjcb_passive(self._passive)
        self._installed = backend
        self._hold_callbacks()


def build_mjcf_mujoco(problem, variant: str = "matched") -> MJCFMuJoCoForm:
    """The MuJoCo form of an :class:`~formulations.mjcf_import.importer.ImportedProblem`."""
    if variant not in VARIANTS:
        raise ValueError(f"unknown MuJoCo variant {variant!r}; valid variants: {', '.join(VARIANTS)}")
    MJCFMuJoCoForm.uninstall()  # callbacks are global and run during compilation
    spec, model, _ = prepare_model(problem.source, problem.options)
    slices = problem.muscle_state_slices()
    if variant == "native":
        excite = tuple(problem.actuator_ids)
        # MuJoCo's act of each muscle actuator is the activation (the muscle's first state)
        act_slots = tuple(slices[i].start for i in range(problem.n_muscles))
        if not np.all(np.diff([model.actuator_actadr[a] for a in excite]) > 0) or model.na != len(excite):
            raise ValueError(f"{problem.name}: the native variant needs every actuator with a state "
                             f"to be one of the muscles (na = {model.na}, muscles {len(excite)})")
        form = MJCFMuJoCoForm(problem.name, variant, problem, model, mujoco.MjData(model), excite, act_slots)
    else:
        names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in problem.actuator_ids]
        other = [a.name for a in spec.actuators if a.name not in names and a.dyntype != mujoco.mjtDyn.mjDYN_NONE]
        if other:
            raise ValueError(f"{problem.name}: actuators {other} carry states but are not muscles; the "
                             f"matched variant replaces the muscles only")
        on = lambda v: mujoco.mjtLimited.mjLIMITED_TRUE if v else mujoco.mjtLimited.mjLIMITED_FALSE  # noqa: E731
        limits_of = {n: (on(model.actuator_actlimited[a]), list(model.actuator_actrange[a]),
                         on(model.actuator_ctrllimited[a]), list(model.actuator_ctrlrange[a]))
                     for n, a in zip(names, problem.actuator_ids)}
        for a in [a for a in spec.actuators if a.name in names]:
            spec.delete(a)
        spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_LIMIT)
        state_names = []
        for i, (act, tendon) in enumerate(zip(problem.actuators, problem.tendon_ids)):
            tname = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_TENDON, tendon)
            for j, st in enumerate(act.muscle.state_names):
                a = spec.add_actuator(name=f"{act.muscle.name}.{st}", trntype=mujoco.mjtTrn.mjTRN_TENDON,
                                      target=tname)
                a.dyntype = mujoco.mjtDyn.mjDYN_USER
                a.gaintype = mujoco.mjtGain.mjGAIN_FIXED
                a.gainprm[0] = 0.0
                a.biastype = mujoco.mjtBias.mjBIAS_USER if j == 0 else mujoco.mjtBias.mjBIAS_NONE
                a.actdim = 1
                a.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
                a.ctrlrange = [0.0, 1.0]
                if j == 0:  # control and activation clamped as MuJoCo clamps the muscle's
                    a.actlimited, a.actrange, a.ctrllimited, a.ctrlrange = limits_of[names[i]]
                state_names.append(a.name)
        model = compile_spec(spec)
        ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in state_names]
        first = [sl.start for sl in slices]
        force_of = np.full(model.nu, -1)
        state_of = np.full(model.nu, -1)
        k = 0
        excite = []
        for i, act in enumerate(problem.actuators):
            for j in range(len(act.muscle.state_names)):
                state_of[ids[k]] = k
                if j == 0:
                    force_of[ids[k]] = i
                    excite.append(ids[k])
                k += 1
        act_slots = tuple(int(first[0]) + s for s in range(k))
        # the problem's own muscle functions on MuJoCo's tendon lengths and velocities
        ms = ca.SX.sym("ms", k)
        u = ca.SX.sym("u", problem.n_muscles)
        L, V = ca.SX.sym("L", problem.n_muscles), ca.SX.sym("V", problem.n_muscles)
        Fs, xdots, bads = [], [], []
        s = 0
        for i, act in enumerate(problem.actuators):
            m = act.muscle
            st = [ms[s + j] for j in range(len(m.state_names))]
            s += len(m.state_names)
            Fs.append(m.force(st, L[i], V[i]))
            d, bad = m.state_derivative_checked(st, u[i], L[i], V[i])
            xdots += list(d)
            bads.append(bad)
        forces = ca.Function(f"{problem.name}_mujoco_tendon_forces", [ms, u, L, V],
                             [ca.vertcat(*Fs), ca.vertcat(*xdots), sum(bads)],
                             ["muscle_states", "u", "L", "V"], ["F", "muscle_state_derivatives", "n_unconverged"])
        qq, qv = ca.SX.sym("q", problem.n_dof), ca.SX.sym("qd", problem.n_dof)
        lim = limit_torques(problem.coupled, problem.options.limit_time_constant)(qq, qv)
        limits = ca.Function(f"{problem.name}_mujoco_limits", [qq, qv], [ca.vertcat(*lim)])
        form = MJCFMuJoCoForm(problem.name, variant, problem, model, mujoco.MjData(model),
                              tuple(int(e) for e in excite), act_slots, forces, limits,
                              tuple(int(i) for i in ids))
        form._force_of, form._state_of = tuple(int(v) for v in force_of), tuple(int(v) for v in state_of)
    q = ca.SX.sym("q", problem.n_dof)
    phi = problem.coupled.full_positions(q)
    form._phi = ca.Function("phi", [q], [phi, ca.jacobian(phi, q)])
    names = problem.coupled.tree.joint_names
    jid = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, nm) for nm in names]
    form._tree_index = ([int(model.jnt_qposadr[j]) for j in jid], [int(model.jnt_dofadr[j]) for j in jid])
    return form
