"""Evaluate OpenSim's DeGrooteFregly2016Muscle curves; run as a separate process.

opensim and casadi cannot share a Python process (both bundle a CasADi shared library
under one name), so this file imports only opensim and the standard library and is
run by path: ``python curves_worker.py < request.json > reply.json``.

Request (JSON on stdin)::

    {"muscle": {"max_isometric_force": N, "optimal_fiber_length": m,
                "tendon_slack_length": m, "pennation_angle_at_optimal": rad,
                "tendon_strain_at_one_norm_force": 0.049},
     "fiber_length_norm": [...], "fiber_velocity_norm": [...],
     "force_velocity_multiplier": [...], "tendon_length_norm": [...]}

Reply: the same keys' curve values, from OpenSim's own ``calc*`` functions, plus
``opensim_version``.

A request with ``"millard"`` instead evaluates the Millard 2012 muscle's four curves::

    {"millard": {"active_force_length": {property: value}, "force_velocity": {...},
                 "fiber_force_length": {...}, "tendon_force_length": {...}},
     "points": {"active_force_length": [...], ...}}

Reply: per curve, ``value`` and ``derivative`` (``calcValue``, ``calcDerivative(x, 1)``) at
its points and ``in_use``, the parameters OpenSim built it from (the optional ones it
derives when a file leaves them out).

``"millard_muscle"`` and ``"thelen_muscle"`` requests put one such muscle on a slider and reply
OpenSim's state derivatives and tendon force at ``samples`` (:func:`_on_slider`).
"""

import json
import sys


def main() -> int:
    import os

    # the reply on the real stdout, OpenSim's messages (its "Parameter update" lines) on stderr
    reply = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)
    import opensim as osim

    # no opensim.log: OpenSim's tools change into the model's directory, and its default log
    # file would land there (a model directory may be read-only or under version control)
    osim.Logger.removeFileSink()

    req = json.load(sys.stdin)
    if "millard_muscle" in req:
        json.dump(_millard_muscle(req, osim), reply)
        return 0
    if "thelen_muscle" in req:
        json.dump(_thelen_muscle(req, osim), reply)
        return 0
    if "millard" in req:
        json.dump(_millard(req, osim), reply)
        return 0
    p = req["muscle"]
    m = osim.DeGrooteFregly2016Muscle()
    m.setName("probe")
    m.set_max_isometric_force(p["max_isometric_force"])
    m.set_optimal_fiber_length(p["optimal_fiber_length"])
    m.set_tendon_slack_length(p["tendon_slack_length"])
    m.set_pennation_angle_at_optimal(p.get("pennation_angle_at_optimal", 0.0))
    m.set_tendon_strain_at_one_norm_force(p.get("tendon_strain_at_one_norm_force", 0.049))
    m.finalizeFromProperties()
    out = {
        "opensim_version": osim.GetVersion() if hasattr(osim, "GetVersion") else osim.__version__,
        "active_force_length": [m.calcActiveForceLengthMultiplier(x) for x in req["fiber_length_norm"]],
        "passive_force_length": [m.calcPassiveForceMultiplier(x) for x in req["fiber_length_norm"]],
        "force_velocity": [m.calcForceVelocityMultiplier(x) for x in req["fiber_velocity_norm"]],
        "force_velocity_inverse": [m.calcForceVelocityInverseCurve(x)
                                   for x in req["force_velocity_multiplier"]],
        "tendon_force_length": [m.calcTendonForceMultiplier(x) for x in req["tendon_length_norm"]],
    }
    json.dump(out, reply)
    return 0


_MILLARD = {"active_force_length": "ActiveForceLengthCurve", "force_velocity": "ForceVelocityCurve",
            "fiber_force_length": "FiberForceLengthCurve", "tendon_force_length": "TendonForceLengthCurve"}
#: The derived parameters each curve reports (``get<Name>InUse``).
_IN_USE = {"fiber_force_length": {"stiffness_at_low_force": "getStiffnessAtLowForceInUse",
                                  "stiffness_at_one_norm_force": "getStiffnessAtOneNormForceInUse",
                                  "curviness": "getCurvinessInUse"},
           "tendon_force_length": {"stiffness_at_one_norm_force": "getStiffnessAtOneNormForceInUse",
                                   "norm_force_at_toe_end": "getNormForceAtToeEndInUse",
                                   "curviness": "getCurvinessInUse"}}


