"""The OpenSim import's other forces (formulations/osim_import/forces.py): CoordinateLimitForce
and SpringGeneralizedForce on rotational and translational coordinates equal OpenSim's own
generalised forces at random states; a force on a held coordinate moves nothing and says so;
actuators and other classes are listed as not built; and with the forces in, our forms'
forward simulation meets OpenSim's own (the native variant)."""

from __future__ import annotations

import importlib.util
import subprocess
import sys

import casadi as ca
import numpy as np
import pytest
from conftest import study_report

pytestmark = pytest.mark.skipif(importlib.util.find_spec("opensim") is None, reason="opensim not installed")


def _write(path, extra: str = ""):
    """A pendulum on a pin ('swing') carrying a slider ('slide'), one Millard muscle across the
    pin, limit forces and springs on both coordinates (OpenSim writes the file)."""
    script = f"""
import opensim as osim
osim.Logger.removeFileSink()
m = osim.Model()
arm = osim.Body("arm", 2.0, osim.Vec3(0, -0.3, 0), osim.Inertia(0.02, 0.005, 0.02))
block = osim.Body("block", 0.5, osim.Vec3(0), osim.Inertia(0.001))
m.addBody(arm); m.addBody(block)
pin = osim.PinJoint("pin", m.getGround(), osim.Vec3(0), osim.Vec3(0), arm, osim.Vec3(0), osim.Vec3(0))
pin.upd_coordinates(0).setName("swing")
pin.upd_coordinates(0).setRangeMin(-1.2); pin.upd_coordinates(0).setRangeMax(1.2)
m.addJoint(pin)
sl = osim.SliderJoint("sl", arm, osim.Vec3(0, -0.3, 0), osim.Vec3(0), block, osim.Vec3(0), osim.Vec3(0))
sl.upd_coordinates(0).setName("slide")
sl.upd_coordinates(0).setRangeMin(-0.1); sl.upd_coordinates(0).setRangeMax(0.1)
m.addJoint(sl)
mus = osim.Millard2012EquilibriumMuscle("flexor", 300.0, 0.1, 0.15, 0.0)
mus.addNewPathPoint("origin", m.getGround(), osim.Vec3(0.05, 0.1, 0))
mus.addNewPathPoint("insertion", arm, osim.Vec3(0.03, -0.1, 0))
m.addForce(mus)
# limits in degrees (a rotational coordinate) and in metres (a translational one)
m.addForce(osim.CoordinateLimitForce("swing", 3.5, 0.8, -30.0, 1.2, 0.02, 2.0))
m.addForce(osim.CoordinateLimitForce("slide", 0.05, 400.0, -0.04, 300.0, 2.0, 0.01))
for coord, k, rest, c in (("swing", 3.0, 0.2, 0.1), ("slide", 50.0, 0.01, 1.5)):
    s = osim.SpringGeneralizedForce(coord); s.setName(coord + "_spring")
    s.setStiffness(k); s.setRestLength(rest); s.setViscosity(c)
    m.addForce(s)
{extra}
m.finalizeConnections()
m.printToXML({str(path)!r})
"""
    subprocess.run([sys.executable, "-c", script], check=True, capture_output=True, cwd=path.parent)
    return path


def _passive(p):
    """The problem's passive generalised forces as a numeric function of (q, qd)."""
    q, qd = ca.SX.sym("q", p.n_dof), ca.SX.sym("qd", p.n_dof)
    f = ca.Function("passive", [q, qd], [ca.vertcat(*p.passive_torque(q, qd))])
    return lambda a, b: np.asarray(f(a, b)).ravel()


def test_limit_forces_and_springs_equal_opensims_at_random_states(tmp_path):
    """Our generalised forces of the four forces equal OpenSim's (each force's own value, summed
    per coordinate) to 1e-10 at random states, many of them past the limits and in the
    transitions."""
    from mskbench.formulations.opensim.skeleton import read_opensim_model
    from mskbench.formulations.osim_import.importer import import_osim

    path = _write(tmp_path / "limits.osim")
    p = import_osim(path, workers=1)
    assert set(p.forces) == {"swing_LimitForce", "slide_LimitForce", "swing_spring", "slide_spring"}
    assert p.not_built == ()
    reply = read_opensim_model(path, samples=40, seed=2, spread=0.8)
    owner = {f["name"]: f["coordinate"] for f in reply["forces"]}
    names = list(p.skeleton.joint_names)
    order = [c["name"] for c in reply["coordinates"]]
    passive = _passive(p)
    worst = 0.0
    inside = 0
    for s in reply["samples"]:
        q = np.array([s["q"][order.index(n)] for n in names])
        qd = np.array([s["qd"][order.index(n)] for n in names])
        ours = passive(q, qd)
        theirs = np.zeros(len(names))
        for force, value in s["coordinate_forces"].items():
            theirs[names.index(owner[force])] += value
        worst = max(worst, float(np.max(np.abs(ours - theirs))) / max(1.0, float(np.max(np.abs(theirs)))))
        inside += bool(np.radians(-30) < q[names.index("swing")] < np.radians(3.5))
    print("worst", worst, "samples inside the swing limits", inside)
    assert 0 < inside < len(reply["samples"])   # both sides of the limits are sampled
    assert worst < 1e-10


