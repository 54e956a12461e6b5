"""MuJoCo's own muscle model in the forms (issue 28): the curves against MuJoCo's engine
functions, exact derivatives, the matched variant equal to the native model, floating
bases welded or refused, and the import options."""

from __future__ import annotations

import re

import casadi as ca
import mujoco
import numpy as np
import pytest

from conftest import DATA, needs_data
from mskbench.formulations.catalog import build_form
from mskbench.formulations.mjcf_import.options import ImportOptions, MJCFImportError
from mskbench.formulations.mjcf_import.spec import floating_roots
from mskbench.formulations.mjcf_import.importer import import_mjcf
from mskbench.formulations.muscles.mujoco_muscle import MuJoCoMuscle
from mskbench.formulations.forms.default_scenarios import ScenarioError, with_default_scenarios


def _random_muscle(rng):
    r0 = rng.uniform(0.5, 0.9)
    lr0 = rng.uniform(0.05, 0.3)
    return MuJoCoMuscle(
        "m", rng.uniform(10, 1000), (r0, r0 + rng.uniform(0.1, 0.5)), (lr0, lr0 + rng.uniform(0.01, 0.2)),
        lmin=rng.uniform(0.3, 0.9), lmax=rng.uniform(1.1, 2.0), vmax=rng.uniform(0.5, 10),
        fpmax=rng.uniform(0, 2), fvmax=rng.uniform(1.05, 2), tau_activation=rng.uniform(0.005, 0.05),
        tau_deactivation=rng.uniform(0.02, 0.1), tausmooth=float(rng.choice([0.0, rng.uniform(0.01, 0.5)])),
        gear=float(rng.choice([1.0, rng.uniform(0.5, 2)])))


def test_curves_equal_mujocos_engine_functions():
    """Force and activation rate on 2000 random parameter sets and inputs (lengths beyond
    both ends of the curves, fast shortening and lengthening, activations and controls
    outside [0, 1]) against mju_muscleGain, mju_muscleBias and mju_muscleDynamics."""
    rng = np.random.default_rng(7)
    for _ in range(2000):
        m = _random_muscle(rng)
        lr0, lr1 = m.length_range
        length = rng.uniform(lr0 - 0.6 * (lr1 - lr0), lr1 + 0.6 * (lr1 - lr0)) / m.gear
        velocity = rng.uniform(-3, 3) * m.vmax * m.optimal_length / m.gear
        act, u = rng.uniform(-0.2, 1.2), rng.uniform(-0.2, 1.2)
        prm = np.array([*m.range, m.max_isometric_force, 1.0, m.lmin, m.lmax, m.vmax, m.fpmax, m.fvmax])
        lr = np.array(m.length_range)
        want = (act * mujoco.mju_muscleGain(m.gear * length, m.gear * velocity, lr, 1.0, prm)
                + mujoco.mju_muscleBias(m.gear * length, lr, 1.0, prm))
        got = float(m.actuator_force(act, length, velocity))
        assert got == pytest.approx(want, rel=1e-12, abs=1e-9)
        assert float(m.force([act], length, velocity)) == pytest.approx(-m.gear * want, rel=1e-12, abs=1e-9)
        want_dot = mujoco.mju_muscleDynamics(u, act, np.array([m.tau_activation, m.tau_deactivation, m.tausmooth]))
        assert float(m.activation_derivative(u, act)) == pytest.approx(want_dot, rel=1e-12, abs=1e-9)


def test_derivatives_are_exact():
    """CasADi's derivatives of the force and activation rate against central differences of
    the same functions, at points away from the curves' joins (where they are C1 only)."""
    rng = np.random.default_rng(3)
    a, L, V, u = (ca.SX.sym(n) for n in ("a", "L", "V", "u"))
    for _ in range(50):
        m = _random_muscle(rng)
        f = ca.Function("f", [a, L, V, u], [m.force([a], L, V), m.activation_derivative(u, a)])
        jac = ca.Function("j", [a, L, V, u], [ca.jacobian(ca.vertcat(*f(a, L, V, u)), ca.vertcat(a, L, V, u))])
        lr0, lr1 = m.length_range
        x = np.array([rng.uniform(0.05, 0.95), rng.uniform(lr0, lr1) / m.gear,
                      rng.uniform(-0.5, 0.1) * m.vmax * m.optimal_length / m.gear, rng.uniform(0, 1)])
        J = np.asarray(jac(*x))
        for k in range(4):
            h = 1e-7 * max(1.0, abs(x[k]))
            up, dn = x.copy(), x.copy()
            up[k] += h
            dn[k] -= h
            fd = (np.asarray(ca.vertcat(*f(*up))) - np.asarray(ca.vertcat(*f(*dn)))).ravel() / (2 * h)
            assert np.allclose(J[:, k], fd, rtol=1e-5, atol=1e-6 * (1 + np.abs(fd).max())), (k, J[:, k], fd)


