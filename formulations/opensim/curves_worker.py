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
"""

import json
import sys


def main() -> int:
    import opensim as osim

    # no opensim.log: OpenSim's tools change into the model's directory, and its default log
    # file would land there (a model directory may be read-only or under version control)
    osim.Logger.removeFileSink()

    req = json.load(sys.stdin)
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
    json.dump(out, sys.stdout)
    return 0


if __name__ == "__main__":
    sys.exit(main())
