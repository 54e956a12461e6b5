"""The MuJoCo-actuated form of a problem.

Variant ``matched``: MuJoCo integrates the skeleton built by
:func:`formulations.mujoco.mjcf.skeleton_mjcf` while the problem's own muscle model supplies
forces and muscle states, so that at a small step MuJoCo reproduces the certified
reference and any remaining error is MuJoCo's integrator's:

- every muscle state (activation, fiber length, calcium ...) is one MuJoCo actuator state
  (``dyntype="user"``, zero gain: it carries a state and applies no force); its
  derivative comes from the explicit form through ``mjcb_act_dyn``. Muscle i's
  excitation is the ``ctrl`` of its first state's actuator;
- the generalised forces of the muscles and of the problem's passive elements are added
  to ``qfrc_passive`` through ``mjcb_passive``, from the same CasADi expressions as the
  other forms.

Variant ``native``: MuJoCo's own ``<muscle>`` actuators (rigid tendon, no pennation,
piecewise-quadratic curves, first-order activation) on tendons, parameters mapped from
the problem's muscles (see :func:`muscle_mapping`); this is how users build MuJoCo
models, and its distance to the reference is the model-form error of a rigid-tendon
MuJoCo muscle. Paths become tendons: a spatial tendon through sites where the path is a
straight line between attachment points (exact), a fixed tendon where the length is
linear in q (exact), otherwise a fixed tendon fitted by least squares over the
problem's coordinate box (its RMS length and moment-arm errors are in
``MuJoCoForm.path_fit``). The problem's passive joint torques still come from the
problem through ``mjcb_passive`` (MuJoCo has no element for them).

With ground contact (:class:`~formulations.model.contact.GroundContact`), ``matched``
carries the contact states as actuator states too and applies the explicit form's solved
contact forces (the MJCF has no geoms: MuJoCo finds no contacts of its own); ``native``
uses MuJoCo's own contact on the same points (:func:`_contact_geoms`; an approximation
stated in the form's ``model_notes``).

The state vector is [qpos, qvel, act]: for ``matched`` that is the problem's own layout;
for ``native`` the acts are the MuJoCo activations and the problem's other muscle states
(fiber lengths) are reported at their initial values.

Both variants evaluate one CasADi function, ``forces``, in MuJoCo's callbacks:
``matched`` (x, u) -> (generalised forces of muscles and passive elements, muscle-state
derivatives, n_unconverged), taken from the explicit form the MuJoCo form mirrors (passed
in, so a user's problem gets its own dynamics); ``native`` (q, qd) -> passive joint
torques. On the ``vm`` backend the callbacks are Python functions evaluating it in
CasADi's VM; on the ``compiled`` backend they are C (``mujoco_callbacks.c``) calling the
function's generated code (:mod:`formulations.kernels.library`), so no Python runs inside
``mj_step``. MuJoCo callbacks are global to the process: :meth:`MuJoCoForm.install` sets
them for one model at a time (the simulation driver calls it before a run). Facts this
form lives with (measured here, ``../shared/README.md``): every MuJoCo integrator advances
actuator states by explicit Euler, the implicit integrators add no implicit damping for
these user forces, and on divergence MuJoCo raises ``mjWARN_BADQACC`` and resets the
state, so instability is read from ``data.warning``.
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
from ..forms.builders import build_explicit, solved_contact
from ..kernels.library import C_SOURCES, MskKernel, compile_functions
from .mjcf import _f, skeleton_mjcf, tree_mjcf, unphysical_inertia
from ..skeletons.tree import RigidBodyTree
from .base import VARIANTS, MuJoCoModelForm
from ..muscles.degroote2016 import DeGrooteMuscle
from ..muscles.gait2dc_muscle import LINEAR, Gait2dcMuscle
from ..muscles.millard2012 import MillardMuscle
from ..muscles.spagele import SpageleMuscle
from ..muscles.thelen2003 import ThelenMuscle
from ..kernels.numeric import NumericFunction
from ..model.problem import Problem

__all__ = ["VARIANTS", "MuJoCoForm", "build_mujoco", "muscle_mapping", "callbacks_library"]


class MskCallbackContext(ctypes.Structure):
    """``msk_cb_context`` of mujoco_callbacks.c."""

    _fields_ = [("forces", MskKernel), ("matched", ctypes.c_int), ("n_dof", ctypes.c_int),
                ("n_inputs", ctypes.c_int), ("n_controls", ctypes.c_int),
                ("n_muscle_states", ctypes.c_int), ("excite", ctypes.c_void_p),
                ("in_", ctypes.c_void_p), ("u", ctypes.c_void_p), ("tau", ctypes.c_void_p),
                ("xdot", ctypes.c_void_p), ("last", ctypes.c_void_p), ("valid", ctypes.c_int)]


#: Where this package's C sources are.
HERE = Path(__file__).resolve().parent


@functools.lru_cache(maxsize=None)
def callbacks_library():
    """The compiled MuJoCo callbacks (mujoco_callbacks.c, built once), as a ctypes library."""
    sources = {"mujoco_callbacks.c": (HERE / "mujoco_callbacks.c").read_text(),
               "msk_kernel.h": (C_SOURCES / "msk_kernel.h").read_text()}
    built = compiler.build_library("msk-mujoco-callbacks", sources,
                                   **compiler.mujoco_build_args(C_SOURCES))
    return compiler.load_library(built, {"msk_cb_install": (None, [ctypes.c_void_p]),
                                         "msk_cb_uninstall": (None, [])})


@dataclass(eq=False)
class MuJoCoForm(MuJoCoModelForm):
    """A problem as a MuJoCo model (see module docstring)."""

    name: str
    variant: str
    problem: Problem
    model: mujoco.MjModel
    data: mujoco.MjData
    n_states: int
    n_controls: int
    angle_indices: tuple
    excitation_actuators: tuple
    forces: ca.Function
    act_slots: tuple = ()          # where each MuJoCo act sits in the problem's state vector
    path_fit: dict = field(default_factory=dict)
    #: Where the MuJoCo model is not the problem's skeleton, and why (e.g. an inertia MuJoCo
    #: refuses, balanced by its compiler).
    model_notes: tuple = ()
    callback_calls: int = 0
    _numeric: object = field(default=None, repr=False)
    _stamp: tuple = field(default=None, repr=False)
    _values: tuple = field(default=None, repr=False)
    _failures: int = 0
    _installed: str = ""
    _kernels: object = field(default=None, repr=False)
    _ctx: object = field(default=None, repr=False)

    # -- state ---------------------------------------------------------------------------
    def state(self, template=None) -> np.ndarray:
        """The problem-layout state (``template`` supplies states MuJoCo does not have)."""
        d = self.data
        nq, nv = self.model.nq, self.model.nv
        x = np.array(template, float) if template is not None else np.zeros(self.n_states)
        x[:nq], x[nq:nq + nv] = d.qpos, d.qvel
        x[list(self.act_slots)] = d.act
        return x

    def set_state(self, x) -> None:
        nq, nv = self.model.nq, self.model.nv
        self.data.qpos[:] = x[:nq]
        self.data.qvel[:] = x[nq:nq + nv]
        self.data.act[:] = np.asarray(x)[list(self.act_slots)]

    # -- callbacks (vm backend) -----------------------------------------------------------
    def _evaluate(self, d):
        if self.variant == "matched":
            args = (np.concatenate([d.qpos, d.qvel, d.act]), d.ctrl[list(self.excitation_actuators)])
        else:
            args = (np.concatenate([d.qpos, d.qvel]),)
        stamp = tuple(a.tobytes() for a in args)
        if stamp != self._stamp:
            out = self._numeric(*args)
            self._values = tuple(out) if isinstance(out, list) else (out,)
            self._stamp = stamp
            if self.variant == "matched" and self._values[2][0] != 0:
                self._failures += 1
        return self._values

    def _act_dyn(self, m, d, i):
        self.callback_calls += 1
        return float(self._evaluate(d)[1][i])

    def _passive(self, m, d):
        self.callback_calls += 1
        d.qfrc_passive[:] += self._evaluate(d)[0]

    # -- compiled callbacks ---------------------------------------------------------------
    def kernels(self):
        """The compiled ``forces`` kernel (generated, compiled or from the cache, loaded)."""
        if self._kernels is None:
            self._kernels = compile_functions(f"{self.name}_mujoco_{self.variant}",
                                              {"forces": self.forces})
        return self._kernels

    def _context(self):
        if self._ctx is None:
            k = self.kernels()["forces"]
            n_in = self.forces.nnz_in(0)
            bufs = {name: np.zeros(max(size, 1)) for name, size in (
                ("in_", n_in), ("u", self.n_controls), ("tau", self.model.nv),
                ("xdot", self.model.na), ("last", n_in + self.n_controls))}
            excite = np.ascontiguousarray(self.excitation_actuators, dtype=np.intc)
            ctx = MskCallbackContext(k.struct, int(self.variant == "matched"), self.model.nv, n_in,
                                     self.n_controls, self.model.na, excite.ctypes.data,
                                     *[bufs[n].ctypes.data for n in ("in_", "u", "tau", "xdot", "last")], 0)
            self._ctx = (ctx, bufs, excite)
        return self._ctx[0]

    def inner_failures(self) -> int:
        """Inner solves (fiber velocity) reported unconverged by the installed callbacks."""
        if self._installed == "compiled":
            return ctypes.c_int.in_dll(callbacks_library(), "msk_cb_failures").value
        return self._failures

    def inner_failures_address(self) -> int:
        """Address of the compiled callbacks' failure counter (0 unless compiled is installed)."""
        if self._installed != "compiled":
            return 0
        return ctypes.addressof(ctypes.c_int.in_dll(callbacks_library(), "msk_cb_failures"))

    def install(self, backend: str = "vm") -> None:
        """Install this form's callbacks (global to MuJoCo in this process): Python
        functions on the VM (``backend="vm"``) or the compiled C ones."""
        if backend == "compiled":
            mujoco.set_mjcb_act_dyn(None)
            mujoco.set_mjcb_passive(None)
            callbacks_library().msk_cb_install(ctypes.addressof(self._context()))
        else:
            if self._numeric is None:
                self._numeric = NumericFunction(self.forces)
            self._stamp = None
            mujoco.set_mjcb_act_dyn(self._act_dyn if self.variant == "matched" else None)
            mujoco.set_mjcb_passive(self._passive)
        self._installed = backend
        self._hold_callbacks()