def test_bad_parameters_named():
    with pytest.raises(ValueError, match="length_range"):
        MuJoCoMuscle("bad", 100.0, (0.75, 1.05), (0.3, 0.3))
    with pytest.raises(ValueError, match="lmin"):
        MuJoCoMuscle("bad", 100.0, (0.75, 1.05), (0.2, 0.3), lmin=1.2)
    with pytest.raises(ValueError, match="rigid tendons"):
        ImportOptions(muscle="mujoco", tendon="compliant")
    with pytest.raises(ValueError, match="ImportOptions.muscle"):
        ImportOptions(muscle="hill")
    assert ImportOptions().tendon == "rigid" and ImportOptions(muscle="degroote2016").tendon == "compliant"


#: A hinge arm with two muscles, MyoSuite-style controls (ctrlrange from 0.001) and a smooth
#: activation switch on one: written here to break what a MuJoCo user's file may hold.
ARM = """<mujoco model="arm">
  <option timestep="0.001"/>
  <worldbody>
    <site name="o1" pos="0.05 0 0.02"/><site name="o2" pos="-0.05 0 0.02"/>
    <body name="forearm">
      <joint name="elbow" type="hinge" axis="0 1 0" range="-70 70" limited="true" damping="0.1"/>
      <geom type="capsule" fromto="0 0 0 0 0 -0.3" size="0.03" mass="1"/>
      <site name="i1" pos="0.02 0 -0.1"/><site name="i2" pos="-0.02 0 -0.1"/>
    </body>
  </worldbody>
  <tendon>
    <spatial name="t1"><site site="o1"/><site site="i1"/></spatial>
    <spatial name="t2"><site site="o2"/><site site="i2"/></spatial>
  </tendon>
  <actuator>
    <muscle name="flexor" tendon="t1" force="200" ctrllimited="true" ctrlrange="0.001 1"/>
    <muscle name="extensor" tendon="t2" force="150" tausmooth="0.2" fpmax="1.5" lmax="1.5"/>
  </actuator>
</mujoco>"""


@pytest.fixture(scope="module")
def arm(tmp_path_factory):
    path = tmp_path_factory.mktemp("arm") / "arm.xml"
    path.write_text(ARM)
    return with_default_scenarios(import_mjcf(str(path), ImportOptions(test_postures=60), cache=False))


def _run(form, scenario, step):
    from mskbench.bench.methods import simulate

    r = simulate(form, "mujoco_rk4", scenario, step, output_step=1e-3)
    assert r.status == "ok", r.message
    return r


def test_matched_equals_native_and_forms_follow_it(arm):
    """On MuJoCo's exact tendons our muscle is MuJoCo's: the matched variant equals the
    native model to round-off; the forms (explicit RK4 at a small step) follow it to the
    path surrogates' error plus the integrators' (MuJoCo's RK4 advances activations by
    explicit Euler: 0.013 deg here at 1e-4 s)."""
    from mskbench.bench.methods import simulate

    sc = arm.scenario("ramp_short")
    native = _run(build_form(arm, "mujoco", "native"), sc, 1e-4)
    matched = _run(build_form(arm, "mujoco", "matched"), sc, 1e-4)
    assert np.degrees(np.abs(native.x[:, :1] - matched.x[:, :1])).max() < 1e-6
    forms = simulate(build_form(arm, "explicit"), "rk4", sc, 1e-4, output_step=1e-3)
    assert forms.status == "ok" and forms.t.size == native.t.size
    gap = np.degrees(np.abs(forms.x[:, 0] - native.x[:, 0])).max()
    assert gap < 0.05, gap
    moved = np.degrees(np.ptp(native.x[:, 0]))
    assert moved > 1.0, moved  # the test moves the arm


