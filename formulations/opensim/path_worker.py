"""OpenSim's own muscle path lengths and moment arms at postures, served line by line; run as
a process (opensim and casadi cannot share one):
``python path_worker.py`` with JSON lines on stdin and replies as JSON lines on stdout.

The first line opens the model::

    {"model": "path.osim", "coordinates": ["hip_flexion_r", ...], "step": 1e-6}

``coordinates`` are the independent coordinates the postures give, in their order; every
other coordinate keeps its default value, except a coordinate a CoordinateCouplerConstraint
sets, which is set by the constraint's function of its independent coordinate. The reply is
``{"muscles": [names], "opensim_version": ...}`` (or ``{"error": message}``). Each further line
``{"postures": [[q ...], ...]}`` is answered by ``{"lengths": [[L per muscle] per posture],
"moment_arms": [[[dL/dq per coordinate] per muscle] per posture]}``: each muscle's path length
(``Muscle.getLength``: wrapping, conditional and moving points included) and its derivatives by
central differences of OpenSim's lengths with ``step`` (rad or m; dL/dq, the negative of
OpenSim's moment arm convention; with ``"differentiate": [k ...]`` only about those
coordinates, 0 about the others); with ``"opensim_moment_arms": true`` also OpenSim's own
(``-Muscle.computeMomentArm``), for checking the differences. End of input ends the process.
"""

import json
import sys


def _couplers(model, osim, names):
    """(dependent Coordinate, independent Coordinate, Function) of each enforced coupler, in
    an order that sets a chain's first link first."""
    coords = model.getCoordinateSet()
    out = []
    for con in model.getConstraintSet():
        ccc = osim.CoordinateCouplerConstraint.safeDownCast(con)
        if ccc is None or (hasattr(con, "get_isEnforced") and not con.get_isEnforced()):
            continue
        ind = ccc.getIndependentCoordinateNames()
        out.append((coords.get(ccc.getDependentCoordinateName()), coords.get(ind.getitem(0)), ccc.getFunction()))
    # a dependent that is another's independent first
    deps = {d.getName() for d, _, _ in out}
    return sorted(out, key=lambda c: c[1].getName() in deps)


class _Paths:
    def __init__(self, model, osim, names, step):
        self.model, self.osim, self.step = model, osim, float(step)
        self.state = model.initSystem()
        cs = model.getCoordinateSet()
        missing = [n for n in names if not cs.contains(n)]
        if missing:
            raise ValueError(f"no coordinate(s) {missing} in the model")
        self.coords = [cs.get(n) for n in names]
        self.couplers = _couplers(model, osim, names)
        self.muscles = list(model.getMuscles())

    def _lengths(self, q):
        s = self.state
        for c, v in zip(self.coords, q):
            c.setValue(s, float(v), False)
        for dep, ind, f in self.couplers:
            dep.setValue(s, f.calcValue(self.osim.Vector(1, ind.getValue(s))), False)
        self.model.realizePosition(s)
        return [m.getLength(s) for m in self.muscles]

    def opensim_moment_arms(self, q):
        """-Muscle.computeMomentArm per muscle and coordinate (OpenSim's own, by its
        MomentArmSolver): the check of the differences."""
        self._lengths([float(v) for v in q])
        return [[-m.computeMomentArm(self.state, c) for c in self.coords] for m in self.muscles]

    def __call__(self, q, differentiate=None):
        q = [float(v) for v in q]
        L = self._lengths(q)
        R = []
        for k in range(len(q)):
            if differentiate is not None and k not in differentiate:
                R.append([0.0] * len(L))
                continue
            up, down = list(q), list(q)
            up[k] += self.step
            down[k] -= self.step
            Lu, Ld = self._lengths(up), self._lengths(down)
            R.append([(a - b) / (2 * self.step) for a, b in zip(Lu, Ld)])
        return L, [list(r) for r in zip(*R)] if R else [[] for _ in L]


def main() -> int:
    import os

    out = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)  # OpenSim's messages (a missing geometry file) on stderr, the replies apart
    import opensim as osim

    osim.Logger.removeFileSink()
    osim.Logger.setLevelString("warn")

    def say(obj):
        out.write(json.dumps(obj) + "\n")
        out.flush()

    first = sys.stdin.readline()
    try:
        req = json.loads(first)
        path = req["model"]
        if not os.path.isfile(path):
            raise ValueError(f"model file {path!r} does not exist")
        try:
            model = osim.Model(path)
        except Exception as exc:  # noqa: BLE001 - OpenSim's own message names what it could not read
            raise ValueError(f"OpenSim could not load {path!r}: {' '.join(str(exc).split())}") from None
        paths = _Paths(model, osim, req["coordinates"], req.get("step", 1e-6))
    except (ValueError, KeyError, RuntimeError) as exc:
        say({"error": str(exc)})
        return 2
    say({"muscles": [m.getName() for m in paths.muscles],
         "opensim_version": osim.GetVersion() if hasattr(osim, "GetVersion") else osim.__version__})
    for line in sys.stdin:
        if not line.strip():
            continue
        req = json.loads(line)
        diff = set(req["differentiate"]) if req.get("differentiate") is not None else None
        replies = [paths(q, diff) for q in req["postures"]]
        reply = {"lengths": [r[0] for r in replies], "moment_arms": [r[1] for r in replies]}
        if req.get("opensim_moment_arms"):
            reply["opensim_moment_arms"] = [paths.opensim_moment_arms(q) for q in req["postures"]]
        say(reply)
    return 0


if __name__ == "__main__":
    sys.exit(main())
