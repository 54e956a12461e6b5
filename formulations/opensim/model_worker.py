"""Read an OpenSim model's skeleton and muscles, and evaluate its dynamics; run as a process.

opensim and casadi cannot share a Python process, so this file imports only opensim,
numpy and the standard library and is run by path:
``python model_worker.py < request.json > reply.json``.

Request (JSON on stdin)::

    {"model": "path.osim", "samples": N, "seed": S, "spread": 0.25,
     "stations": [["body", [x, y, z]], ...], "postures": [[q ...], ...]}

Reply (JSON on stdout):

- ``gravity``; ``bodies`` (name, mass, mass_center, inertia [Ixx Iyy Izz Ixy Ixz Iyz]);
  ``joints`` (name, class, parent and child body, the parent and child offset frames as
  4x4 transforms in their bodies, and for a CustomJoint its six transform axes: axis,
  function class and parameters, coordinate names); ``coordinates`` (name, range,
  default value, motion type); ``forces`` that are not muscles (class, numeric properties, the
  coordinate they act on); ``muscles`` (class, parameters, the bodies of the first and last path
  points, the passive force-length curve's points); ``wrap_objects`` (body, class,
  translation, rotation, dimensions).
- ``samples``: N random states (q = default + spread * range * U(-1, 1), clipped to the
  range; qd, qdd ~ N(0, 1)) drawn with ``seed`` (or q the given ``postures``), and at each: OpenSim's mass matrix
  (``SimbodyMatterSubsystem.calcM``), inverse dynamics (``InverseDynamicsSolver`` with every
  force's ``appliesForce`` off, so gravity only), each force on a coordinate's generalised
  force (``coordinate_forces``: its first record value), every muscle's path length
  (``Muscle.getLength``, wrapping included), each body's transform in ground and each
  requested station's location in ground.
"""

import json
import sys


def _transform(t):
    R, p = t.R(), t.p()
    return [[R.get(i, j) for j in range(3)] + [p.get(i)] for i in range(3)] + [[0.0, 0.0, 0.0, 1.0]]


def _vec(v, n=3):
    return [float(v.get(i)) for i in range(n)]


def _function(f, osim):
    cls = f.getConcreteClassName()
    if cls == "LinearFunction":
        lf = osim.LinearFunction.safeDownCast(f)
        return {"class": cls, "slope": lf.getSlope(), "intercept": lf.getIntercept()}
    if cls == "Constant":
        return {"class": cls, "value": osim.Constant.safeDownCast(f).getValue()}
    if cls == "SimmSpline":
        sp = osim.SimmSpline.safeDownCast(f)
        return {"class": cls, "x": [sp.getX(i) for i in range(sp.getSize())],
                "y": [sp.getY(i) for i in range(sp.getSize())]}
    if cls == "MultiplierFunction":
        mf = osim.MultiplierFunction.safeDownCast(f)
        return {"class": cls, "scale": mf.getScale(), "function": _function(mf.getFunction(), osim)}
    if cls == "PolynomialFunction":
        c = osim.PolynomialFunction.safeDownCast(f).getCoefficients()
        return {"class": cls, "coefficients": [c.get(i) for i in range(c.size())]}
    return {"class": cls}


def _function_samples(f, osim, lo, hi):
    """OpenSim's own values of ``f`` at 41 points over [lo, hi] widened by a fifth on each side
    (the range and beyond it), for the reader's check of its translation."""
    pad = 0.2 * (hi - lo) if hi > lo else 1.0
    xs = [lo - pad + (hi - lo + 2 * pad) * k / 40 for k in range(41)]
    return {"x": xs, "value": [f.calcValue(osim.Vector(1, x)) for x in xs]}


