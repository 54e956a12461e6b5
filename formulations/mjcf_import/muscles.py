"""The muscles of an import: MuJoCo's own (the default), or each MuJoCo muscle mapped onto a
De Groote 2016 muscle (:func:`map_muscle`, what does not map in :data:`MUSCLE_NOTES`)."""

from __future__ import annotations

import math
from dataclasses import replace

from ..muscles.degroote2016 import DEGROOTE2016_CURVES, DeGrooteMuscle
from ..muscles.mujoco_muscle import peak_force
from .options import ImportOptions, MJCFImportError


#: Shortest tendon slack length, as a fraction of the muscle's shortest path length.
MIN_SLACK_FRACTION = 0.05


MUJOCO_MUSCLE_NOTES = (
    "MuJoCo's own muscle model, as MuJoCo evaluates it (mju_muscleGain, mju_muscleBias, "
    "mju_muscleDynamics: piecewise-quadratic force-length with lmin/lmax, force-velocity with "
    "vmax/fvmax, passive fpmax, range, force or scale/acc0, timeconst and tausmooth): rigid "
    "tendons, no pennation; the forms differ from MuJoCo's model by the path surrogates and, in a "
    "model with joint couplings, by MuJoCo holding those couplings softly (its coupled joints give "
    "way under load where the forms hold them exactly: `mskbench import` and the native reference "
    "measure by how much)",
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


def muscle_label(options: ImportOptions) -> str:
    if options.muscle == "mujoco":
        return "MuJoCo's muscles"
    return f"De Groote muscles, {options.tendon} tendons"
