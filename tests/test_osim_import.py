"""OpenSim models imported as written (issue 41): ``import_osim`` and ``mskbench import
MODEL.osim``. The imported muscles are checked against OpenSim's own Millard muscle with the
file's parameters at random states, the forms against each other, and models written here
to break the import are refused with the muscle and class named."""

from __future__ import annotations

import importlib.util
import subprocess
import sys

import casadi as ca
import numpy as np
import pytest
from conftest import DATA, needs_data, study_report

pytestmark = pytest.mark.skipif(importlib.util.find_spec("opensim") is None, reason="opensim not installed")
needs_models = needs_data("opensim-models")
TUG = DATA / "opensim-models" / "tug_of_war" / "Tug_of_War_Millard.osim"
GAIT10 = DATA / "opensim-models" / "gait10dof18musc" / "gait10dof18musc.osim"


def _write_model(path, muscle: str, **props):
    """A block on a slider pulled by one muscle of class ``muscle`` (OpenSim writes the file)."""
    script = f"""
import opensim as osim
osim.Logger.removeFileSink()
m = osim.Model()
b = osim.Body("block", 1.0, osim.Vec3(0), osim.Inertia(0.01))
m.addBody(b)
m.addJoint(osim.SliderJoint("slide", m.getGround(), b))
mus = osim.{muscle}("pull", 200.0, 0.1, 0.2, 0.0)
for k, v in {props!r}.items():
    getattr(mus, "set_" + k)(v)
mus.addNewPathPoint("origin", m.getGround(), osim.Vec3(-0.35, 0, 0))
mus.addNewPathPoint("insertion", b, osim.Vec3(0))
m.addForce(mus)
m.finalizeConnections()
m.printToXML({str(path)!r})
"""
    subprocess.run([sys.executable, "-c", script], check=True, capture_output=True, cwd=path.parent)
    return path


def _consistent(problem, rng):
    """The explicit form's derivative meets the implicit residual at a random state."""
    from mskbench.formulations.forms.builders import build_explicit, build_implicit

    ex, im = build_explicit(problem), build_implicit(problem)
    q = np.array([rng.uniform(*b) * 0.5 for b in problem.coordinate_bounds])
    x = np.asarray(problem.initial_state(q, activation=0.3), float)
    u = rng.uniform(0, 1, problem.n_muscles)
    xd = np.asarray(ex.rhs(x, u)).ravel()
    return float(np.max(np.abs(np.asarray(im.residual(x, xd, u)))))


@needs_models
def test_tug_of_war_imports_as_written_and_its_muscles_equal_opensims():
    """Tug_of_War: its slider kept (one translation to ground is no floating base), both
    Millard muscles with the file's parameters (its fibre strain 0.6, its curves' empty
    optional properties derived as OpenSim derives them); each muscle's fibre velocity and
    tendon force equal OpenSim's own muscle built from the same properties at random states,
    and the explicit form meets the implicit residual."""
    from mskbench.formulations.opensim.curves import opensim_curve_values
    from mskbench.formulations.opensim.skeleton import read_opensim_model
    from mskbench.formulations.osim_import.importer import import_osim

    p = import_osim(TUG, workers=1)
    assert p.n_dof == 1 and p.n_muscles == 2 and p.preparation == () and p.not_built == ()
    assert p.coupled.joint_names == ("block_tz",)
    reply = read_opensim_model(TUG)
    rng = np.random.default_rng(3)
    for entry, actuator in zip(reply["muscles"], p.actuators):
        m = actuator.muscle
        assert (m.max_isometric_force, m.optimal_fiber_length, m.tendon_slack_length) == (
            entry["max_isometric_force"], entry["optimal_fiber_length"], entry["tendon_slack_length"])
        assert dict(m.curves.fiber_force_length)["strain_at_one_norm_force"] == pytest.approx(0.6)
        props = {k: v for k, v in entry["properties"].items() if k in (
            "max_contraction_velocity", "fiber_damping", "activation_time_constant", "deactivation_time_constant",
            "minimum_activation", "maximum_pennation_angle", "ignore_tendon_compliance")}
        req = {"max_isometric_force": m.max_isometric_force, "optimal_fiber_length": m.optimal_fiber_length,
               "tendon_slack_length": m.tendon_slack_length, "pennation_angle_at_optimal": 0.0, **props,
               "curves": {k: v for k, v in zip(("active_force_length", "force_velocity", "fiber_force_length",
                                                 "tendon_force_length"),
                                                (entry["curves"][c] for c in ("ActiveForceLengthCurve",
                                                                              "ForceVelocityCurve",
                                                                              "FiberForceLengthCurve",
                                                                              "TendonForceLengthCurve")))}}
        n = 40
        S = np.column_stack([rng.uniform(0.02, 1, n), rng.uniform(0.5, 1.6, n), rng.uniform(0.01, 1, n),
                             0.1 * rng.uniform(0.5, 1.6, n) + 0.2 * rng.uniform(0.99, 1.06, n),
                             rng.uniform(-0.3, 0.3, n)])
        theirs = opensim_curve_values({"millard_muscle": req, "samples": S.tolist()})
        x, e, L, Ld = ca.SX.sym("x", 2), ca.SX.sym("e"), ca.SX.sym("L"), ca.SX.sym("Ld")
        f = ca.Function("f", [x, e, L, Ld], [ca.vertcat(*m.state_derivative([x[0], x[1]], e, L, Ld)),
                                             m.force([x[0], x[1]], L, Ld)])
        for k, (a, lm, u, length, speed) in enumerate(S):
            xd, force = f([a, lm], u, length, speed)
            assert float(xd[1]) * m.optimal_fiber_length == pytest.approx(
                theirs["fiber_length_derivative"][k], abs=1e-9 * m.optimal_fiber_length * 10)
            assert float(force) == pytest.approx(theirs["tendon_force"][k], abs=1e-10 * m.max_isometric_force)
    assert _consistent(p, rng) < 1e-9