def _site(segment, along, across):
    return (across, -along) if segment >= 0 else (along, across)


def muscle_mapping(muscle) -> dict:
    """MuJoCo ``<muscle>`` parameters for one of our muscles (rigid tendon, no pennation).

    MuJoCo normalises actuator length as range0 + (L - lr0) / L0 with
    L0 = (lr1 - lr0) / (range1 - range0). We choose range = (0.5, 1.5) and the length range
    so that its normalised length is our normalised fiber length with a rigid tendon:

    - De Groote (l_opt, l_s, F_max, tau_a, tau_d): L0 = l_opt, lr = l_s + range l_opt,
      vmax = v_max / l_opt (10), lmin/lmax 0.5/1.6 (MuJoCo defaults, close to f_act's
      support), fpmax = f_pas(1.3) (MuJoCo reaches fpmax at (1 + lmax)/2 = 1.3),
      fvmax = f_v(1) = 1.79;
    - Spägele: L0 = 1.1 l0 (the tension-length peak), lmin/lmax placed where f_TL = 1/2
      (eq. 5: 1 -+ (c ln 2)^(1/3)), vmax = |v_max| / L0, fvmax = 1.33 (eq. 4's eccentric
      plateau), fpmax = 1e-3 (MuJoCo needs > 0; its parallel elements are not modelled),
      timeconst 1/b2 for both activation and deactivation; f_AD's cubic has no MuJoCo
      counterpart;
    - OpenSim's Millard2012EquilibriumMuscle: L0 = l_opt, lr = l_s + range l_opt, lmin/lmax
      the active force-length curve's support, vmax = v_max, fpmax = f_PE((1 + lmax)/2),
      fvmax = f_V(1) (its eccentric plateau), timeconst its own; pennation, the compliant
      tendon and the damping have no MuJoCo counterpart;
    - OpenSim's Thelen2003Muscle: as Millard's, lmin/lmax where MuJoCo's curve halves where
      exp(-(l - 1)^2 / KshapeActive) does (1 -+ 2 sqrt(KshapeActive ln 2), lmin at least 0.05),
      fvmax = Flen;
    - gait2dc (Lceopt, SEEslack, Fmax, Width, Vmax, Gmax, Tact, Tdeact): L0 = Lceopt,
      lr = SEEslack + range Lceopt, lmin/lmax where MuJoCo's curve halves where
      exp(-((l - 1)/W)^2) does (1 -+ 2 W sqrt(ln 2)), vmax = Vmax (Lceopt/s), fvmax = Gmax,
      fpmax = Fpee at (1 + lmax)/2 (at least 1e-3), timeconst (Tact, Tdeact); the tendon's
      compliance and the 0.001 damping have no MuJoCo counterpart.
    """
    r0, r1 = 0.5, 1.5
    if isinstance(muscle, DeGrooteMuscle):
        c = muscle.curves
        L0 = muscle.optimal_fiber_length
        return dict(force=muscle.max_isometric_force, L0=L0, slack=muscle.tendon_slack_length,
                    range=(r0, r1), lmin=0.5, lmax=1.6, vmax=muscle.max_contraction_velocity,
                    fpmax=float(c.passive_force_length(1.3)), fvmax=float(c.force_velocity(1.0)),
                    timeconst=(c.tau_activation, c.tau_deactivation))
    if isinstance(muscle, SpageleMuscle):
        L0 = 1.1 * muscle.rest_length
        return dict(force=muscle.max_isometric_force, L0=L0, slack=0.0, range=(r0, r1),
                    lmin=2 * (1 - (muscle.c1 * np.log(2)) ** (1 / 3)) - 1,
                    lmax=2 * (1 + (muscle.c2 * np.log(2)) ** (1 / 3)) - 1,
                    vmax=abs(muscle.max_velocity) / L0, fpmax=1e-3, fvmax=1.33,
                    timeconst=(1 / muscle.b2, 1 / muscle.b2))
    if isinstance(muscle, Gait2dcMuscle):
        half = 2 * muscle.width * np.sqrt(np.log(2))
        lmax = 1 + half
        x = (1 + lmax) / 2 - muscle.peeslack   # MuJoCo reaches fpmax at (1 + lmax)/2
        fpee = LINEAR * muscle.lceopt * x + (muscle.kpee * x * x if x > 0 else 0.0)
        return dict(force=muscle.fmax, L0=muscle.lceopt, slack=muscle.seeslack, range=(r0, r1),
                    lmin=1 - half, lmax=lmax, vmax=muscle.vmax, fpmax=max(float(fpee), 1e-3),
                    fvmax=muscle.gmax, timeconst=(muscle.tact, muscle.tdeact))
    if isinstance(muscle, MillardMuscle):
        lo, hi = muscle.fl.ends[0][0], muscle.fl.ends[1][0]   # the active curve's support
        return dict(force=muscle.max_isometric_force, L0=muscle.optimal_fiber_length,
                    slack=muscle.tendon_slack_length, range=(r0, r1), lmin=lo, lmax=hi,
                    vmax=muscle.max_contraction_velocity,
                    fpmax=max(float(muscle.curves.fpe((1 + hi) / 2)), 1e-3), fvmax=float(muscle.fv(1.0)),
                    timeconst=(muscle.activation_time_constant, muscle.deactivation_time_constant))
    if isinstance(muscle, ThelenMuscle):
        half = float(np.sqrt(muscle.kshape_active * np.log(2)))   # exp(-(l - 1)^2 / kA) halves there
        lmin, lmax = max(1 - 2 * half, 0.05), 1 + 2 * half
        return dict(force=muscle.max_isometric_force, L0=muscle.optimal_fiber_length,
                    slack=muscle.tendon_slack_length, range=(r0, r1), lmin=lmin, lmax=lmax,
                    vmax=muscle.max_contraction_velocity, fpmax=max(float(muscle.fpe((1 + lmax) / 2)), 1e-3),
                    fvmax=muscle.flen, timeconst=(muscle.activation_time_constant, muscle.deactivation_time_constant))
    raise ValueError(f"no MuJoCo muscle mapping for {type(muscle).__name__}")