def _structure(model, osim):
    bodies = []
    for b in model.getBodySet():
        bodies.append({"name": b.getName(), "mass": b.getMass(), "mass_center": _vec(b.getMassCenter()),
                       "inertia": _vec(b.get_inertia(), 6)})
    joints = []
    for j in model.getJointSet():
        pf, cf = j.getParentFrame(), j.getChildFrame()
        entry = {"name": j.getName(), "class": j.getConcreteClassName(),
                 "parent": pf.findBaseFrame().getName(), "child": cf.findBaseFrame().getName(),
                 "parent_offset": _transform(pf.findTransformInBaseFrame()),
                 "child_offset": _transform(cf.findTransformInBaseFrame()),
                 "coordinates": [j.get_coordinates(i).getName() for i in range(j.numCoordinates())]}
        cj = osim.CustomJoint.safeDownCast(j)
        if cj is not None:
            st = cj.getSpatialTransform()
            axes = []
            for k in range(6):
                ta = st.getTransformAxis(k)
                names = ta.getCoordinateNamesInArray()
                coords = [names.getitem(i) for i in range(names.getSize())]
                axes.append({"axis": _vec(ta.getAxis()), "function": _function(ta.getFunction(), osim),
                             "coordinates": coords})
                if len(coords) == 1:
                    c = model.getCoordinateSet().get(coords[0])
                    axes[-1]["samples"] = _function_samples(ta.getFunction(), osim, c.getRangeMin(),
                                                            c.getRangeMax())
            entry["transform_axes"] = axes
        joints.append(entry)
    coords = [{"name": c.getName(), "range": [c.getRangeMin(), c.getRangeMax()],
               "default": c.getDefaultValue(), "locked": bool(c.get_locked()),
               "motion": str(c.getMotionType())} for c in model.getCoordinateSet()]
    couplers = []
    for con in model.getConstraintSet():
        entry = {"name": con.getName(), "class": con.getConcreteClassName(),
                 "enforced": bool(con.get_isEnforced()) if hasattr(con, "get_isEnforced") else True}
        ccc = osim.CoordinateCouplerConstraint.safeDownCast(con)
        if ccc is not None:
            names = ccc.getIndependentCoordinateNames()
            entry.update({"independent": [names.getitem(i) for i in range(names.getSize())],
                          "dependent": ccc.getDependentCoordinateName(),
                          "function": _function(ccc.getFunction(), osim)})
        couplers.append(entry)
    muscles = []
    for m in model.getMuscles():
        pts = m.getGeometryPath().getPathPointSet()
        entry = {"name": m.getName(), "class": m.getConcreteClassName(),
                 "max_isometric_force": m.getMaxIsometricForce(),
                 "optimal_fiber_length": m.getOptimalFiberLength(),
                 "tendon_slack_length": m.getTendonSlackLength(),
                 "pennation_angle": m.getPennationAngleAtOptimalFiberLength(),
                 "max_contraction_velocity": m.getMaxContractionVelocity(),
                 "origin_body": pts.get(0).getParentFrame().findBaseFrame().getName(),
                 "insertion_body": pts.get(pts.getSize() - 1).getParentFrame().findBaseFrame().getName()}
        for prop in ("activation1", "activation2"):
            if m.hasProperty(prop):
                entry[prop] = float(m.getPropertyByName(prop).toString())
        entry["properties"], entry["curves"] = _muscle_properties(m, osim)
        if m.hasProperty("passive_force_length_curve"):
            spline = osim.SimmSpline.safeDownCast(m.getPropertyByName("passive_force_length_curve").getValueAsObject())
            if spline is not None:
                entry["passive_force_length_x"] = [spline.getX(i) for i in range(spline.getSize())]
        muscles.append(entry)
    # the other forces with their numeric properties and the coordinate they act on (if any)
    forces = [{"name": f.getName(), "class": f.getConcreteClassName(), "applies": bool(f.get_appliesForce()),
               "properties": _property_values(f, osim),
               "coordinate": (f.getPropertyByName("coordinate").toString().strip("()").strip()  # "(q)" when optional
                              if f.hasProperty("coordinate") else None)}
              for f in model.getForceSet() if osim.Muscle.safeDownCast(f) is None]
    wraps = []
    for b in model.getBodySet():
        for w in b.getWrapObjectSet():
            def triple(name):
                return [float(v) for v in w.getPropertyByName(name).toString().strip("()").split()]
            wraps.append({"body": b.getName(), "name": w.getName(), "class": w.getConcreteClassName(),
                          "translation": triple("translation"), "rotation": triple("xyz_body_rotation"),
                          "dimensions": triple("dimensions") if w.hasProperty("dimensions") else []})
    return {"gravity": _vec(model.getGravity()), "bodies": bodies, "joints": joints,
            "coordinates": coords, "muscles": muscles, "wrap_objects": wraps, "constraints": couplers,
            "forces": forces}


def _property_values(obj, osim) -> dict:
    """An object's double and boolean properties as the file (or the class's defaults) gives
    them, at full precision; an optional property left empty is absent."""
    out = {}
    for i in range(obj.getNumProperties()):
        prop = obj.getPropertyByIndex(i)
        if prop.size() != 1:
            continue
        if prop.getTypeName() == "double":
            out[prop.getName()] = osim.PropertyHelper.getValueDouble(prop)
        elif prop.getTypeName() == "bool":
            out[prop.getName()] = bool(osim.PropertyHelper.getValueBool(prop))
    return out


#: The curve properties each muscle class has (their property names in the file).
_CURVES = ("ActiveForceLengthCurve", "ForceVelocityCurve", "FiberForceLengthCurve", "TendonForceLengthCurve")


def _muscle_properties(m, osim):
    """(the muscle's numeric and boolean properties, {curve: its properties}) as OpenSim reads
    them (defaults included; optional curve properties left out are absent)."""
    props = _property_values(m, osim)
    curves = {}
    for name in _CURVES:
        if m.hasProperty(name):
            curves[name] = _property_values(m.getPropertyByName(name).getValueAsObject(), osim)
    return props, curves


