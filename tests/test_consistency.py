"""Dynamic consistency: a collocation solution's controls replayed through the model by a
certified forward simulation (two stiff solvers agreeing), against its own states."""

import numpy as np
import pytest
from mskbench.formulations.catalog import cached_form
from mskbench.formulations.collocation import CollocationSolver
from mskbench.formulations.ocp import kick_time_optimal as K
from mskbench.reference import ReferenceSettings
from mskbench.reference.consistency import interval_schedule, replay

#: Tight enough that the two solvers agree far below Hermite-Simpson's local error at 40
#: intervals (3e-5 deg; at the default 1e-7 they agree to 8e-5 deg).
TIGHT = ReferenceSettings(rtol=1e-10, atol=1e-10, tolerance_rad=1e-7, tolerance_rel=0.0)

#: The local error (one interval replayed from the solution's state) is O(h^(p+1)) for a
#: scheme of order p, so the median over the intervals falls by about 2^(p+1) when the mesh
#: halves. Measured here on the time-optimal kick, 20 -> 40 intervals (median, deg; the
#: solvers agreeing to 1e-7 deg): backward Euler 0.466 -> 0.157 (3.0x), trapezoidal 0.0629 ->
#: 0.00726 (8.7x), Hermite-Simpson 0.00109 -> 2.9e-5 (38x); not tested: midpoint 0.0163 ->
#: 0.00414 (3.9x) and LGR3 5.6e-5 -> 8.2e-6 (6.7x, its quadratic controls replayed as
#: piecewise linear). The bounds leave room for the optimum moving with the mesh.
MIN_FALL = {"backward_euler": 2.0, "trapezoidal": 5.0, "hermite_simpson": 16.0}


@pytest.fixture(scope="module")
def kick_forms():
    return cached_form("kick", "explicit"), cached_form("kick", "implicit")


def _solve(scheme, n):
    ocp = K.build("explicit")
    res = CollocationSolver(ocp, scheme, n).solve(K.linear_guess(ocp))
    assert res.success, res.message
    return res


@pytest.mark.parametrize("scheme", list(MIN_FALL))
def test_local_replay_error_falls_at_the_schemes_order(scheme, kick_forms):
    coarse, fine = (replay(_solve(scheme, n), *kick_forms, mode="local", settings=TIGHT) for n in (20, 40))
    for rp in (coarse, fine):
        assert rp.status == "ok" and rp.certified, rp.message
        assert rp.rotation_deg.shape == (rp.t.size - 1,) and np.all(rp.rotation_deg >= 0)
        assert rp.agreement_deg < 1e-3   # the solvers agree far below the errors measured
    assert coarse.t.size == 21 and fine.t.size == 41
    assert coarse.median_deg / fine.median_deg > MIN_FALL[scheme]
    assert fine.median_deg > 10 * fine.agreement_deg


def test_open_loop_replay_reports_its_departure_and_stops(kick_forms):
    """The open loop accumulates the local errors: at least the largest local one; a
    threshold below it is crossed (departure before the end) and a stop threshold ends the
    replay early, keeping the intervals replayed."""
    res = _solve("backward_euler", 20)
    local = replay(res, *kick_forms, mode="local")
    full = replay(res, *kick_forms, mode="open_loop", departure_deg=1e3, stop_deg=1e4)
    assert full.t.size == 21 and full.departure_s == pytest.approx(res.tf)
    assert full.max_deg >= 0.5 * local.max_deg
    stopped = replay(res, *kick_forms, mode="open_loop", departure_deg=0.5 * full.max_deg,
                     stop_deg=0.5 * full.max_deg)
    assert stopped.t.size < 21 and stopped.departure_s < res.tf and "stopped after interval" in stopped.message
    assert stopped.rotation_deg[-1] > 0.5 * full.max_deg


def test_replay_controls_are_the_schemes_own():
    """Backward Euler holds the control at the interval's end; trapezoidal is linear
    between its two nodes."""
    be = _solve("backward_euler", 10)
    sched = interval_schedule(be, 3)
    assert sched.times == (0.0,) and np.allclose(sched.values[0], np.clip(be.U[:, np.argmin(abs(be.tu - 4 * be.h))], 0, 1))
    tr = _solve("trapezoidal", 10)
    sched = interval_schedule(tr, 3)
    assert sched.times == pytest.approx((0.0, tr.h))


def test_bad_input_is_refused(kick_forms):
    res = _solve("backward_euler", 10)
    with pytest.raises(ValueError, match="mode must be one of"):
        replay(res, *kick_forms, mode="closed")
    gait = cached_form("single_mtu", "explicit")
    with pytest.raises(ValueError, match="states, the model"):
        replay(res, gait, None)