def _tendon(problem, i, a, fit_points=11):
    """MJCF tendon (and sites) for actuator i's path, its length offset and fit errors."""
    path = a.path
    name = f"{a.muscle.name}_path"
    q = ca.SX.sym("q", problem.n_dof)
    L = path.length(q)
    if path.points is not None:
        sites = []
        for k, (seg, along, across) in enumerate(path.points):
            x, y = _site(seg, along, across)
            sites.append((seg, f"{name}_{k}", x, y))
        spatial = "".join(f"<site site='{sname}'/>" for _, sname, _, _ in sites)
        return (f"    <spatial name='{name}'>{spatial}</spatial>", sites, 0.0,
                {"kind": "spatial (exact)", "rms_length_m": 0.0, "rms_moment_arm_m": 0.0})
    # A MuJoCo tendon's moment arms are -dL/dq; the problem's own may differ (paper 002's
    # eq. 15 is not the derivative of eq. 14): both differences are measured on the box.
    J = ca.Function("dl", [q], [ca.jacobian(L, q), L, ca.hessian(L, q)[0],
                                path.arms(q, problem.n_dof)])
    used = [j for j in range(problem.n_dof) if j in _depends_on(J, problem)]
    if fit_points ** len(used) > 1e6:
        raise ValueError(f"{name}: its path depends on {len(used)} coordinates; a fixed tendon fitted on a "
                         f"{fit_points}-point grid over their box needs {fit_points}^{len(used)} samples")
    box = [np.linspace(lo, hi, fit_points) if j in used else np.zeros(1)
           for j, (lo, hi) in enumerate(problem.coordinate_bounds)]
    grid = np.meshgrid(*box)
    Q = np.stack([g.ravel() for g in grid], axis=1)
    Ls = np.array([float(J(qq)[1]) for qq in Q])
    arms = np.array([np.asarray(J(qq)[3]).ravel() for qq in Q])
    if _is_linear(J, problem):
        coef = np.asarray(J(np.zeros(problem.n_dof))[0]).ravel()
        const = float(J(np.zeros(problem.n_dof))[1])
        kind, rms_len = "fixed (exact, linear path)", 0.0
    else:
        A = np.hstack([np.ones((Q.shape[0], 1)), Q])
        sol, *_ = np.linalg.lstsq(A, Ls, rcond=None)
        const, coef = float(sol[0]), sol[1:]
        kind = "fixed (least-squares fit over the coordinate box)"
        rms_len = float(np.sqrt(np.mean((A @ sol - Ls) ** 2)))
    fit = {"kind": kind, "rms_length_m": rms_len,
           "rms_moment_arm_m": float(np.sqrt(np.mean((arms + coef) ** 2)))}
    joints = "".join(f"<joint joint='{problem.coordinate_names[j]}' coef='{_f(c)}'/>"
                     for j, c in enumerate(coef) if c != 0)
    return f"    <fixed name='{name}'>{joints}</fixed>", [], const, fit


