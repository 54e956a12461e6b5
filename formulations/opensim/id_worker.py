"""OpenSim inverse-dynamics pipeline; run as a separate process (opensim and casadi cannot
share one, see ``../shared/README.md``). Imports only opensim, numpy and the standard library.

``python id_worker.py < request.json`` with the request::

    {"model": path.osim, "ik": path.mot, "grf_xml": path.xml, "coordinates": [...],
     "muscles": [...], "t0": s, "t1": s, "lowpass_hz": 6.0, "out_dir": dir}

does what paper 001's Fig. 3 does with OpenSim's standard workflow:

1. InverseDynamicsTool on the IK coordinates (low-pass filtered at ``lowpass_hz``, the
   paper's 6 Hz) with the GRF external loads, muscles excluded -> ``out_dir/id.sto``;
2. the same filtering the tool applies (pad, 3rd-order IIR low-pass, GCV splines), then
   at every IK sample in [t0, t1]: each muscle's length, lengthening speed and moment
   arm about each chosen coordinate, from the model with those coordinate values and
   spline-derivative speeds;
3. each muscle's parameters (F_max, l_opt, l_s, alpha_opt, v_max).

With ``"muscles": null`` the muscles are those of the model whose moment arm about a
chosen coordinate exceeds ``span_tol`` (m, default 1e-3) at some sample. With a
``"checks"`` entry ``{"fd_samples": n, "fd_step": h}`` (model validation) it also writes

4. ``moment_arm_check``: at ``n`` evenly spread samples, OpenSim's ``computeMomentArm``
   beside the central difference -(L(q + h) - L(q - h)) / (2 h) of the muscle-tendon
   length (the virtual-work identity r = -dL/dq; h in rad, or m for translations);
5. ``curve_checks``: each muscle's own curves (Millard2012EquilibriumMuscle: the curve
   objects with their analytic first and second derivatives; DeGrooteFregly2016Muscle:
   its ``calc*`` functions, derivatives by differences) checked by
   ``formulations/muscles/curve_checks.py`` over the ranges the solver needs.

Writes ``out_dir/inputs.json``. Bad input (missing coordinates or muscles) exits with
status 2 and a one-line message on stderr naming the items.
"""

import json
import math
import os
import sys

ERROR_PREFIX = "MSKBENCH-ERROR: "


def fail(message: str) -> None:
    """Report bad input on one marked stderr line and exit with status 2."""
    sys.stderr.write(ERROR_PREFIX + " ".join(message.split()) + "\n")
    sys.exit(2)


