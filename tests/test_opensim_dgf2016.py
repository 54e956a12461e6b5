"""Our opensim_dgf2016 curves against OpenSim 4.6's DeGrooteFregly2016Muscle, to 1e-10.

OpenSim runs in a subprocess (it cannot share a process with casadi).
"""

import numpy as np
import pytest

from mskbench.formulations.muscles import OPENSIM_DGF2016_CURVES as C
from mskbench.formulations.muscles import opensim_muscle
from mskbench.formulations.opensim.curves import opensim_curve_values



@pytest.mark.parametrize("strain", [0.049, 0.033])
def test_curves_match_opensim(strain):
    rng = np.random.default_rng(7)
    lM = np.concatenate([np.linspace(0.2, 1.8, 161), rng.uniform(0.3, 1.7, 100)])
    v = np.concatenate([np.linspace(-1, 1, 101), rng.uniform(-1, 1, 50)])
    fv = np.linspace(0.0, 1.79, 80)
    lT = np.linspace(0.99, 1.0 + 1.2 * strain, 90)
    ours = opensim_muscle("probe", 1500.0, 0.12, 0.25, 0.1, tendon_strain_at_one_norm_force=strain)
    reply = opensim_curve_values({
        "muscle": {"max_isometric_force": 1500.0, "optimal_fiber_length": 0.12,
                   "tendon_slack_length": 0.25, "pennation_angle_at_optimal": 0.1,
                   "tendon_strain_at_one_norm_force": strain},
        "fiber_length_norm": lM.tolist(), "fiber_velocity_norm": v.tolist(),
        "force_velocity_multiplier": fv.tolist(), "tendon_length_norm": lT.tolist()})
    pairs = {
        "active_force_length": (lM, C.active_force_length),
        "passive_force_length": (lM, C.passive_force_length),
        "force_velocity": (v, C.force_velocity),
        "force_velocity_inverse": (fv, C.force_velocity_inverse),
        "tendon_force_length": (lT, lambda x: C.tendon_force_length(x, ours.kT)),
    }
    worst = {}
    for key, (pts, f) in pairs.items():
        mine = np.array([float(f(float(p))) for p in pts])
        theirs = np.asarray(reply[key])
        worst[key] = float(np.max(np.abs(mine - theirs)))
        np.testing.assert_allclose(mine, theirs, rtol=0, atol=1e-10, err_msg=key)
    print("worst |ours - OpenSim|:", worst)


def test_opensim_constants_differ_from_published():
    from mskbench.formulations.muscles import DEGROOTE2016_CURVES as P
    # The point of having both: they are different curves (shared/README.md).
    assert float(C.active_force_length(1.0)) == pytest.approx(1.0, abs=1e-12)
    assert float(C.force_velocity(-1.0)) == pytest.approx(0.0, abs=1e-12)
    assert float(C.tendon_force_length(1.0)) == pytest.approx(0.0, abs=1e-15)
    assert float(C.passive_force_length(0.2)) == pytest.approx(0.0, abs=1e-15)
    assert abs(float(P.tendon_force_length(1.0)) - float(C.tendon_force_length(1.0))) > 1e-3