@pytest.mark.parametrize("backend", ["compiled", "vm"])
def test_rosenbrock_exact_u_steps_across_the_hard_activation_switch(arm, backend):
    """The flexor switches its activation time constant where u = act (tausmooth = 0): a
    Rosenbrock-1 step starting there with the excitation switched off extrapolates df/du of
    the activation branch (paper 000 eq. 16's tangent) and deactivates it up to 12 times
    too fast; linearised at the step's end excitation it steps as backward Euler does
    (Newton on the true function), and the linearized midpoint rule is second order across
    it. Against explicit RK4 at 0.1 ms on the explicit form."""
    from mskbench.bench.methods import simulate

    sc = arm.scenario("ramp_short")
    ref = simulate(build_form(arm, "explicit"), "rk4", sc, 1e-4, output_step=1e-3)
    implicit = build_form(arm, "implicit")
    for h in (1e-3, 1e-2):
        rms = {}
        for method in ("rosenbrock1", "rosenbrock1_exact_u", "backward_euler", "linearized_midpoint"):
            r = simulate(implicit, method, sc, h, output_step=1e-3 if h <= 1e-3 else h, backend=backend)
            assert r.status == "ok", r.message
            k = np.searchsorted(ref.t, r.t - 1e-9)
            rms[method] = float(np.sqrt(np.mean(np.degrees(r.x[:, 0] - ref.x[k, 0]) ** 2)))
        # measured: 1 ms 0.42 / 0.043 / 0.040 / 0.00035 deg, 10 ms 2.5 / 0.70 / 0.50 / 0.031
        assert rms["rosenbrock1_exact_u"] < rms["rosenbrock1"] / 3, rms
        assert rms["rosenbrock1_exact_u"] < 1.5 * rms["backward_euler"], rms
        # second order at the same cost (one Jacobian, one solve), u at the step's middle
        assert rms["linearized_midpoint"] < rms["backward_euler"] / 5, rms


FLOAT = """<mujoco model="float2d">
  <worldbody>
    <body name="dummy">
      <inertial pos="0 0 0" mass="1e-7" diaginertia="1e-9 1e-9 1e-9"/>
      <joint name="pelvis_tx" type="slide" axis="1 0 0" range="-5 5" limited="true"/>
      <body name="pelvis" pos="0 0 1">
        <joint name="pelvis_ty" type="slide" axis="0 0 1" range="-1 2" limited="true"/>
        <joint name="pelvis_tilt" type="hinge" axis="0 1 0" range="-90 90" limited="true"/>
        <geom type="capsule" size="0.1 0.15" mass="10"/>
        <site name="a" pos="0.05 0 0"/><site name="b" pos="-0.05 0 0"/>
        <body name="thigh" pos="0 0 -0.1">
          <joint name="hip" type="hinge" axis="0 1 0" range="-85 85" limited="true"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.4" size="0.05" mass="5"/>
          <site name="c" pos="0.05 0 -0.15"/><site name="d" pos="-0.05 0 -0.15"/>
        </body>
      </body>
    </body>
  </worldbody>
  <tendon>
    <spatial name="f"><site site="a"/><site site="c"/></spatial>
    <spatial name="e"><site site="b"/><site site="d"/></spatial>
  </tendon>
  <actuator><muscle name="flex" tendon="f" force="500"/><muscle name="ext" tendon="e" force="500"/></actuator>
</mujoco>"""


def test_opensim_style_floating_base_welded_or_refused_at_its_limits(tmp_path):
    """Slide + slide + hinge on the root (through a massless body) is a floating base:
    welded by default (named); kept with --no-weld, the body falls onto its joint-limit
    springs and the scenarios refuse it, naming the coordinate in mm."""
    path = tmp_path / "float2d.xml"
    path.write_text(FLOAT)
    p = import_mjcf(str(path), ImportOptions(test_postures=50), cache=False)
    assert p.coordinate_names == ("hip",)
    assert any("floating base of body 'pelvis' welded" in n and "2 translations, 1 rotations" in n
               for n in p.preparation), p.preparation
    kept = import_mjcf(str(path), ImportOptions(test_postures=50, weld_free_joints=False), cache=False)
    assert kept.coordinate_kinds == ("translation", "translation", "rotation", "rotation")
    with pytest.raises(ScenarioError, match=r"pelvis_ty at -10\d\d(\.\d+)? mm \(its lower limit -1000 mm\)"):
        with_default_scenarios(kept)