def main() -> int:
    import opensim as osim

    # no opensim.log: OpenSim's tools change into the model's directory, and its default log
    # file would land there (a model directory may be read-only or under version control)
    osim.Logger.removeFileSink()

    req = json.load(sys.stdin)
    out_dir = req["out_dir"]
    os.makedirs(out_dir, exist_ok=True)
    try:
        model = osim.Model(req["model"])
        model.initSystem()
    except Exception as exc:  # OpenSim's message says what in the file is wrong
        fail(f"model {req['model']} could not be loaded by OpenSim: {str(exc).strip()[:500]}")
    coord_set = model.getCoordinateSet()
    all_coords = [coord_set.get(i).getName() for i in range(coord_set.getSize())]
    missing = [c for c in req["coordinates"] if c not in all_coords]
    if missing:
        fail(f"coordinates {missing} are not in model {req['model']}; its coordinates: {all_coords}")
    muscle_set = model.getMuscles()
    all_muscles = [muscle_set.get(i).getName() for i in range(muscle_set.getSize())]
    requested = req.get("muscles")
    missing = [m for m in (requested or []) if m not in all_muscles]
    if missing:
        fail(f"muscles {missing} are not in model {req['model']}; its muscles: {all_muscles}")

    # External loads with an absolute data file (the .xml names it relative to itself).
    try:
        loads = osim.ExternalLoads(req["grf_xml"], True)
    except Exception as exc:
        fail(f"GRF external loads {req['grf_xml']} could not be read by OpenSim: {str(exc).strip()[:500]}")
    datafile = loads.getDataFileName().strip()
    if not os.path.isabs(datafile):
        datafile = os.path.join(os.path.dirname(os.path.abspath(req["grf_xml"])), datafile)
    if not os.path.isfile(datafile):
        fail(f"GRF data file {datafile} named in {req['grf_xml']} does not exist")
    loads.setDataFileName(datafile)
    loads_xml = os.path.join(out_dir, "external_loads.xml")
    loads.printToXML(loads_xml)

    # 1. Inverse dynamics.
    id_model = osim.Model(req["model"])
    id_model.initSystem()
    tool = osim.InverseDynamicsTool()
    tool.setModel(id_model)
    tool.setCoordinatesFileName(req["ik"])
    tool.setLowpassCutoffFrequency(float(req["lowpass_hz"]))
    tool.setExternalLoadsFileName(loads_xml)
    tool.setStartTime(float(req["t0"]))
    tool.setEndTime(float(req["t1"]))
    excluded = osim.ArrayStr()
    excluded.append("Muscles")
    tool.setExcludedForces(excluded)
    tool.setResultsDir(out_dir)
    tool.setOutputGenForceFileName("id.sto")
    if not tool.run():
        fail("OpenSim InverseDynamicsTool failed")

    # 2. Muscle-tendon kinematics from the same filtered coordinates.
    storage = osim.Storage(req["ik"])
    if storage.isInDegrees():
        model.getSimbodyEngine().convertDegreesToRadians(storage)
    storage.pad(storage.getSize() // 2)
    storage.lowpassIIR(float(req["lowpass_hz"]))
    splines = osim.GCVSplineSet(5, storage)
    labels = [storage.getColumnLabels().get(i) for i in range(storage.getColumnLabels().getSize())]
    raw = osim.Storage(req["ik"])
    times = [raw.getStateVector(i).getTime() for i in range(raw.getSize())]
    times = [t for t in times if req["t0"] - 1e-9 <= t <= req["t1"] + 1e-9]
    state = model.initSystem()
    names = list(requested) if requested else all_muscles
    muscles = [muscle_set.get(m) for m in names]
    coords = [coord_set.get(c) for c in req["coordinates"]]

    def set_state(t):
        state.setTime(t)
        for i in range(coord_set.getSize()):
            c = coord_set.get(i)
            name = c.getName()
            if name in labels:
                sp = splines.get(name)
                c.setValue(state, sp.calcValue(osim.Vector(1, t)), False)
                c.setSpeedValue(state, sp.calcDerivative(osim.StdVectorInt([0]), osim.Vector(1, t)))
        model.assemble(state)
        model.realizeVelocity(state)

    length, speed, arm = [], [], []
    for t in times:
        set_state(t)
        length.append([m.getLength(state) for m in muscles])
        speed.append([m.getLengtheningSpeed(state) for m in muscles])
        arm.append([[m.computeMomentArm(state, c) for c in coords] for m in muscles])
    if not requested:  # the muscles that span a chosen coordinate
        span_tol = float(req.get("span_tol", 1e-3))
        keep = [j for j in range(len(names))
                if max(abs(a[j][k]) for a in arm for k in range(len(coords))) > span_tol]
        if not keep:
            fail(f"no muscle of model {req['model']} has a moment arm above {span_tol:g} m about "
                 f"the coordinates {req['coordinates']}; name muscles with --muscles")
        names = [names[j] for j in keep]
        muscles = [muscles[j] for j in keep]
        length = [[row[j] for j in keep] for row in length]
        speed = [[row[j] for j in keep] for row in speed]
        arm = [[row[j] for j in keep] for row in arm]

    # 3. Parameters.
    params = {
        "max_isometric_force": [m.getMaxIsometricForce() for m in muscles],
        "optimal_fiber_length": [m.getOptimalFiberLength() for m in muscles],
        "tendon_slack_length": [m.getTendonSlackLength() for m in muscles],
        "pennation_angle_at_optimal": [m.getPennationAngleAtOptimalFiberLength() for m in muscles],
        "max_contraction_velocity": [m.getMaxContractionVelocity() for m in muscles],
        "muscle_class": [m.getConcreteClassName() for m in muscles],
    }
    reply = {"time": times, "mtu_length": length, "mtu_velocity": speed, "moment_arm": arm,
             "parameters": params, "id_file": os.path.join(out_dir, "id.sto"),
             "opensim_version": osim.GetVersion() if hasattr(osim, "GetVersion") else "",
             "all_coordinates": all_coords, "muscles": names}
    if req.get("checks"):
        checks = req["checks"]
        reply["moment_arm_check"] = moment_arm_check(osim, model, state, set_state, times, coords,
                                                     muscles, arm, int(checks.get("fd_samples", 11)),
                                                     float(checks.get("fd_step", 1e-4)))
        reply["curve_checks"] = {m.getName(): curve_checks(osim, m) for m in muscles}
    bad = [k for k in ("mtu_length", "mtu_velocity") if any(not math.isfinite(v) for row in reply[k] for v in row)]
    if bad:
        fail(f"non-finite {bad} from model {req['model']}")
    with open(os.path.join(out_dir, "inputs.json"), "w") as fh:
        json.dump(reply, fh)
    return 0


def moment_arm_check(osim, model, state, set_state, times, coords, muscles, arm, n, h):
    """OpenSim moment arms beside central differences of muscle-tendon length."""
    idx = sorted({round(i * (len(times) - 1) / max(n - 1, 1)) for i in range(n)})
    out = {"time": [], "opensim": [], "finite_difference": [], "step": []}
    for i in idx:
        set_state(times[i])
        fd = [[0.0] * len(coords) for _ in muscles]
        steps = []
        for k, c in enumerate(coords):
            step = h if c.getMotionType() == osim.Coordinate.Rotational else h / 10.0
            steps.append(step)
            q = c.getValue(state)
            lengths = []
            for sign in (1.0, -1.0):
                c.setValue(state, q + sign * step, True)
                model.realizePosition(state)
                lengths.append([m.getLength(state) for m in muscles])
            c.setValue(state, q, True)
            for j in range(len(muscles)):
                fd[j][k] = -(lengths[0][j] - lengths[1][j]) / (2.0 * step)
        out["time"].append(times[i])
        out["opensim"].append(arm[i])
        out["finite_difference"].append(fd)
        out["step"].append(steps)
    return out


def curve_checks(osim, muscle):
    """Each curve of ``muscle`` checked over the range the solver needs (see module doc)."""
    here = os.path.dirname(os.path.abspath(__file__))
    sys.path.insert(0, os.path.join(here, os.pardir, "muscles"))
    from curve_checks import check_curve  # stdlib + numpy only

    cls = muscle.getConcreteClassName()
    millard = osim.Millard2012EquilibriumMuscle.safeDownCast(muscle)
    if millard is not None:
        strain = millard.getTendonForceLengthCurve().getStrainAtOneNormForce()
        curves = {"active_force_length": (millard.getActiveForceLengthCurve(), 0.4, 1.6, False),
                  "passive_force_length": (millard.getFiberForceLengthCurve(), 0.4, 1.6, True),
                  "force_velocity": (millard.getForceVelocityCurve(), -1.0, 1.0, True),
                  "tendon_force_length": (millard.getTendonForceLengthCurve(), 1.0 - 0.5 * strain,
                                          1.0 + 3.0 * strain, True)}
        results = []
        for name, (c, lo, hi, mono) in curves.items():
            results.append(check_curve(name, c.calcValue, lo, hi,
                                       d1=lambda x, c=c: c.calcDerivative(x, 1),
                                       d2=lambda x, c=c: c.calcDerivative(x, 2), monotone=mono))
        return {"class": cls, "source": "OpenSim curve objects, analytic derivatives",
                "curves": results}
    dgf = osim.DeGrooteFregly2016Muscle.safeDownCast(muscle)
    if dgf is not None:
        strain = dgf.get_tendon_strain_at_one_norm_force()
        curves = {"active_force_length": (dgf.calcActiveForceLengthMultiplier, 0.4, 1.6, False),
                  "passive_force_length": (dgf.calcPassiveForceMultiplier, 0.4, 1.6, True),
                  "force_velocity": (dgf.calcForceVelocityMultiplier, -1.0, 1.0, True),
                  "tendon_force_length": (dgf.calcTendonForceMultiplier, 1.0 - 0.5 * strain,
                                          1.0 + 3.0 * strain, True)}
        return {"class": cls, "source": "OpenSim calc* functions, derivatives by differences",
                "curves": [check_curve(name, f, lo, hi, monotone=mono)
                           for name, (f, lo, hi, mono) in curves.items()]}
    return {"class": cls, "source": f"{cls}: curves not exposed through the OpenSim API",
            "curves": []}


if __name__ == "__main__":
    sys.exit(main())