def _depends_on(J, problem) -> set:
    """The coordinates a path depends on: nonzero dL/dq or moment arm at random postures."""
    rng = np.random.default_rng(1)
    out = set()
    for _ in range(5):
        q = np.array([rng.uniform(lo, hi) for lo, hi in problem.coordinate_bounds])
        grad, arms = np.asarray(J(q)[0]).ravel(), np.asarray(J(q)[3]).ravel()
        out |= {j for j in range(problem.n_dof) if grad[j] != 0 or arms[j] != 0}
    return out


def _is_linear(J, problem):
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = np.array([rng.uniform(lo, hi) for lo, hi in problem.coordinate_bounds])
        if np.max(np.abs(np.asarray(J(q)[2]))) > 0:
            return False
    return True


#: The native variant's contact spheres' radius, m (their lowest point is the contact point).
CONTACT_RADIUS = 0.005
CONTACT_NOTE = (
    "ground contact: MuJoCo's own (soft constraints, a sphere of 5 mm at each contact point on a floor "
    "plane, the sheet's friction), not gait2dc's deformable contact; its solref is set from the sheet's "
    "stiffness and damping per point and the body mass per point (an approximation: MuJoCo's contact "
    "is stiff in acceleration units, its force depends on the effective mass of each contact); the "
    "contact states are reported at their initial values")