@needs_models
def test_gait10dof18musc_imports_with_its_pelvis_welded_and_its_knee_splines():
    """gait10dof18musc: the planar pelvis (two translations to ground) welded with a statement,
    the rest kept (lumbar, hips, knees with their spline translations, ankles), its 18 Millard
    muscles, the paths fitted to OpenSim's; the forms agree."""
    from mskbench.formulations.osim_import.importer import import_osim

    p = import_osim(GAIT10)
    assert p.n_dof == 7 and p.n_muscles == 18 and p.n_states == 2 * 7 + 2 * 18
    assert any("floating base welded" in n and "pelvis_tx" in n for n in p.preparation)
    assert "pelvis_tx" not in p.coupled.joint_names and "knee_angle_r" in p.coupled.joint_names
    assert p.coupled.couplings  # the knees' spline translations
    assert max(f.rms_moment_arm_mm for f in p.path_fits) < 5.0
    assert _consistent(p, np.random.default_rng(1)) < 1e-8
    again = import_osim(GAIT10)
    assert again.fits_from_cache and again.path_fits == p.path_fits


def test_muscles_the_import_does_not_read_are_refused_naming_them(tmp_path):
    """A RigidTendonMuscle, a Millard muscle without its activation state and a Thelen muscle
    asked for a rigid tendon it does not have (OpenSim's own message): refused, naming the
    file, the muscle and its class or property."""
    from mskbench.formulations.osim_import.importer import OsimImportError, import_osim

    rigid = _write_model(tmp_path / "rigid.osim", "RigidTendonMuscle")
    with pytest.raises(OsimImportError, match=r"rigid.osim: muscle 'pull' is a RigidTendonMuscle, whose activation is "
                                              r"its control.*Millard2012EquilibriumMuscle, DeGrooteFregly2016Muscle, "
                                              r"Thelen2003Muscle"):
        import_osim(rigid)
    # not in OpenSim's Python API: a Thelen file with the class renamed (DAS3's 138 muscles are of it)
    schutte = tmp_path / "schutte.osim"
    thelen = _write_model(tmp_path / "thelen.osim", "Thelen2003Muscle")
    schutte.write_text(thelen.read_text().replace("Thelen2003Muscle", "Schutte1993Muscle_Deprecated"))
    with pytest.raises(OsimImportError, match=r"schutte.osim: muscle 'pull' is a Schutte1993Muscle_Deprecated, which "
                                              r"the import does not read"):
        import_osim(schutte)
    no_act = _write_model(tmp_path / "noact.osim", "Millard2012EquilibriumMuscle", ignore_activation_dynamics=True)
    with pytest.raises(OsimImportError, match="muscle 'pull': ignore_activation_dynamics is true"):
        import_osim(no_act)
    thelen_rigid = _write_model(tmp_path / "thelen_rigid.osim", "Thelen2003Muscle", ignore_tendon_compliance=True)
    with pytest.raises(ValueError, match="thelen_rigid.osim.*ignore_tendon_compliance flag is not currently"):
        import_osim(thelen_rigid)   # OpenSim's own refusal, passed on


def test_a_thelen_muscle_model_written_here_imports_with_its_properties(tmp_path):
    """A block pulled by one Thelen2003Muscle written by OpenSim with changed properties: the
    import reads every one as written (the muscle equals OpenSim's own, tests/test_thelen2003.py),
    and the explicit and implicit forms agree."""
    from mskbench.formulations.muscles.thelen2003 import ThelenMuscle
    from mskbench.formulations.osim_import.importer import import_osim

    path = _write_model(tmp_path / "thelen.osim", "Thelen2003Muscle", pennation_angle_at_optimal=0.15,
                        FmaxTendonStrain=0.05, Flen=1.6, KshapeActive=0.4, activation_time_constant=0.02)
    p = import_osim(path)
    (m,) = [a.muscle for a in p.actuators]
    assert isinstance(m, ThelenMuscle)
    assert (m.pennation_angle_at_optimal, m.fmax_tendon_strain, m.flen, m.kshape_active,
            m.activation_time_constant, m.min_control) == (0.15, 0.05, 1.6, 0.4, 0.02, 0.01)
    assert _consistent(p, np.random.default_rng(3)) < 1e-9