def test_held_coordinates_and_forces_not_built_are_listed(tmp_path):
    """Forces on a held coordinate move nothing and say so; an actuator is listed as not built,
    in the import's warnings too."""
    from mskbench.formulations.osim_import.importer import (
        OsimImportOptions,
        import_osim,
    )

    extra = 'a = osim.CoordinateActuator("swing"); a.setName("swing_motor"); m.addForce(a)'
    path = _write(tmp_path / "held.osim", extra)
    p = import_osim(path, OsimImportOptions(hold=("slide",)), workers=1)
    assert p.not_built == ("swing_motor (CoordinateActuator)",)
    assert any("swing_motor (CoordinateActuator)" in w for w in p.warnings)
    assert any("slide_LimitForce (CoordinateLimitForce) acts on slide, which is held" in n for n in p.preparation)
    assert p.n_dof == 1
    tau = _passive(p)([np.radians(45)], [0.0])
    assert tau[0] < 0   # the swing's own limit still pushes back


def test_the_mujoco_form_of_an_import_without_couplings(tmp_path):
    """The pendulum's MuJoCo form: matched (our muscles and forces in MuJoCo's integrator) meets
    our certified reference to 1e-3 deg at 0.1 ms with MuJoCo's RK4; native (MuJoCo's own
    muscle mapped from the Millard muscle, the path a fixed tendon fitted over the box, with its
    fit errors) runs and differs by its model-form error; the same model with a coordinate held
    is refused for MuJoCo with the reason and the coordinate named."""
    from mskbench.bench.methods.simulate import simulate
    from mskbench.formulations.catalog import FormUnavailable, build_form
    from mskbench.formulations.forms.builders import build_explicit, build_implicit
    from mskbench.formulations.forms.default_scenarios import with_default_scenarios
    from mskbench.formulations.osim_import.importer import (
        OsimImportOptions,
        import_osim,
    )
    from mskbench.reference import certified_reference

    path = _write(tmp_path / "mj.osim")
    p = with_default_scenarios(import_osim(path, workers=1))
    sc = p.scenario("ramp_short")
    ref = certified_reference(sc, explicit=build_explicit(p), implicit=build_implicit(p))
    assert ref.certified
    err = {}
    for variant in ("matched", "native"):
        form = build_form(p, "mujoco", variant)
        run = simulate(form, "mujoco_rk4", sc, 1e-4)
        assert run.status == "ok", run.message
        err[variant] = float(np.sqrt(np.mean(ref.angles_deg_error(run.t, run.x) ** 2)))
    print("MuJoCo RK4 at 0.1 ms, RMS deg:", err, "native path fit", form.path_fit)
    assert err["matched"] < 1e-3 < err["native"]
    assert form.path_fit["flexor"]["kind"].startswith("fixed")
    held = import_osim(path, OsimImportOptions(hold=("slide",)), workers=1)
    with pytest.raises(FormUnavailable, match=r"coupled or held \(slide\).*soft joint equalities"):
        build_form(held, "mujoco", "matched")


