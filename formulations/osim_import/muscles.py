"""An OpenSim model's muscles as the file declares them (issue 41, part 3).

:func:`muscle_from_opensim` turns one muscle of the model worker's reply (its class, its
properties at full precision and its curves' properties,
``formulations/opensim/model_worker.py``) into a
:class:`~formulations.muscles.base.MuscleModel`:

- ``Millard2012EquilibriumMuscle``: :class:`~formulations.muscles.millard2012.MillardMuscle`,
  every property and curve parameter as written (OpenSim's own parameter updates, such as a
  damped model's active force-length minimum set to 0, applied as OpenSim applies them and
  listed in the notes);
- ``DeGrooteFregly2016Muscle``: :func:`~formulations.muscles.opensim_dgf2016.opensim_muscle`
  (OpenSim's adjusted curve constants), with its tendon strain, tendon compliance and
  damping; activation time constants other than the class's 0.015 / 0.060 s are refused,
  since our De Groote curve set fixes them;
- ``Thelen2003Muscle``: :class:`~formulations.muscles.thelen2003.ThelenMuscle`, every property
  as written (with ``ignore_tendon_compliance`` OpenSim itself refuses to load the file: "not
  currently implemented", its message passed on);
- ``RigidTendonMuscle`` is refused with the reason: its activation is its control, with no
  state, and every form keeps an activation state;
- any other class (the deprecated ``Schutte1993Muscle_Deprecated`` ...) is refused naming the
  muscle, its class and the classes read (:data:`SUPPORTED`). ``ignore_activation_dynamics`` is refused too, because no
  form has a muscle without its activation state.
"""

from __future__ import annotations

import math
from dataclasses import replace

from ..muscles.millard2012 import MillardCurves, MillardMuscle
from ..muscles.opensim_dgf2016 import opensim_muscle
from ..muscles.thelen2003 import ThelenMuscle

#: The muscle classes the import reads.
SUPPORTED = ("Millard2012EquilibriumMuscle", "DeGrooteFregly2016Muscle", "Thelen2003Muscle")
#: Curve property names in the file -> MillardCurves fields.
_CURVES = {"ActiveForceLengthCurve": "active_force_length", "ForceVelocityCurve": "force_velocity",
           "FiberForceLengthCurve": "fiber_force_length", "TendonForceLengthCurve": "tendon_force_length"}
#: MillardMuscle fields read from the file's properties of the same name.
_MILLARD = ("max_contraction_velocity", "fiber_damping", "activation_time_constant", "deactivation_time_constant",
            "minimum_activation", "maximum_pennation_angle", "ignore_tendon_compliance", "min_control", "max_control")

#: ThelenMuscle fields -> the file's property names.
_THELEN = {"max_contraction_velocity": "max_contraction_velocity", "fmax_tendon_strain": "FmaxTendonStrain",
           "fmax_muscle_strain": "FmaxMuscleStrain", "kshape_active": "KshapeActive",
           "kshape_passive": "KshapePassive", "af": "Af", "flen": "Flen",
           "fv_linear_extrap_threshold": "fv_linear_extrap_threshold",
           "maximum_pennation_angle": "maximum_pennation_angle",
           "activation_time_constant": "activation_time_constant",
           "deactivation_time_constant": "deactivation_time_constant", "minimum_activation": "minimum_activation",
           "min_control": "min_control", "max_control": "max_control"}


class OpenSimMuscleError(ValueError):
    """A muscle the import does not read (named, with its class and what is read)."""


def muscle_from_opensim(entry: dict, source: str = "") -> tuple:
    """(the muscle model, notes) of one muscle of the worker's reply (module docstring)."""
    cls, name, p = entry["class"], entry["name"], entry.get("properties", {})
    where = f"{source}: muscle {name!r}" if source else f"muscle {name!r}"
    if cls == "RigidTendonMuscle":
        raise OpenSimMuscleError(f"{where} is a RigidTendonMuscle, whose activation is its control (it has no "
                                 f"activation state; OpenSim's RigidTendonMuscle.cpp), while every form here keeps "
                                 f"one; the import reads {', '.join(SUPPORTED)} (a Millard2012EquilibriumMuscle with "
                                 f"ignore_tendon_compliance is the rigid tendon with activation dynamics)")
    if cls not in SUPPORTED:
        raise OpenSimMuscleError(f"{where} is a {cls}, which the import does not read; it reads "
                                 f"{', '.join(SUPPORTED)} (replace the class in the file, e.g. with OpenSim's "
                                 f"ModOpReplaceMusclesWithDeGrooteFregly2016, or remove the muscle)")
    if p.get("ignore_activation_dynamics"):
        raise OpenSimMuscleError(f"{where}: ignore_activation_dynamics is true; every form keeps the activation "
                                 f"state, so set it to false")
    common = dict(max_isometric_force=entry["max_isometric_force"], optimal_fiber_length=entry["optimal_fiber_length"],
                  tendon_slack_length=entry["tendon_slack_length"],
                  pennation_angle_at_optimal=entry["pennation_angle"])
    if cls == "Millard2012EquilibriumMuscle":
        curves = {_CURVES[k]: v for k, v in entry.get("curves", {}).items() if k in _CURVES}
        kw = {k: (bool(p[k]) if k == "ignore_tendon_compliance" else float(p[k])) for k in _MILLARD if k in p}
        try:
            m = MillardMuscle(name, **common, curves=MillardCurves.of(**curves), **kw)
            m.fl, m.fv, m.curves.fpe, m.curves.ft  # noqa: B018 - builds the curves: bad parameters fail here
        except (ValueError, TypeError) as exc:
            raise OpenSimMuscleError(f"{where}: {exc}") from None
        return m, tuple(f"{name}: OpenSim's parameter update, {u}" for u in m.parameter_updates)
    if cls == "Thelen2003Muscle":
        try:
            m = ThelenMuscle(name, **common, **{k: float(p[o]) for k, o in _THELEN.items() if o in p})
        except (ValueError, TypeError) as exc:
            raise OpenSimMuscleError(f"{where}: {exc}") from None
        return m, ()
    # DeGrooteFregly2016Muscle
    taus = (p.get("activation_time_constant", 0.015), p.get("deactivation_time_constant", 0.060))
    if any(not math.isclose(a, b, rel_tol=1e-12) for a, b in zip(taus, (0.015, 0.060))):
        raise OpenSimMuscleError(f"{where}: activation and deactivation time constants {taus} s; the De Groote "
                                 f"curve set fixes them at (0.015, 0.060) s")
    m = opensim_muscle(name, **common, max_contraction_velocity=float(p.get("max_contraction_velocity", 10.0)),
                       tendon_strain_at_one_norm_force=float(p.get("tendon_strain_at_one_norm_force", 0.049)),
                       rigid_tendon=bool(p.get("ignore_tendon_compliance", False)))
    damping = float(p.get("fiber_damping", 0.0))
    if damping:
        m = replace(m, fiber_damping=damping)
    return m, ()
