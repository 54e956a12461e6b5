"""OpenSim inverse-dynamics pipeline; run as a separate process (opensim and casadi cannot
share one, see ``../shared/README.md``). Imports only opensim, numpy and the standard library.

``python opensim_id_worker.py < request.json`` with the request::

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
    missing = [m for m in req["muscles"] if m not in all_muscles]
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
    muscles = [muscle_set.get(m) for m in req["muscles"]]
    coords = [coord_set.get(c) for c in req["coordinates"]]
    length, speed, arm = [], [], []
    for t in times:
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
        length.append([m.getLength(state) for m in muscles])
        speed.append([m.getLengtheningSpeed(state) for m in muscles])
        arm.append([[m.computeMomentArm(state, c) for c in coords] for m in muscles])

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
             "all_coordinates": all_coords}
    bad = [k for k in ("mtu_length", "mtu_velocity") if any(not math.isfinite(v) for row in reply[k] for v in row)]
    if bad:
        fail(f"non-finite {bad} from model {req['model']}")
    with open(os.path.join(out_dir, "inputs.json"), "w") as fh:
        json.dump(reply, fh)
    return 0


if __name__ == "__main__":
    sys.exit(main())