def test_a_block_on_one_slide_and_a_cart_are_not_floating():
    spec = mujoco.MjSpec.from_string("""<mujoco><worldbody>
      <body name="block"><joint name="s" type="slide"/><geom size=".1"/></body>
      <body name="cart"><joint name="c" type="slide"/><geom size=".1"/>
        <body name="pole"><joint name="h" type="hinge"/><geom size=".1"/></body></body>
      <body name="ball"><freejoint name="fj"/><geom size=".1"/></body>
    </worldbody></mujoco>""")
    roots = floating_roots(spec)
    assert [(r.body, r.joints) for r in roots] == [("ball", ("fj",))]


def test_no_weld_refuses_a_free_joint(tmp_path):
    path = tmp_path / "free.xml"
    path.write_text(FLOAT.replace('<joint name="pelvis_tx" type="slide" axis="1 0 0" range="-5 5" limited="true"/>',
                                  '<freejoint name="root"/>'))
    with pytest.raises(MJCFImportError, match="free joint 'root'"):
        import_mjcf(str(path), ImportOptions(weld_free_joints=False), cache=False)


@needs_data("myoconverter", "Arm26")
def test_arm26_forms_follow_mujocos_own_model():
    """MyoConverter's Arm26 (37 wrapping objects): matched = native to 1e-6 deg, and the
    forms' certified reference near the native model (measured with native RK4 at 1e-4 s:
    0.55 deg RMS over ramp_short, 0.47 over the 4 s ramp, issue 28's target being 0.5
    there): the difference is the path surrogates'."""
    from mskbench.reference.certified import certified_reference

    p = with_default_scenarios(import_mjcf(str(DATA / "myoconverter" / "Arm26" / "arm26_cvt3_mj4.xml")))
    sc = p.scenario("ramp_short")
    native = _run(build_form(p, "mujoco", "native"), sc, 1e-4)
    matched = _run(build_form(p, "mujoco", "matched"), sc, 1e-4)
    assert np.degrees(np.abs(native.x[:, :2] - matched.x[:, :2])).max() < 1e-6
    ref = certified_reference(sc, explicit=build_form(p, "explicit"), implicit=build_form(p, "implicit"))
    assert ref.certified, ref.message
    e = np.degrees(native.x[:, :2] - ref(native.t)[:, :2])
    assert np.sqrt(np.mean(e ** 2)) < 0.6


BLOCK = """<mujoco model="block">
  <worldbody>
    <site name="left" pos="-0.3 0 0"/><site name="right" pos="0.3 0 0"/>
    <body name="block">
      <joint name="block_x" type="slide" axis="1 0 0" range="-0.1 0.1" limited="true" damping="5"/>
      <geom type="box" size="0.02 0.02 0.02" mass="2"/>
      <site name="bl" pos="-0.02 0 0"/><site name="br" pos="0.02 0 0"/>
    </body>
  </worldbody>
  <tendon>
    <spatial name="tl"><site site="left"/><site site="bl"/></spatial>
    <spatial name="tr"><site site="right"/><site site="br"/></spatial>
  </tendon>
  <actuator>
    <muscle name="pull_left" tendon="tl" force="100"/><muscle name="pull_right" tendon="tr" force="60"/>
  </actuator>
</mujoco>"""


def test_a_slide_is_measured_in_mm_and_a_file_reuses_its_import(tmp_path):
    """A block on a slide: `simulate --problem FILE.xml` uses the registered import with its
    options (not the defaults), and reports the slide's error in mm, never as degrees; a
    compliant tendon on MuJoCo's muscles is refused naming the fix."""
    import subprocess
    import sys

    path = tmp_path / "block.xml"
    path.write_text(BLOCK)
    env = dict(__import__("os").environ, MSKBENCH_CACHE=str(tmp_path / "cache"))

    def cli(*args):
        return subprocess.run([sys.executable, "-m", "mskbench.bench.cli", *args], capture_output=True, text=True,
                              env=env, timeout=600)

    bad = cli("import", str(path), "--tendon", "compliant")
    assert bad.returncode == 2 and "--muscle degroote2016" in bad.stderr, bad.stderr
    done = cli("import", str(path), "--muscle", "degroote2016", "--tendon", "rigid")
    assert done.returncode == 0, done.stderr
    run = cli("simulate", "--problem", str(path), "--method", "rk4", "--step", "0.001",
              "--scenario", "ramp_short", "--out", str(tmp_path / "out"))
    assert run.returncode == 0, run.stderr
    assert "using the registered import 'block'" in run.stdout and "muscle=degroote2016" in run.stdout, run.stdout
    line = next(s for s in run.stdout.splitlines() if s.startswith("block/"))
    assert re.search(r": ok, translation error [0-9.e+-]+ mm RMS", line) and "deg" not in line, line
    import sqlite3

    con = sqlite3.connect(tmp_path / "out" / "results.sqlite")
    units = dict(con.execute("SELECT metric, unit FROM results WHERE problem = 'block' AND metric LIKE '%error%' "
                             "OR metric LIKE 'ref_agreement%'").fetchall())
    messages = [m for (m,) in con.execute("SELECT message FROM results WHERE kind = 'reference'")]
    con.close()
    assert units.get("rms_translation_error_mm") == "mm" and units.get("ref_agreement_mm") == "mm", units
    assert not any(m.endswith("_deg") for m in units), units  # no slide shown as degrees
    assert messages and all(" mm" in m and " deg" not in m for m in messages), messages