def _contact_geoms(problem: Problem):
    """The native variant's ground contact: a floor plane (normal +y) and, on each foot, a
    sphere whose lowest point is the contact point at rest; ``solref`` (-stiffness,
    -damping) in acceleration units, from the point's stiffness and damping (N/m, N s/m)
    per the body mass shared by the points, and the point's friction. Spheres collide with
    the floor only (contype 1 / conaffinity 0 against the floor's 0 / 1)."""
    gc = problem.contact
    share = sum(b.mass for b in problem.skeleton.bodies) / len(gc.points)
    geoms = {}
    for pt in gc.points:
        body = problem.skeleton.bodies[pt.body].name
        k, b = max(pt.k1, pt.k2) / share, pt.damping / share
        geoms.setdefault(body, []).append(
            f"<geom name='{pt.name}' type='sphere' size='{_f(CONTACT_RADIUS)}' "
            f"pos='{_f(pt.x)} {_f(pt.y + CONTACT_RADIUS)} 0' contype='1' conaffinity='0' condim='3' "
            f"friction='{_f(pt.friction)} 0.005 0.0001' solref='{_f(-k)} {_f(-b)}' mass='0'/>")
    world = ("<geom name='floor' type='plane' size='0 0 1' zaxis='0 1 0' contype='0' conaffinity='1' "
             "condim='3'/>")
    return {name: "".join(v) for name, v in geoms.items()}, world


