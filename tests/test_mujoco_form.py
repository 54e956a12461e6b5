"""The MuJoCo form: the matched variant reproduces the certified reference, the native
variant's tendons and muscles are what they claim, instability comes from MuJoCo's
warnings, and bad MJCF input is named."""

import mujoco
import numpy as np
import pytest

from mskbench.bench.methods import METHODS, simulate
from mskbench.bench.sweeps import angle_errors_deg
from mskbench.formulations import cached_form, get_problem
from mskbench.formulations.mujoco.builtin import muscle_mapping
from mskbench.reference import certified_reference

MUJOCO_METHODS = [n for n, c in METHODS.items() if c.form_kind == "mujoco"]


@pytest.fixture(scope="module")
def kick_reference():
    p = get_problem("kick")
    return certified_reference(p.scenario(), explicit=cached_form("kick", "explicit"),
                               implicit=cached_form("kick", "implicit"))


@pytest.mark.parametrize("method", ["mujoco_euler", "mujoco_implicitfast", "mujoco_rk4"])
def test_matched_reproduces_the_reference_at_a_small_step(method, kick_reference):
    p = get_problem("kick")
    res = simulate(cached_form("kick", "mujoco", "matched"), method, p.scenario(), 2e-5)
    rms, _ = angle_errors_deg(res, kick_reference)
    print(f"kick matched {method} at 20 us: RMS {rms:.3g} deg")
    assert res.status == "ok" and rms < 0.01


def test_matched_error_is_first_order(kick_reference):
    """Every MuJoCo integrator advances actuator states by explicit Euler."""
    p = get_problem("kick")
    errs = [angle_errors_deg(simulate(cached_form("kick", "mujoco", "matched"), "mujoco_rk4",
                                      p.scenario(), h), kick_reference)[0] for h in (4e-4, 2e-4, 1e-4)]
    slope = np.polyfit(np.log([4e-4, 2e-4, 1e-4]), np.log(errs), 1)[0]
    assert 0.7 < slope < 1.3, errs


def test_instability_is_read_from_mujoco_warnings():
    p = get_problem("kick_compliant")
    res = simulate(cached_form("kick_compliant", "mujoco", "matched"), "mujoco_rk4", p.scenario(), 1e-2)
    assert res.status == "unstable" and np.all(np.isfinite(res.x))


def test_native_tendons_match_paths():
    # stiff_arm: straight-line paths become spatial tendons, exact.
    p = get_problem("stiff_arm")
    f = cached_form("stiff_arm", "mujoco", "native")
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = np.array([rng.uniform(lo, hi) for lo, hi in p.coordinate_bounds])
        f.data.qpos[:] = q
        mujoco.mj_forward(f.model, f.data)
        ours = np.asarray(p._length_function(q)).ravel()
        np.testing.assert_allclose(f.data.ten_length, ours, atol=1e-12)
    assert all(v["kind"].startswith("spatial") for v in f.path_fit.values())
    # kick: linear paths are exact fixed tendons, the others are measured fits.
    k = cached_form("kick", "mujoco", "native").path_fit
    assert k["muscle1"]["kind"].startswith("fixed (exact") and k["muscle1"]["rms_length_m"] == 0
    assert k["muscle4"]["kind"].startswith("fixed (least-squares") and 0 < k["muscle4"]["rms_length_m"] < 0.01


def test_native_muscle_gives_fmax_at_optimal_length():
    p = get_problem("single_mtu")
    f = cached_form("single_mtu", "mujoco", "native")
    m = p.actuators[0].muscle
    mp = muscle_mapping(m)
    # Find q where the rigid-tendon fiber is at optimal length: L = l_s + l_opt.
    q = (0.32 - (m.tendon_slack_length + m.optimal_fiber_length)) / 0.03
    f.data.qpos[:] = [q]
    f.data.qvel[:] = [0.0]
    f.data.act[:] = [1.0]
    mujoco.mj_forward(f.model, f.data)
    # Active force F_max plus MuJoCo's passive force at length 1 (zero).
    assert -f.data.actuator_force[0] == pytest.approx(mp["force"], rel=1e-9)


@pytest.mark.parametrize("name", ["kick", "kick_compliant", "single_mtu", "stiff_arm"])
@pytest.mark.parametrize("variant", ["matched", "native"])
def test_every_problem_builds_in_both_variants(name, variant):
    f = cached_form(name, "mujoco", variant)
    assert f.kind == "mujoco" and f.model.nv == get_problem(name).n_dof


def test_unknown_variant_rejected():
    from mskbench.formulations.mujoco.builtin import build_mujoco
    with pytest.raises(ValueError, match="valid variants: matched, native"):
        build_mujoco(get_problem("kick"), "exact")


def test_matched_form_mirrors_the_explicit_form_it_is_given():
    """A user's problem under a registered name gets its own dynamics, not the registered
    problem's (the MuJoCo form is built from the explicit form it is handed)."""
    from dataclasses import replace

    from mskbench.formulations.forms.builders import build_explicit
    from mskbench.formulations.mujoco.builtin import build_mujoco

    p = get_problem("single_mtu")
    m = p.actuators[0].muscle
    mine = replace(p, actuators=(replace(p.actuators[0], muscle=replace(m, max_isometric_force=3 * m.max_isometric_force)),))
    ex = build_explicit(mine)
    f = build_mujoco(mine, "matched", explicit=ex)
    x, u = np.array(p.scenario().initial_state), np.array([0.8])
    x[2] = 0.6  # active, so the force depends on F_max
    tau, msdot, bad = (np.asarray(v).ravel() for v in f.forces(x, u))
    np.testing.assert_allclose(tau, np.asarray(mine.joint_torque(x)).ravel(), rtol=1e-12)
    np.testing.assert_allclose(msdot, ex.state_derivative(x, u)[2:], rtol=1e-12)
    registered = cached_form("single_mtu", "mujoco", "matched").forces(x, u)[0]
    assert not np.allclose(tau, np.asarray(registered).ravel())
    with pytest.raises(ValueError, match="explicit= must be the explicit form of problem 'single_mtu'"):
        build_mujoco(mine, "matched", explicit=cached_form("kick", "explicit"))


def test_a_form_collected_with_its_callbacks_installed_leaves_mujoco_safe():
    """MuJoCo's callbacks are global: a form whose compiled callbacks are installed and which
    is then collected left MuJoCo calling into freed memory at the next model's steps (a
    segmentation fault of the whole process: an xdist worker crashed on it). The form now
    clears them as it goes. Run in a subprocess, since the failure kills the process."""
    import subprocess
    import sys

    code = """
import gc
import mujoco
from mskbench.formulations.catalog import build_form, get_problem
from mskbench.bench.methods.simulate import simulate
p = get_problem("kick")
form = build_form(p, "mujoco", "matched")
assert simulate(form, "mujoco_rk4", p.scenario(), 1e-3, backend="compiled").status == "ok"
del form
gc.collect()
m = mujoco.MjModel.from_xml_string("<mujoco><worldbody><body><joint type='hinge'/><geom size='0.1' mass='1'/>"
                                   "</body></worldbody></mujoco>")
d = mujoco.MjData(m)
for _ in range(10):
    mujoco.mj_step(m, d)
print("stepped")
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0 and "stepped" in out.stdout, (out.returncode, out.stderr[-2000:])