def test_length_range_failure_names_the_actuator_and_the_fix(tmp_path):
    """A muscle on an unlimited slide: MuJoCo's length-range search cannot converge; the
    import names the muscle (not "actuator 0") and says how to give the range."""
    path = tmp_path / "unbounded.xml"
    path.write_text('<mujoco><worldbody><body><joint name="j" type="slide" axis="1 0 0"/><geom size=".1" '
                    'mass="1"/></body></worldbody><tendon><fixed name="t"><joint joint="j" coef="1"/></fixed>'
                    '</tendon><actuator><muscle name="bic" tendon="t"/></actuator></mujoco>')
    with pytest.raises(MJCFImportError, match=r"actuator 'bic' did not converge.*lengthrange=.*useexisting"):
        import_mjcf(str(path), cache=False)


@needs_data("myoconverter", "Arm26")
def test_arm26_fits_warned_at_the_range_edges():
    """At the corners of Arm26's ranges the biceps' surrogates are off by up to 17 % of the
    moment arm (8.4 of 49 mm for BICshort, issue 28); the import warns of both, with the
    fix, though their RMS inside the ranges is under 2 mm."""
    p = import_mjcf(str(DATA / "myoconverter" / "Arm26" / "arm26_cvt3_mj4.xml"))
    fits = {f.muscle: f for f in p.path_fits}
    assert fits["BICshort"].edge_moment_arm_share > 0.1 and fits["BICshort"].rms_moment_arm_mm < 2
    warned = [w for w in p.warnings if w.startswith("path fit of")]
    assert any("BICshort" in w and "narrow the ranges" in w for w in warned), p.warnings
    assert not any("TRIlat" in w for w in warned)


def _myo_sim_installed() -> bool:
    import importlib.util

    return importlib.util.find_spec("myo_sim") is not None


@pytest.mark.skipif(not _myo_sim_installed(), reason="needs the myo-sim package (pip install --no-deps myo-sim)")
def test_myosuite_models_by_name_from_an_installed_myo_sim(monkeypatch, tmp_path):
    """Without --data, MyoSuite's models come from the myo-sim package: the elbow as its
    static XML, the hand composed with MjSpec and written once into the cache."""
    from mskbench.formulations.problems.myosuite import myo_sim_path, myosuite_path

    monkeypatch.delenv("MSKBENCH_DATA", raising=False)
    monkeypatch.setenv("MSKBENCH_CACHE", str(tmp_path / "cache"))
    elbow = myosuite_path("myoelbow")
    assert elbow.endswith("myoelbow_2dof6muscles.xml")
    hand = myosuite_path("myohand")
    assert hand.startswith(str(tmp_path / "cache")) and myo_sim_path("myohand") == hand
    m = mujoco.MjModel.from_xml_path(hand)
    assert (m.nq, m.nu) == (23, 39)
    p = import_mjcf(elbow, ImportOptions(test_postures=60), cache=False)
    assert p.n_dof == 2 and p.n_muscles == 6


def test_a_long_compile_says_so_while_it_runs(tmp_path, monkeypatch, capsys):
    """A compile running past PROGRESS_S prints where it is (large models' kernels take
    20-30 s and printed nothing until done); the library is built all the same."""
    from mskbench.formulations.kernels import compiler

    monkeypatch.setattr(compiler, "PROGRESS_S", 0.001)  # cc takes longer than that to start
    built = compiler.build_library("progress-check", {"a.c": "int f(void) { return 1; }\n"}, directory=tmp_path)
    assert built.path.exists() and not built.from_cache
    assert "mskbench: compiling progress-check (0 kB of C): " in capsys.readouterr().err