def build_mujoco(problem: Problem, variant: str = "matched", *, explicit=None) -> MuJoCoForm:
    """The MuJoCo form of ``problem`` (variant ``matched`` or ``native``).

    ``explicit`` is the explicit form the matched variant mirrors (its muscle-state
    derivatives); default: built from ``problem``.
    """
    if variant not in VARIANTS:
        raise ValueError(f"unknown MuJoCo variant {variant!r}; valid variants: {', '.join(VARIANTS)}")
    if explicit is None and variant == "matched":
        explicit = build_explicit(problem)
    if explicit is not None and (getattr(explicit, "kind", None) != "explicit"
                                 or explicit.n_states != problem.n_states):
        raise ValueError(f"explicit= must be the explicit form of problem {problem.name!r} "
                         f"({problem.n_states} states), got {getattr(explicit, 'kind', type(explicit).__name__)} "
                         f"form with {getattr(explicit, 'n_states', '?')} states")
    joint0 = problem.coordinate_names[0]
    acts, excite, slots, k = [], [], [], 0
    tendons, sites_by_body, fits = [], {}, {}
    slices = problem.muscle_state_slices()
    if variant == "matched":
        for a, sl in zip(problem.actuators, slices):
            for j, st in enumerate(a.muscle.state_names):
                acts.append(f"    <general name='{a.muscle.name}.{st}' joint='{joint0}' "
                            f"dyntype='user' gaintype='fixed' gainprm='0' biastype='none' "
                            f"ctrllimited='true' ctrlrange='0 1' actdim='1'/>")
                if j == 0:
                    excite.append(k)
                slots.append(sl.start + j)
                k += 1
        if problem.contact is not None:  # the contact states too: their derivatives are the explicit form's
            c = problem.contact_slice
            for j, st in enumerate(problem.contact.state_names):
                acts.append(f"    <general name='contact.{st}' joint='{joint0}' dyntype='user' "
                            f"gaintype='fixed' gainprm='0' biastype='none' actdim='1'/>")
                slots.append(c.start + j)
    else:
        for i, (a, sl) in enumerate(zip(problem.actuators, slices)):
            mp = muscle_mapping(a.muscle)  # first: a muscle MuJoCo cannot stand in for is refused at once
            xml, sites, const, fit = _tendon(problem, i, a)
            tendons.append(xml)
            for seg, sname, x, y in sites:
                sites_by_body.setdefault(seg, []).append(
                    f"<site name='{sname}' pos='{_f(x)} {_f(y)} 0' size='0.002'/>")
            fits[a.muscle.name] = fit
            r0, r1 = mp["range"]
            lr0 = mp["slack"] + r0 * mp["L0"] - const
            lr1 = lr0 + (r1 - r0) * mp["L0"]
            acts.append(f"    <muscle name='{a.muscle.name}' tendon='{a.muscle.name}_path' "
                        f"force='{_f(mp['force'])}' range='{r0} {r1}' "
                        f"lengthrange='{_f(lr0)} {_f(lr1)}' lmin='{_f(mp['lmin'])}' "
                        f"lmax='{_f(mp['lmax'])}' vmax='{_f(mp['vmax'])}' fpmax='{_f(mp['fpmax'])}' "
                        f"fvmax='{_f(mp['fvmax'])}' "
                        f"timeconst='{_f(mp['timeconst'][0])} {_f(mp['timeconst'][1])}' "
                        f"ctrllimited='true' ctrlrange='0 1'/>")
            excite.append(i)
            names = a.muscle.state_names
            slots.append(sl.start + (names.index("activation") if "activation" in names else 0))
    extra = ""
    if tendons:
        extra += "  <tendon>\n" + "\n".join(tendons) + "\n  </tendon>\n"
    extra += "  <actuator>\n" + "\n".join(acts) + "\n  </actuator>\n"
    notes = ()
    if isinstance(problem.skeleton, RigidBodyTree):  # a 3D tree (das3): no sites (no straight paths)
        notes = tuple(f"body {b.name!r}: principal inertia {', '.join(f'{v:.3g}' for v in b.inertia)} kg m^2 "
                      f"breaks the triangle inequality (not a rigid body; MuJoCo refuses it), so MuJoCo's "
                      f"balanceinertia sets all three to their mean {sum(b.inertia) / 3:.3g}: this form "
                      f"integrates a different {b.name}" for b in unphysical_inertia(problem.skeleton))
        geoms, world = ({}, "") if variant == "matched" or problem.contact is None else _contact_geoms(problem)
        xml = tree_mjcf(problem.skeleton, problem.name, extra=extra, balance=bool(notes), geoms=geoms, world=world)
        if world:
            notes += (CONTACT_NOTE,)
    else:
        xml = skeleton_mjcf(problem.skeleton, problem.name, extra=extra,
                            sites={b: "".join(v) for b, v in sites_by_body.items()})
    MuJoCoForm.uninstall()  # callbacks are global and run during compilation
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    n = problem.n_dof
    if variant == "matched":
        x, u = ca.SX.sym("x", problem.n_states), ca.SX.sym("u", problem.n_muscles)
        xdot, bad = explicit.checked_rhs(x, u)
        # With ground contact, the forces the explicit form solves from the contact's
        # conditions (its force states only follow them).
        x_tau = x if problem.contact is None else solved_contact(problem, x)[0]
        forces = ca.Function(f"{problem.name}_mujoco_matched_forces", [x, u],
                             [problem.joint_torque(x_tau), xdot[2 * n:], bad],
                             ["x", "u"], ["tau", "muscle_state_derivatives", "n_unconverged"],
                             # tau and xdot both compute the muscle forces (and, with contact, the
                             # contact solve): merged once (gait2d: 21123 -> 11650 instructions,
                             # 226 -> 150 us per VM call, measured)
                             {"cse": True})
    else:
        qq = ca.SX.sym("qq", 2 * n)
        passive = problem._kinematics(qq[:n], qq[n:])[3]
        forces = ca.Function(f"{problem.name}_mujoco_native_forces", [qq], [passive], ["qq"], ["tau"])
    return MuJoCoForm(name=problem.name, variant=variant, problem=problem, model=model, data=data,
                      n_states=problem.n_states, n_controls=problem.n_muscles,
                      angle_indices=tuple(range(problem.n_dof)), excitation_actuators=tuple(excite),
                      forces=forces, act_slots=tuple(slots), path_fit=fits, model_notes=notes)
