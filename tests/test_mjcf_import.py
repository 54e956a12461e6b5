"""MJCF import: bad files refused with the file and the fix named, path surrogates that
match MuJoCo's tendons on postures of our own choosing, the registry and its CLI."""

import json
import os
import re
import subprocess
import sys

import casadi as ca
import mujoco
import numpy as np
import pytest

from conftest import DATA, needs_data
from mskbench.formulations.mjcf_import import ImportOptions, MJCFImportError, import_mjcf
from mskbench.formulations.mjcf_import.fitting import JUMP_MM, path_jumps
from mskbench.formulations.mjcf_import.registry import registry_path
from mskbench.formulations.problems.chain import chain_mjcf

MUSCLE = ("<tendon><spatial name='t'><site site='o'/><site site='i'/></spatial></tendon>"
          "<actuator><muscle name='m' tendon='t' force='100'/></actuator>")


def _arm(joint="type='hinge' axis='0 1 0' range='-60 60'", actuator=MUSCLE, free_base=False):
    base = "<freejoint name='base'/>" if free_base else ""
    return (f"<mujoco><worldbody><body name='a'>{base}<inertial pos='0 0 -0.1' mass='1' "
            f"diaginertia='0.01 0.01 0.001'/><site name='o' pos='0.02 0 -0.05'/>"
            f"<body name='b' pos='0 0 -0.3'><joint name='j' {joint}/>"
            f"<inertial pos='0 0 -0.1' mass='1' diaginertia='0.01 0.01 0.001'/>"
            f"<site name='i' pos='0.02 0 -0.1'/></body></body></worldbody>{actuator}</mujoco>")


#: Three muscles whose length-range search fails (a damped joint, a short search): MuJoCo
#: stops at the first; the message names all three (issue 43).
LENGTHRANGE = """<mujoco><compiler><lengthrange inttotal='0.5' tolrange='0.001'/></compiler><worldbody>
<body name='a'><inertial pos='0 0 -0.1' mass='1' diaginertia='0.01 0.01 0.001'/>
<site name='o' pos='0.02 0 -0.05'/><site name='o2' pos='-0.02 0 -0.05'/><body name='b' pos='0 0 -0.3'>
<joint name='j' type='hinge' axis='0 1 0' range='-60 60' damping='50'/>
<inertial pos='0 0 -0.1' mass='1' diaginertia='0.01 0.01 0.001'/><site name='i' pos='0.02 0 -0.1'/>
<site name='i2' pos='-0.02 0 -0.1'/></body></body></worldbody><tendon><spatial name='t1'><site site='o'/>
<site site='i'/></spatial><spatial name='t2'><site site='o2'/><site site='i2'/></spatial><spatial name='t3'>
<site site='o'/><site site='i2'/></spatial></tendon><actuator><muscle name='SE' tendon='t1' force='100'/>
<muscle name='EE' tendon='t2' force='100'/><muscle name='BE' tendon='t3' force='100'/></actuator></mujoco>"""