def test_with_the_forces_our_forms_meet_opensims_own_simulation_and_its_integrators_join_the_diagram(tmp_path):
    """The native study on the written pendulum (the model under a --data folder of its own;
    ramp_short, the swing driven from its rest into and past its upper limit at 3.5 deg by
    the flexor, to 4.3 deg, the slider on its springs): our forms' certified reference within
    0.01 deg and 0.01 mm RMS of OpenSim's Manager (measured 4.5e-4 deg, 3.0e-3 mm; without the
    upper limit force in our forms 0.39 deg). OpenSim's integrators: a point per accuracy on
    the report's work-precision section, with no adaptive study in the run, named in its
    cheapest-method table as OpenSim's."""
    from mskbench.bench.studies import OpenSimNativeStudy

    _write(tmp_path / "pend.osim")
    st = OpenSimNativeStudy(models=(("pend", "pend.osim"),), scenario="ramp_short",
                            integrators=("RungeKuttaMerson", "RungeKutta3"), accuracies=(1e-2, 1e-4))
    batches = list(st.run(data_dir=str(tmp_path), cache_dir=str(tmp_path / "refs"), log=lambda m: None))
    rows = [r for b, _ in batches for r in b]
    form = {r.metric: r.value for r in rows if r.case_id == "pend/ramp_short/opensim_native"}
    print("model-form error", form)
    assert form["native_certified"] == 1.0
    assert form["rms_model_form_error_deg"] < 0.01 and form["rms_model_form_error_mm"] < 0.01, form
    errs = {(r.method, r.params["accuracy"]): r.value for r in rows if r.metric == "rms_error_deg"
            and r.method != "opensim_manager"}
    print(errs)
    assert len(errs) == 4 and all(v is not None and v > 0 for v in errs.values())
    assert errs[("opensim_RungeKuttaMerson", 1e-4)] < errs[("opensim_RungeKuttaMerson", 1e-2)]
    html = study_report(batches, "study:opensim_native", tmp_path / "r.sqlite")
    assert "id='work-precision-adaptive'" in html and "alt='work-precision pend'" in html
    assert "opensim_RungeKutta" in html and "(OpenSim, accuracy = " in html


def test_import_holds_coordinates_asked_for(tmp_path):
    """``mskbench import FILE.osim --hold C``: the coordinate held (registered with the option,
    so a later use builds the same problem); --hold on an MJCF file is refused in one line."""
    path = _write(tmp_path / "hold.osim")

    def run(*args):
        return subprocess.run([sys.executable, "-m", "mskbench.bench.cli", *args], capture_output=True, text=True,
                              cwd=tmp_path)
    out = run("import", str(path), "--hold", "slide")
    assert out.returncode == 0, out.stderr
    assert "slide held at 0" in out.stdout and "1 coordinates" in out.stdout + out.stderr
    mjcf = tmp_path / "m.xml"
    mjcf.write_text("<mujoco><worldbody><body><joint type='hinge'/><geom size='0.1'/></body></worldbody></mujoco>")
    bad = run("import", str(mjcf), "--hold", "x")
    assert bad.returncode == 2 and "--hold applies to OpenSim models" in bad.stderr and "Traceback" not in bad.stderr


def test_a_held_joint_that_no_force_reaches_builds():
    """A held slide carrying a massless tip: its inverse dynamics is a structural zero, which
    the couplings' chain rule took as a sparsity mismatch (gait2392 with its lumbar
    coordinates held failed to build so); now the derivatives build and equal finite
    differences of the inverse dynamics."""
    from mskbench.formulations.skeletons.coupled import CoupledTree, Coupling
    from mskbench.formulations.skeletons.tree import Body, Joint, RigidBodyTree

    arm = Body(name="arm", parent=-1, pos=(0, 0, 0), quat=(1, 0, 0, 0), mass=2.0, ipos=(0, -0.3, 0),
               iquat=(1, 0, 0, 0), inertia=(0.02, 0.005, 0.02), joints=(Joint(name="swing", kind="hinge", axis=(0, 0, 1)),))
    tip = Body(name="tip", parent=0, pos=(0, -0.6, 0), quat=(1, 0, 0, 0), mass=0.0, ipos=(0, 0, 0), iquat=(1, 0, 0, 0),
               inertia=(0.0, 0.0, 0.0), joints=(Joint(name="slide", kind="slide", axis=(1, 0, 0)),))
    ct = CoupledTree(RigidBodyTree((arm, tip), gravity=(0, -9.81, 0)), (Coupling("slide", None, (0.0,)),))
    q, qd, qdd = ca.SX.sym("q", 1), ca.SX.sym("qd", 1), ca.SX.sym("qdd", 1)
    tau, dq, _, _ = ct.inverse_dynamics_derivatives(q, qd, qdd)
    f = ca.Function("f", [q, qd, qdd], [tau, dq])
    x, h = 0.4, 1e-6
    fd = (float(f(x + h, 0.3, 0.2)[0]) - float(f(x - h, 0.3, 0.2)[0])) / (2 * h)
    assert abs(float(f(x, 0.3, 0.2)[1]) - fd) < 1e-6