def test_a_millard_muscle_model_written_here_imports_and_simulates(tmp_path):
    """A block pulled by one Millard muscle written by OpenSim (no shared data): imported with
    its muscle's defaults (min_control 0.01 clamping the excitation, so the model has a rest),
    registered by ``mskbench import``, listed, simulated in the implicit form and in its
    MuJoCo form (a slider: no couplings to hold)."""
    import sqlite3

    path = _write_model(tmp_path / "pull.osim", "Millard2012EquilibriumMuscle", pennation_angle_at_optimal=0.2)
    def run(*args):
        return subprocess.run([sys.executable, "-m", "mskbench.bench.cli", *args], capture_output=True, text=True,
                              cwd=tmp_path)
    out = run("import", str(path))
    assert out.returncode == 0, out.stderr
    assert "registered as 'pull'" in out.stdout and "OpenSim's paths" in out.stdout
    listed = run("list")
    assert "pull" in listed.stdout and "OpenSim's muscles as written" in listed.stdout
    res = tmp_path / "res"
    sim = run("simulate", "--problem", "pull", "--method", "backward_euler", "--step", "0.001",
              "--scenario", "ramp_short", "--out", str(res))
    assert sim.returncode == 0, sim.stderr
    mj = run("simulate", "--problem", "pull", "--method", "mujoco_rk4", "--step", "0.001",
             "--scenario", "ramp_short", "--out", str(res))
    assert mj.returncode == 0, mj.stderr
    con = sqlite3.connect(res / "results.sqlite")
    statuses = dict(con.execute("SELECT method, status FROM results WHERE metric = 'max_stable_step_s'").fetchall())
    imported = con.execute("SELECT form, message FROM results WHERE case_id = 'pull/import'").fetchone()
    con.close()
    assert statuses == {"backward_euler": "ok", "mujoco_rk4": "ok"}, statuses   # a slider: its MuJoCo form is built
    assert imported[0] == "osim" and "imported from OpenSim" in imported[1]
    bad = run("import", str(path), "--muscle", "degroote2016")
    assert bad.returncode == 2 and "--muscle and --tendon apply to MJCF models" in bad.stderr
    missing = run("import", str(tmp_path / "nope.osim"))
    assert missing.returncode == 2 and "nope.osim" in missing.stderr and "Traceback" not in missing.stderr


@needs_models
def test_opensim_native_study_measures_the_model_form_error_and_opensims_integrators(tmp_path):
    """The native OpenSim variant on Tug_of_War (ramp_short): OpenSim's Manager certified by two
    accuracies agreeing, our forms' reference within 0.5 mm of it (the target; the slider's path
    surrogate is the model-form error's source), every integrator asked for a row with its
    error and time, a model without its file skipped with the reason; the report's section
    shows them."""
    from mskbench.bench.studies import OpenSimNativeStudy

    st = OpenSimNativeStudy(models=(("Tug_of_War_Millard", "opensim-models/tug_of_war/Tug_of_War_Millard.osim"),
                                    ("nowhere", "opensim-models/none.osim")),
                            scenario="ramp_short", integrators=("RungeKuttaMerson", "SemiExplicitEuler2"),
                            accuracies=(1e-3,))
    batches = list(st.run(data_dir=str(DATA), cache_dir=str(tmp_path / "refs"), log=lambda m: None))
    assert st.n_cases == 6 and len(batches) == 3 + 1  # the missing model: one skipped row, not three
    rows = {(r.case_id, r.metric): r for b, _ in batches for r in b}
    form = "Tug_of_War_Millard/ramp_short/opensim_native"
    assert rows[(form, "native_certified")].value == 1.0
    assert 0 < rows[(form, "rms_model_form_error_mm")].value < 0.5
    assert rows[(form, "rms_model_form_error_deg")].value is None  # no rotation in the model
    assert rows[(form, "muscle_model_max_N")].value < 1e-6   # our muscles equal OpenSim's along its trajectory
    for integ in ("RungeKuttaMerson", "SemiExplicitEuler2"):  # at their own steps (measured: 0.14, 0.006 mm)
        r = rows[(f"{form}/{integ}/acc=0.001", "rms_error_mm")]
        assert r.status == "ok" and 0 < r.value < 1.0
        assert rows[(f"{form}/{integ}/acc=0.001", "n_steps")].value > 10
    skipped = rows[("nowhere/ramp_short/opensim_native", "rms_model_form_error_deg")]
    assert skipped.status == "skipped" and "opensim-models/none.osim" in skipped.message
    html = study_report(batches, "study:opensim_native", tmp_path / "r.sqlite")
    assert "id='opensim-native'" in html and "SemiExplicitEuler2" in html and "model-form error" in html