BAD = {
    "missing": (None, "does not exist"),
    "directory": ("<dir>", "is a directory"),
    "empty": ("", "is empty"),
    "not_xml": ("<mujoco><worldbody>", "could not read it"),
    "ball": (_arm("type='ball'"), "ball joints"),
    "no_muscles": (_arm(actuator="<actuator><motor joint='j'/></actuator>"), "no <muscle> actuators"),
    "muscle_on_joint": (_arm(actuator="<actuator><muscle name='mj' joint='j'/></actuator>"),
                        "needs muscles on tendons"),
    "lengthrange": (LENGTHRANGE, "length range of actuators 'SE', 'EE', 'BE' did not converge"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_models_refused_naming_the_file(case, tmp_path):
    text, expected = BAD[case]
    path = tmp_path / f"{case}.xml"
    if text == "<dir>":
        path.mkdir()
    elif text is not None:
        path.write_text(text)
    with pytest.raises(MJCFImportError, match=expected) as err:
        import_mjcf(str(path), cache=False)
    assert str(path) in str(err.value)


def test_free_base_welded_or_refused(tmp_path):
    path = tmp_path / "floating.xml"
    path.write_text(_arm(free_base=True))
    with pytest.raises(MJCFImportError, match="free joint 'base'"):
        import_mjcf(str(path), ImportOptions(weld_free_joints=False), cache=False)
    p = import_mjcf(str(path), ImportOptions(test_postures=50), cache=False)
    assert p.n_dof == 1 and any("weld" in n for n in p.preparation), p.preparation


#: A floating pelvis (two slides and a hinge, as MyoConverter writes OpenSim's) whose joints
#: other elements name: a coupling of a patella slide to the pelvis tilt, a lock on a pelvis
#: slide, a motor and a sensor on pelvis joints (MyoConverter's Leg6Dof9Musc failed on the
#: first kind, issue 43).
PELVIS = """<mujoco><worldbody><body name='pelvis' pos='0 0 1'>
  <joint name='tx' type='slide' axis='1 0 0'/><joint name='ty' type='slide' axis='0 1 0'/>
  <joint name='tilt' type='hinge' axis='0 0 1'/>
  <inertial pos='0 0 0' mass='10' diaginertia='0.1 0.1 0.1'/><site name='o' pos='0.05 0 0'/>
  <body name='thigh' pos='0 -0.1 0'><joint name='hip' type='hinge' axis='0 0 1' range='-60 60'/>
    <inertial pos='0 -0.2 0' mass='5' diaginertia='0.05 0.05 0.005'/><site name='i' pos='0.05 -0.1 0'/>
    <body name='patella' pos='0 -0.4 0'><joint name='pat' type='slide' axis='1 0 0'/>
      <inertial pos='0 0 0' mass='0.1' diaginertia='1e-4 1e-4 1e-4'/></body></body></body></worldbody>
  <equality><joint name='couple' joint1='pat' joint2='tilt' polycoef='0.01 0.02 0 0 0'/>
    <joint name='lock' joint1='ty' polycoef='0 0 0 0 0'/></equality>
  <tendon><spatial name='t'><site site='o'/><site site='i'/></spatial></tendon>
  <actuator><muscle name='m' tendon='t' force='100'/><motor name='push' joint='tx'/></actuator>
  <sensor><jointpos name='tilt_angle' joint='tilt'/></sensor></mujoco>"""


def test_welding_a_base_rewrites_what_names_its_joints(tmp_path):
    """Issue 43: every element naming a welded joint is removed or rewritten, with a note:
    the patella held where its coupling puts it at the welded pose (10 mm), the lock, the
    motor and the sensor removed; the import then builds the forms."""
    path = tmp_path / "pelvis.xml"
    path.write_text(PELVIS)
    p = import_mjcf(str(path), ImportOptions(test_postures=50), cache=False)
    notes = " | ".join(p.preparation)
    for text in ("'couple': joint 'pat' coupled to 'tilt'", "'lock' removed", "'push' removed",
                 "'tilt_angle' removed"):
        assert text in notes, notes
    assert p.n_dof == 1  # the hip; the patella is held by its coupling
    model = p.mujoco_model()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    assert model.neq == 1 and model.eq_obj2id[0] == -1 and model.eq_data[0, 0] == pytest.approx(0.01)
    tendon = PELVIS.replace("<spatial name='t'>", "<fixed name='ft'><joint joint='tilt' coef='1'/></fixed>"
                            "<spatial name='t'>")
    path.write_text(tendon)
    with pytest.raises(MJCFImportError, match="fixed tendon 'ft' runs through joint.*'tilt'.*--no-weld"):
        import_mjcf(str(path), cache=False)


def _surrogate_errors(p, n=200, seed=12345):
    """Max |length| and |moment arm| errors (mm) of p's surrogates against MuJoCo's tendons
    at n random postures drawn here (a seed the fit never used)."""
    model = p.mujoco_model()
    data = mujoco.MjData(model)
    q = ca.SX.sym("q", p.n_dof)
    lengths = ca.vertcat(*[f.length(q) for f in p.path_fits])
    fn = ca.Function("paths", [q], [lengths, ca.jacobian(lengths, q)])
    lo, hi = np.array(p.coordinate_bounds).T
    rng = np.random.default_rng(seed)
    worst_len = worst_ma = 0.0
    for _ in range(n):
        qq = rng.uniform(lo, hi)
        data.qpos[list(p.qpos_index)] = qq
        mujoco.mj_forward(model, data)
        L, J = (np.asarray(v) for v in fn(qq))
        ten = np.asarray(p.tendon_ids)
        worst_len = max(worst_len, 1e3 * np.abs(L.ravel() - data.ten_length[ten]).max())
        dense = np.zeros((model.ntendon, model.nv))  # MuJoCo 4 keeps ten_J sparse
        mujoco.mju_sparse2dense(dense, data.ten_J, model.ten_J_rownnz, model.ten_J_rowadr, model.ten_J_colind)
        ten_J = dense[np.ix_(ten, list(p.qvel_index))]
        worst_ma = max(worst_ma, 1e3 * np.abs(J - ten_J).max())
    return worst_len, worst_ma


def test_chain_surrogates_match_mujoco_tendons():
    from mskbench.formulations import get_problem

    p = get_problem("chain_n4_m2")
    worst_len, worst_ma = _surrogate_errors(p)
    print(f"chain_n4_m2: worst length error {worst_len:.3g} mm, moment arm {worst_ma:.3g} mm")
    assert worst_len < 0.01 and worst_ma < 0.01
    recorded = max(f.max_moment_arm_mm for f in p.path_fits)  # the fit's own held-out figure
    assert 0 < recorded < 0.01


@needs_data("myo_sim", "elbow", "myoelbow_2dof6muscles.xml")
def test_myoelbow_surrogates_match_wrapping_tendons():
    """MyoSuite's elbow: tendons wrap over cylinders; the fit's recorded held-out errors
    hold on postures drawn here."""
    path = DATA / "myo_sim" / "elbow" / "myoelbow_2dof6muscles.xml"
    p = import_mjcf(str(path), name="myoelbow")
    worst_len, worst_ma = _surrogate_errors(p, n=100)
    recorded_ma = max(f.max_moment_arm_mm for f in p.path_fits)
    recorded_len = max(f.max_length_mm for f in p.path_fits)
    print(f"myoelbow: worst length {worst_len:.3g} mm (fit's held-out {recorded_len:.3g}), "
          f"moment arm {worst_ma:.3g} mm (fit's {recorded_ma:.3g})")
    assert worst_ma < 2.0 and worst_len < 0.5  # elbow moment arms are 10-50 mm (measured: 1.33, 0.10)
    assert worst_ma < 3 * recorded_ma + 0.05  # the recorded figure is what a user meets
    # its wrapping paths are continuous: no jump found (measured largest 2.8e-3 mm)
    assert all(0 <= f.max_jump_mm < JUMP_MM and not f.discontinuous for f in p.path_fits)


def test_path_jumps_finds_a_step_and_passes_a_smooth_path():
    """Two paths over two coordinates, one with a 4 mm step at q0 = 0.3: the step is found
    where it is, and the smooth path's figure stays three orders below the threshold."""
    def sample(q):
        smooth = 0.03 + 0.01 * np.sin(q[0]) + 0.005 * q[0] * q[1]
        lengths = np.array([smooth, smooth + 0.004 * (q[0] > 0.3)])
        R = np.array([0.01 * np.cos(q[0]) + 0.005 * q[1], 0.005 * q[0]])
        return lengths, np.vstack([R, R])

    bounds = [(-1.0, 1.0), (-0.5, 0.5)]
    (j0, _), (j1, at) = path_jumps(sample, bounds, [0, 1], np.random.default_rng(0))
    assert j0 < 1e-3 * JUMP_MM * 1e-3
    assert abs(j1 - 0.004) < 2e-4 and abs(at[0] - 0.3) < 0.02 * 2


def test_a_sharply_curving_path_is_not_a_jump():
    """Issue 43: a moment arm that turns from -20 to +20 mm within a milliradian (a wrap
    changing side, as Arm26's BIClong) leaves a trapezoid residual of about 0.4 mm between
    postures 2 % of a range apart; the length is continuous, and refined the residual
    vanishes, while a 0.2 mm step stays 0.2 mm however close the postures get."""
    def sample(q):
        kink = 0.03 + 0.02 * np.sqrt(1e-6 + (q[0] - 0.3) ** 2)
        step = 0.03 + 0.0002 * (q[0] > -0.4)
        R = np.array([[0.02 * (q[0] - 0.3) / np.sqrt(1e-6 + (q[0] - 0.3) ** 2), 0.0], [0.0, 0.0]])
        return np.array([kink, step]), R

    bounds = [(-1.0, 1.0), (-0.5, 0.5)]
    (j0, at0), (j1, at1) = path_jumps(sample, bounds, [0, 1], np.random.default_rng(0))
    assert j0 < 1e-3 * JUMP_MM * 1e-3, j0
    assert abs(j1 - 0.0002) < 1e-9 and abs(at1[0] + 0.4) < 1e-6


def _cli(*args, env):
    return subprocess.run([sys.executable, "-m", "mskbench.bench.cli", *args], capture_output=True, text=True,
                          env=env, timeout=600)


def test_import_cli_registers_lists_and_refuses(tmp_path):
    env = dict(os.environ, MSKBENCH_CACHE=str(tmp_path / "cache"))
    model = tmp_path / "my_chain.xml"
    model.write_text(chain_mjcf(2, 1))
    bad = _cli("import", str(tmp_path / "nope.xml"), env=env)
    assert bad.returncode == 2 and "nope.xml" in bad.stderr and "does not exist" in bad.stderr
    clash = _cli("import", str(model), "--name", "kick", env=env)
    assert clash.returncode == 2 and "taken by a built-in problem" in clash.stderr
    ok = _cli("import", str(model), "--name", "twolink", env=env)
    assert ok.returncode == 0, ok.stderr
    assert "registered as 'twolink'" in ok.stdout and "moment-arm RMS" in ok.stdout
    entry = json.loads(registry_path().read_text())["models"]["twolink"]
    assert entry["source"] == str(model) and entry["summary"]["n_muscles"] == 1
    listed = _cli("list", env=env)
    assert listed.returncode == 0 and "twolink" in listed.stdout
    sim = _cli("simulate", "--problem", "twolink", "--method", "rosenbrock1", "--step", "0.01",
               "--scenario", "ramp_short", "--out", str(tmp_path / "out"), env=env)
    assert sim.returncode == 0 and "ok" in sim.stdout, sim.stderr
    model.unlink()  # the registered file is gone: a clear message, exit 2
    gone = _cli("simulate", "--problem", "twolink", "--method", "rosenbrock1", "--step", "0.01",
                "--out", str(tmp_path / "never"), env=env)
    assert gone.returncode == 2 and "is gone" in gone.stderr and "mskbench import" in gone.stderr
    assert not (tmp_path / "never").exists()


def test_compiling_a_model_runs_no_callback_left_installed():
    """MuJoCo simulates a model with muscles while compiling it (their length ranges); a
    callback a form left installed must not run there: with our C callbacks and a form
    whose data were gone it crashed the test process."""
    from mskbench.formulations.mjcf_import.spec import compile_spec
    from mskbench.formulations.problems.chain import chain_mjcf

    calls = []
    mujoco.set_mjcb_passive(lambda m, d: calls.append(1))
    try:
        spec = mujoco.MjSpec.from_string(chain_mjcf(2, 1))
        model = compile_spec(spec)
    finally:
        mujoco.set_mjcb_passive(None)
    assert model.nu == 1 and not calls
    # The check can fail: a plain compile does run it (MuJoCo cannot even hand it the
    # model under construction and reports a Python error).
    mujoco.set_mjcb_passive(lambda m, d: calls.append(1))
    try:
        with pytest.raises(ValueError, match="Python exception"):
            mujoco.MjSpec.from_string(chain_mjcf(2, 1)).compile()
    finally:
        mujoco.set_mjcb_passive(None)


def test_matched_variant_starts_in_fiber_equilibrium_on_mujocos_lengths():
    """The matched variant's start: x0's posture and activations, each fiber in balance with
    its tendon on MuJoCo's exact length (not the surrogate's, x0's)."""
    from mskbench.formulations.catalog import build_form
    from mskbench.formulations.catalog import get_problem

    p = get_problem("chain_n2_m1")
    form = build_form(p, "mujoco", "matched")
    x0 = np.array(p.scenario(next(iter(p.scenarios))).initial_state, float)
    x = x0.copy()
    slices = p.muscle_state_slices()
    for sl in slices:
        x[sl.start + 1] *= 1.2  # fibers out of balance
    start = form.start_state(x)
    n = p.n_dof
    assert np.array_equal(start[:2 * n], x[:2 * n]) and all(start[sl.start] == x[sl.start] for sl in slices)
    form.set_state(start)
    mujoco.mj_kinematics(form.model, form.data)
    mujoco.mj_comPos(form.model, form.data)
    mujoco.mj_tendon(form.model, form.data)
    for act, sl, t in zip(p.actuators, slices, p.tendon_ids):
        r = float(act.muscle._equilibrium_function(start[sl.start], start[sl.start + 1], form.data.ten_length[t]))
        assert abs(r) < 1e-9
    # the surrogate is exact to ~1e-6 mm on the chain: the start is x0's fiber state
    assert np.allclose(form.start_state(x0), x0, rtol=0, atol=1e-6)


def test_coupling_give_is_measured_in_a_run_that_does_not_diverge(tmp_path):
    """Issue 43: Gait10dof18musc's native run diverges at the import's 1 ms, and the give was
    then read off the diverging run (3.7e6 mm). A run that diverges measures nothing and
    says where it diverged; the import takes the first step that does not diverge (the
    patella slide: at 0.1 s RK4 diverges, at 1 ms the coupling gives about a millimetre)."""
    from mskbench.formulations.catalog import build_form
    from mskbench.formulations.forms.default_scenarios import with_default_scenarios
    from mskbench.formulations.mjcf_import.spec import mujoco_warnings_kept
    from mskbench.formulations.mujoco.imported import coupling_give, describe_give, first_stable_give

    path = tmp_path / "pelvis.xml"
    path.write_text(PELVIS)
    p = with_default_scenarios(import_mjcf(str(path), ImportOptions(test_postures=50), cache=False))
    form, sc = build_form(p, "mujoco", "native"), p.scenario("ramp")
    with mujoco_warnings_kept() as warned:
        wild = coupling_give(form, sc, 0.1)
        give, step, diverged = first_stable_give(form, sc, (0.1, 1e-3))
    assert warned and set(wild) == {"diverged"} and 0 < wild["diverged"] < sc.duration, wild
    assert describe_give(wild).startswith("not measured: the native run diverged at t = ")
    assert step == 1e-3 and diverged == [(0.1, wild["diverged"])]
    v, joint, t = give["translation"]
    assert joint == "pat" and 0.1e-3 < v < 10e-3 and "give way by up to" in describe_give(give)


def test_import_and_simulate_say_how_far_soft_couplings_give(tmp_path):
    """Issue 43: a coupled model's native run differs from the forms also by MuJoCo's soft
    couplings; the import and the native reference measure how far the coupled joint gives
    way (the patella slide locked by its coupling: about a millimetre under the ramp), and
    say it, with the metric stored."""
    path = tmp_path / "pelvis.xml"
    path.write_text(PELVIS)
    env = dict(os.environ, MSKBENCH_CACHE=str(tmp_path / "cache"))
    proc = _cli("import", str(path), "--name", "pelvis_give", env=env)
    assert proc.returncode == 0, proc.stderr
    line = next(x for x in proc.stdout.splitlines() if x.strip().startswith("couplings:"))
    give = float(line.split("give way by up to ")[1].split(" mm")[0])
    assert 0.1 < give < 10 and "(pat at t =" in line, line
    out = tmp_path / "out"
    proc = _cli("simulate", "--problem", "pelvis_give", "--form", "mujoco", "--variant", "native", "--method",
                "mujoco_rk4", "--step", "0.001", "--out", str(out), env=env)
    assert proc.returncode == 0, proc.stderr
    assert "native_reference: coupled joints give way by up to" in proc.stdout, proc.stdout
    # and what the model-form error is made of: the coordinate, the time, both models' values
    assert re.search(r"model-form error largest at hip at t = [\d.]+ s: MuJoCo's model -?[\d.]+ deg, "
                     r"the forms -?[\d.]+ deg", proc.stdout), proc.stdout
    from mskbench.bench.results.store import ResultsStore

    with ResultsStore(out / "results.sqlite", readonly=True) as store:
        df = store.results(store.latest_run())
    rows = df[df["metric"] == "max_coupling_violation_mm"]
    assert len(rows) == 1 and 0.1 < rows["value"].iloc[0] < 10, df[df["kind"] == "native_reference"]