def _millard(req, osim):
    out = {"opensim_version": osim.__version__}
    for key, cls in _MILLARD.items():
        curve = getattr(osim, cls)()
        props = req["millard"].get(key, {})
        for name, value in props.items():
            getattr(curve, f"set_{name}")(float(value))
        curve.ensureCurveUpToDate()  # rebuilds the curve from the properties set
        xs = [float(x) for x in req.get("points", {}).get(key, [])]
        in_use = {name: float(getattr(curve, f"get_{name}")()) for name in props}
        for name, getter in _IN_USE.get(key, {}).items():
            in_use[name] = float(getattr(curve, getter)())
        out[key] = {"value": [curve.calcValue(x) for x in xs], "derivative": [curve.calcDerivative(x, 1) for x in xs],
                    "in_use": in_use}
    return out


def _millard_muscle(req, osim):
    """A Millard2012EquilibriumMuscle on a path whose length is a slider's coordinate: OpenSim's
    activation and fibre-length derivatives, fibre velocity and tendon force per sample
    (a, l_M / l_opt, excitation, path length m, lengthening speed m/s)."""
    p = req["millard_muscle"]
    m = osim.Millard2012EquilibriumMuscle("probe", p["max_isometric_force"], p["optimal_fiber_length"],
                                          p["tendon_slack_length"], p["pennation_angle_at_optimal"])
    for name in ("max_contraction_velocity", "fiber_damping", "activation_time_constant",
                 "deactivation_time_constant", "minimum_activation", "maximum_pennation_angle"):
        if name in p:
            getattr(m, f"set_{name}")(float(p[name]))
    m.set_ignore_tendon_compliance(bool(p.get("ignore_tendon_compliance", False)))
    for key, getter in (("active_force_length", "upd_ActiveForceLengthCurve"),
                        ("force_velocity", "upd_ForceVelocityCurve"),
                        ("fiber_force_length", "upd_FiberForceLengthCurve"),
                        ("tendon_force_length", "upd_TendonForceLengthCurve")):
        curve = getattr(m, getter)()
        for name, value in p.get("curves", {}).get(key, {}).items():
            getattr(curve, f"set_{name}")(float(value))
    return _on_slider(osim, m, req["samples"], compliant=not p.get("ignore_tendon_compliance", False),
                      optimal_fiber_length=p["optimal_fiber_length"])


def _thelen_muscle(req, osim):
    """A Thelen2003Muscle on a slider, as :func:`_millard_muscle`; ``properties`` are OpenSim's
    property names (``FmaxTendonStrain`` ...) with their values."""
    p = req["thelen_muscle"]
    m = osim.Thelen2003Muscle("probe", p["max_isometric_force"], p["optimal_fiber_length"],
                              p["tendon_slack_length"], p["pennation_angle_at_optimal"])
    for name, value in p.get("properties", {}).items():
        getattr(m, f"set_{name}")(float(value))
    return _on_slider(osim, m, req["samples"], compliant=True, optimal_fiber_length=p["optimal_fiber_length"])


def _on_slider(osim, m, samples, compliant, optimal_fiber_length):
    """The muscle ``m`` from ground to a slider's body (its path length the coordinate):
    OpenSim's derivatives and forces at each sample (a, l_M / l_opt, u, L, dL/dt)."""
    model = osim.Model()
    model.setGravity(osim.Vec3(0))
    body = osim.Body("slide", 1.0, osim.Vec3(0), osim.Inertia(0.01))
    model.addBody(body)
    joint = osim.SliderJoint("slider", model.getGround(), body)
    model.addJoint(joint)
    m.addNewPathPoint("origin", model.getGround(), osim.Vec3(0))
    m.addNewPathPoint("insertion", body, osim.Vec3(0))
    model.addForce(m)
    state = model.initSystem()
    coord = joint.getCoordinate()
    out = {"activation_derivative": [], "fiber_length_derivative": [], "tendon_force": [], "fiber_velocity": [],
           "length": [], "min_fiber_length": m.getMinimumFiberLength()}
    for a, lm, e, L, Ld in samples:
        coord.setValue(state, L, False)
        coord.setSpeedValue(state, Ld)
        m.setActivation(state, a)
        if compliant:
            m.setFiberLength(state, lm * optimal_fiber_length)
        model.realizeVelocity(state)
        controls = model.updControls(state)
        controls.set(0, e)
        model.setControls(state, controls)
        model.realizeAcceleration(state)
        out["activation_derivative"].append(m.getStateVariableDerivativeValue(state, "activation"))
        out["fiber_length_derivative"].append(m.getStateVariableDerivativeValue(state, "fiber_length")
                                              if compliant else None)
        out["tendon_force"].append(m.getTendonForce(state))
        out["fiber_velocity"].append(m.getFiberVelocity(state))
        out["length"].append(m.getLength(state))
    return out


if __name__ == "__main__":
    sys.exit(main())