def _samples(model, osim, req, structure):
    import numpy as np

    postures = req.get("postures") or []
    n = len(postures) or int(req.get("samples", 0))
    if n <= 0:
        return []
    for f in model.getForceSet():
        f.set_appliesForce(False)  # inverse dynamics of the skeleton under gravity alone
    on_coordinate = [f for f in model.getForceSet()
                     if osim.Muscle.safeDownCast(f) is None and f.hasProperty("coordinate")]
    state = model.initSystem()
    coords = list(model.getCoordinateSet())
    nq = len(coords)
    rng = np.random.default_rng(int(req.get("seed", 0)))
    spread = float(req.get("spread", 0.25))
    lo = np.array([c["range"][0] for c in structure["coordinates"]])
    hi = np.array([c["range"][1] for c in structure["coordinates"]])
    q0 = np.array([c["default"] for c in structure["coordinates"]])
    locked = np.array([c["locked"] for c in structure["coordinates"]], bool)
    matter = model.getMatterSubsystem()
    solver = osim.InverseDynamicsSolver(model)
    stations = req.get("stations", [])
    # Simbody orders the mobilities by its own tree: each coordinate's speed found by setting
    # it alone
    ui, qi = [], []
    for c in coords:
        locked = c.getLocked(state)
        c.setLocked(state, False)  # a locked coordinate's value and speed cannot be set
        for i in range(state.getNU()):
            state.updU().set(i, 0.0)
        c.setSpeedValue(state, 1.0)
        ui.append(int(np.argmax(np.abs([state.getU().get(i) for i in range(state.getNU())]))))
        before = [state.getQ().get(i) for i in range(state.getNQ())]
        c.setValue(state, c.getValue(state) + 0.5, False)
        qi.append(int(np.argmax(np.abs(np.subtract([state.getQ().get(i) for i in range(state.getNQ())], before)))))
        c.setValue(state, c.getValue(state) - 0.5, False)
        c.setLocked(state, locked)

    def qdot_per_u():
        """N with qdot = N u in the coordinates' order (the identity where the speeds are the
        coordinates' rates; not for a FreeJoint's rotations, whose speeds are angular velocities)."""
        keep = [state.getU().get(i) for i in range(state.getNU())]
        N = np.zeros((nq, nq))
        for a in range(nq):
            for i in range(state.getNU()):
                state.updU().set(i, 0.0)
            state.updU().set(ui[a], 1.0)
            model.realizeVelocity(state)
            qdot = state.getQDot()
            N[:, a] = [qdot.get(qi[b]) for b in range(nq)]
        for i, v in enumerate(keep):
            state.updU().set(i, v)
        return N
    out = []
    for k in range(n):
        q = np.clip(q0 + spread * (hi - lo) * rng.uniform(-1, 1, nq), lo, hi)
        if postures:
            q = np.asarray(postures[k], float)
        q = np.where(locked, q0, q)  # a locked coordinate stays where the file locks it
        qd, qdd = rng.normal(size=nq), rng.normal(size=nq)
        for c, v, w in zip(coords, q, qd):
            c.setValue(state, float(v), False)
            c.setSpeedValue(state, float(w))
        if model.getConstraintSet().getSize():
            model.assemble(state)  # the coupled coordinates where their constraints put them
            q = np.array([c.getValue(state) for c in coords])
        N = qdot_per_u()
        model.realizeDynamics(state)
        Mu = osim.Matrix()
        matter.calcM(state, Mu)
        M = [[Mu.get(a, b) for b in ui] for a in ui]
        udot = osim.Vector(nq, 0.0)
        for i, v in zip(ui, qdd):
            udot.set(i, float(v))
        tau_u = solver.solve(state, udot)
        tau = [tau_u.get(i) for i in ui]
        bodies = {b.getName(): _transform(b.getTransformInGround(state)) for b in model.getBodySet()}
        where = []
        for body, point in stations:
            frame = model.getBodySet().get(body)
            loc = frame.findStationLocationInGround(state, osim.Vec3(*point))
            where.append(_vec(loc))
        out.append({"q": q.tolist(), "qd": qd.tolist(), "qdd": qdd.tolist(),
                    "mass_matrix": M, "inverse_dynamics": tau, "qdot_per_u": N.tolist(),
                    "muscle_lengths": [m.getLength(state) for m in model.getMuscles()],
                    # each force on a coordinate: its generalised force (its first record value)
                    "coordinate_forces": {f.getName(): f.getRecordValues(state).get(0) for f in on_coordinate},
                    "body_transforms": bodies, "stations": where})
    return out


def main() -> int:
    import os

    # the reply on the real stdout; OpenSim's own messages (a missing geometry file is a
    # warning: the dynamics do not need it) on stderr
    reply = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)
    import opensim as osim

    osim.Logger.removeFileSink()  # no opensim.log beside the caller
    osim.Logger.setLevelString("warn")
    req = json.load(sys.stdin)
    path = req["model"]
    if not os.path.isfile(path):
        print(f"MSKBENCH-ERROR: model file {path!r} does not exist", file=sys.stderr)
        return 2
    try:
        model = osim.Model(path)
        model.initSystem()
    except Exception as exc:  # OpenSim's own message names what it could not read
        print(f"MSKBENCH-ERROR: OpenSim could not load {path!r}: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    structure = _structure(model, osim)
    structure["samples"] = _samples(model, osim, req, structure)
    structure["opensim_version"] = osim.GetVersion() if hasattr(osim, "GetVersion") else osim.__version__
    json.dump(structure, reply)
    reply.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
