"""The native MuJoCo model's own converged solution: certified by step halving, keyed
without the method's integrator, and bounded in cost (an over-budget refinement is an
uncertified reference that says why, not an hour in the run's main process)."""

import math

import mujoco
import numpy as np

from mskbench.bench.sweeps import native_reference as nr
from mskbench.formulations import cached_form, get_problem


def test_certified_by_halving_and_independent_of_the_last_integrator_set():
    form = cached_form("chain_n4_m2", "mujoco", "native")
    sc = get_problem("chain_n4_m2").scenario("ramp_short")
    key = nr._key(form, sc, 1e-3)
    saved = form.model.opt.integrator
    form.model.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST  # as a method leaves it
    try:
        assert nr._key(form, sc, 1e-3) == key
    finally:
        form.model.opt.integrator = saved
    ref = nr.native_reference("chain_n4_m2", "ramp_short")
    assert ref.certified and ref.agreement_rad <= nr.TOLERANCE_RAD, ref.message
    assert ref.t[-1] == sc.duration and np.all(np.isfinite(ref.x))
    # The certified solution is the converged one: a run at twice the step is within the tolerance.
    assert "certified: native RK4" in ref.message


def test_refinement_over_budget_is_an_uncertified_reference(monkeypatch):
    monkeypatch.setattr(nr, "TOLERANCE_RAD", 1e-15)  # unreachable: every pair asks for a finer one
    ref = nr.native_reference("chain_n4_m2", "ramp_short", budget_s=0.5)
    assert not ref.certified and math.isfinite(ref.agreement_rad)
    assert "NOT certified" in ref.message and "beyond the 0.5 s budget" in ref.message
    assert len(ref.cpu_s) == 2  # the first pair only: the next would overrun
