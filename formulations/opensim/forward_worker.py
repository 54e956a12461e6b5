"""OpenSim's own forward simulation of a model file (the native OpenSim variant); run as a
process: ``python forward_worker.py < request.json > reply.json``.

opensim and casadi cannot share a Python process, so this file imports only opensim and the
standard library. The request::

    {"model": path, "hold": [coordinate, ...],            # locked at their defaults
     "coordinates": {name: value}, "speeds": {name: value},
     "muscles": {name: {"activation": a, "fiber_length": m or null}},
     "excitation": {muscle: [[t, ...], [value, ...]]},   # piecewise linear, held after
     "grid": [t0, t1, ...], "integrator": "RungeKuttaMerson", "accuracy": 1e-8,
     "max_cpu_s": 600, "own_steps": false}

Excitations reach each muscle through a PrescribedController of piecewise-linear functions;
the state starts where the request puts it (the coordinates it names set, the model assembled
so that coupler constraints hold), and OpenSim's Manager integrates with the integrator and
accuracy asked for, stopping at every grid time. The reply: ``t`` and, per grid time, every
coordinate's value (``coordinates``), every muscle's ``activation`` and ``fiber_length``
(with ``own_steps``: one integration to the last grid time, the states at the integrator's
own steps, so that an output grid does not limit its step sizes),
with ``cpu_s`` (process time of the integration), ``status`` ("ok", "failed" with
``message`` when OpenSim raises, "timeout" past ``max_cpu_s``) and ``opensim_version``.
"""

import json
import os
import sys
import time


def main() -> int:
    # the reply on the real stdout; OpenSim's messages on stderr
    reply = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)
    import opensim as osim

    osim.Logger.removeFileSink()
    osim.Logger.setLevelString("warn")
    req = json.load(sys.stdin)
    model = osim.Model(req["model"])
    coords = {c.getName(): c for c in model.getCoordinateSet()}
    for name in req.get("hold", []):
        coords[name].set_locked(True)
    def concrete(m):  # the muscle as its own class (setActivation, setFiberLength)
        for cls in ("Millard2012EquilibriumMuscle", "DeGrooteFregly2016Muscle", "Thelen2003Muscle"):
            c = getattr(osim, cls).safeDownCast(m)
            if c is not None:
                return c
        return m

    muscles = {m.getName(): concrete(m) for m in model.getMuscles()}
    ctrl = osim.PrescribedController()
    ctrl.setName("mskbench_excitations")
    for name, (times, values) in req["excitation"].items():
        f = osim.PiecewiseLinearFunction()
        for t, v in zip(times, values):
            f.addPoint(t, float(v))
        if len(times) == 1:
            f.addPoint(times[0] + 1.0, float(values[0]))
        ctrl.addActuator(muscles[name])
        ctrl.prescribeControlForActuator(name, f)
    model.addController(ctrl)
    state = model.initSystem()
    for name, value in req.get("coordinates", {}).items():
        if not coords[name].get_locked():
            coords[name].setValue(state, float(value), False)
    for name, value in req.get("speeds", {}).items():
        if not coords[name].get_locked():
            coords[name].setSpeedValue(state, float(value))
    model.assemble(state)
    for name, s in req.get("muscles", {}).items():
        m = muscles[name]
        m.setActivation(state, float(s["activation"]))
        if s.get("fiber_length") is not None:
            m.setFiberLength(state, float(s["fiber_length"]))
    method = getattr(osim.Manager, f"IntegratorMethod_{req.get('integrator', 'RungeKuttaMerson')}")
    manager = osim.Manager(model)
    manager.setIntegratorMethod(method)
    manager.setIntegratorAccuracy(float(req.get("accuracy", 1e-8)))
    state.setTime(float(req["grid"][0]))
    manager.initialize(state)
    out = {"t": [], "coordinates": {n: [] for n in coords}, "activation": {n: [] for n in muscles},
           "fiber_length": {n: [] for n in muscles}, "length": {n: [] for n in muscles},
           "tendon_force": {n: [] for n in muscles}, "status": "ok", "message": "",
           "opensim_version": osim.__version__}

    def record(s):
        out["t"].append(s.getTime())
        model.realizeVelocity(s)
        for n, c in coords.items():
            out["coordinates"][n].append(c.getValue(s))
        model.realizeDynamics(s)
        for n, m in muscles.items():
            out["activation"][n].append(m.getActivation(s))
            out["fiber_length"][n].append(m.getFiberLength(s))
            out["length"][n].append(m.getLength(s))
            out["tendon_force"][n].append(m.getTendonForce(s))

    limit = float(req.get("max_cpu_s", 600.0))
    start = time.process_time()
    if req.get("own_steps"):
        # one integration to the end, the states at the integrator's own steps (its step sizes
        # unconstrained by an output grid)
        try:
            state = manager.integrate(float(req["grid"][-1]))
        except Exception as exc:  # noqa: BLE001 - OpenSim's failure is the reply's result
            out.update(status="failed", message=f"{type(exc).__name__}: {' '.join(str(exc).split())[:400]}")
        out["cpu_s"] = time.process_time() - start
        table = manager.getStatesTable()
        labels = list(table.getColumnLabels())
        out["t"] = list(table.getIndependentColumn())

        def column(label):
            return list(table.getDependentColumnAtIndex(labels.index(label)).to_numpy())

        for n, c in coords.items():
            out["coordinates"][n] = column(c.getAbsolutePathString() + "/value")
        for n, m in muscles.items():
            out["activation"][n] = column(m.getAbsolutePathString() + "/activation")
            fl = m.getAbsolutePathString() + "/fiber_length"
            out["fiber_length"][n] = column(fl) if fl in labels else [m.getFiberLength(state)] * len(out["t"])
        json.dump(out, reply)
        return 0
    record(state)
    try:
        for t in req["grid"][1:]:
            state = manager.integrate(float(t))
            record(state)
            if time.process_time() - start > limit:
                out.update(status="timeout", message=f"stopped at t = {state.getTime():.4g} s after {limit:g} s of CPU")
                break
    except Exception as exc:  # noqa: BLE001 - OpenSim's failure (a diverged integration) is the reply's result
        out.update(status="failed", message=f"{type(exc).__name__}: {' '.join(str(exc).split())[:400]}")
    out["cpu_s"] = time.process_time() - start
    json.dump(out, reply)
    return 0


if __name__ == "__main__":
    sys.exit(main())
