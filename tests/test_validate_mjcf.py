"""mskbench validate --mjcf on the real myo_sim models, and bad MJCF input."""

import json
import shutil
import sqlite3

import numpy as np
import pytest

from mskbench.bench.cli import main
from mskbench.bench.validate.mjcf import MJCFError, load_scenario_file, load_user_mjcf, validate_mjcf
from conftest import DATA, needs_data

MYO = DATA / "myo_sim"
ELBOW = "elbow/myoelbow_2dof6muscles.xml"
FINGER = "finger/myofinger_v0.xml"
HAND = "hand/myohand.xml"
#: A shorter sweep for the CI tests (the CLI's default sweeps 20 us to 20 ms).
QUICK_STEPS = (2e-3, 1e-2)


def myo_copy(tmp_path, rel: str, edit) -> str:
    """A copy of MyoSuite's folder holding ``rel`` (its includes are relative), edited by
    ``edit(folder)``; the other folders (scene, meshes) linked."""
    root = tmp_path / "myo_sim"
    root.mkdir()
    folder = rel.split("/")[0]
    for entry in MYO.iterdir():
        if entry.name == folder:
            shutil.copytree(entry, root / folder)
        else:
            (root / entry.name).symlink_to(entry)
    edit(root / folder)
    return str(root / rel)


def replace_in(path, old, new):
    text = path.read_text()
    assert old in text, (path, old)
    path.write_text(text.replace(old, new))


def failing(res):
    return {(c.group, c.subject): c.detail for c in res["checks"] if not c.passed}


@needs_data("myo_sim", ELBOW)
def test_shipped_elbow_gets_a_verdict_with_its_reasons(tmp_path, capsys):
    """myoelbow (2 DOF, 6 muscles) through the CLI: its shipped Euler at 2 ms is within the
    budget in both scenarios, paths and limits are sound; it fails on one stated reason:
    BICshort's lengthrange (from the file) misses 7 % of the lengths the elbow's own range
    gives it (MuJoCo's lengthrange tolerance is 5 %)."""
    path = MYO / ELBOW
    code = main(["validate", "--mjcf", str(path), "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert code == 1
    rep = json.loads((tmp_path / "validate-myoelbow_2dof6muscles.json").read_text())
    bad = {(c["group"], c["subject"]): c["detail"] for c in rep["checks"] if not c["passed"]}
    assert set(bad) == {("length_range", "BICshort")}
    assert "below it at r_elbow_flex" in bad[("length_range", "BICshort")]
    shipped = [c for c in rep["checks"] if c["check"] == "shipped integrator and timestep within budget"]
    assert len(shipped) == 2 and all(c["passed"] and c["value"] < 1.0 for c in shipped)
    assert "FAIL" in out.splitlines()[0] + out and "length_range: 5/6 pass" in out
    html = (tmp_path / "validate-myoelbow_2dof6muscles.html").read_text()
    for text in ("Recommendation per integrator", "&ge; 0.02", "CPU s per simulated s", "tolrange",
                 "data:image/png", "Wall time per check group", "mujoco_rk4"):
        assert text in html, text
    con = sqlite3.connect(tmp_path / "results.sqlite")
    rows = con.execute("SELECT method, metric, value, status FROM results").fetchall()
    con.close()
    assert sum(r[0] == "mujoco_rk4_reference" and r[3] == "ok" for r in rows) == 2
    assert {r[0] for r in rows} >= {"span", "moment_arms", "length_range", "operating_range", "joint_limits",
                                    "timestep"}  # the check rows, as --osim stores them
    assert any(r[1] == "cpu_s_per_sim_s" and r[2] > 0 for r in rows)


@needs_data("myo_sim", ELBOW)
def test_raised_timestep_fails_the_budget(tmp_path):
    """The elbow with <option timestep> raised from 2 ms to 10 ms (the smallest 1-2-5 step at
    which its Euler error exceeds 1 deg RMS in the constant scenario, measured)."""
    path = myo_copy(tmp_path, ELBOW, lambda d: replace_in(d / "assets" / "myoelbow_assets.xml",
                                                          'timestep="0.002"', 'timestep="0.01"'))
    res = validate_mjcf(path, steps=(2e-2,), groups=("timestep",), log=lambda *a: None)
    assert not res["passed"]
    bad = failing(res)
    assert ("timestep", "constant_0.5") in bad and "euler at 0.01 s" in bad[("timestep", "constant_0.5")]
    assert res["shipped"] == {"method": "mujoco_euler", "timestep_s": 0.01}


@needs_data("myo_sim", ELBOW)
def test_broken_tendon_path_fails_fast(tmp_path, capsys):
    """BRA's insertion moved onto the humerus: its path crosses no joint. The span check
    names it and the step sweep is skipped (seconds, not the sweep's minutes)."""
    path = myo_copy(tmp_path, ELBOW, lambda d: replace_in(
        d / "assets" / "myoelbow_2dof6muscles_body.xml",
        '<site site="BRA-P2"></site>', '<site site="TRI_site_BRA_side"></site>'))
    code = main(["validate", "--mjcf", path, "--out", str(tmp_path / "v")])
    out = capsys.readouterr().out
    rep = json.loads((tmp_path / "v" / "validate-myoelbow_2dof6muscles.json").read_text())
    assert code == 1
    bad = {(c["group"], c["subject"]): c for c in rep["checks"] if not c["passed"]}
    assert "does not cross" in bad[("span", "BRA")]["detail"]
    sweep = bad[("timestep", "-")]
    assert sweep["skipped"] and "span (BRA)" in sweep["detail"] and "--full" in sweep["detail"]
    assert "timestep" not in rep["wall_s"] and "span: 5/6 pass" in out


@needs_data("myo_sim", FINGER)
def test_shipped_finger_fails_for_stated_reasons():
    """myofinger: all muscles at 0.5 drive three joints 2.7-8.6 deg past their limits, and its
    shipped Euler at 2 ms is 5.9 deg RMS off in the ramp (measured)."""
    res = validate_mjcf(str(MYO / FINGER), steps=QUICK_STEPS, log=lambda *a: None)
    bad = failing(res)
    assert not res["passed"]
    assert {s for g, s in bad if g == "joint_limits"} == {"IFmcp", "IFpip", "IFdip"}
    assert all("past its" in bad[k] and "t = " in bad[k] for k in bad if k[0] == "joint_limits")
    assert ("timestep", "ramp") in bad and "deg RMS" in bad[("timestep", "ramp")]
    assert all(why for why in bad.values())


@pytest.mark.nightly  # about 5 minutes: the whole default sweep on a 23-DOF, 39-muscle hand
@needs_data("myo_sim", HAND)
def test_shipped_hand_verdict(tmp_path, capsys):
    code = main(["validate", "--mjcf", str(MYO / HAND), "--out", str(tmp_path)])
    out = capsys.readouterr().out
    rep = json.loads((tmp_path / "validate-myohand.json").read_text())
    assert code == 1
    groups = {c["group"] for c in rep["checks"] if not c["passed"]}
    assert {"length_range", "operating_range", "joint_limits"} <= groups
    # RI2's path jumps by ~10 mm where its wrapping switches (issue 28: validate passed it)
    jumps = {c["subject"]: c["value"] for c in rep["checks"] if c["group"] == "continuity" and not c["passed"]}
    assert set(jumps) == {"RI2"} and 5 < jumps["RI2"] < 20, jumps
    print(out)


TWO_JOINTS = """<mujoco><option timestep='0.002'/><worldbody><body><joint name='a' type='hinge'
range='-1 1' limited='true'/><geom size='0.1' mass='1'/><body pos='0 0 -0.3'><joint name='b'
type='hinge'/><geom size='0.1' mass='1'/></body></body></worldbody><actuator><motor name='ma'
joint='a' gear='50'/><motor name='mb' joint='b' gear='1'/></actuator>{keys}</mujoco>"""


STIFF = """<mujoco><option timestep='0.002'/><worldbody><body><joint name='a' type='hinge' stiffness='20000'
range='-1 1' limited='true'/><geom size='0.1' mass='0.1'/><body pos='0 0 -0.3'><joint name='b' type='hinge'
stiffness='5000'/><geom size='0.05' mass='0.05'/></body></body></worldbody><actuator><motor name='ma' joint='a'
gear='50'/><motor name='mb' joint='b' gear='1'/></actuator></mujoco>"""


def test_mujoco_warnings_go_to_the_log_not_the_console(tmp_path, capsys):
    """Issue 43: a model whose shipped Euler diverges made MuJoCo's warnings (one per
    diverging step size, 24 here) reach validate's console. They go to
    OUT/logs/validate-<model>.log, the console says how many and where, and the divergence
    is the timestep check's result."""
    model = tmp_path / "stiff.xml"
    model.write_text(STIFF)
    out = tmp_path / "v"
    assert main(["validate", "--mjcf", str(model), "--out", str(out)]) == 1
    captured = capsys.readouterr()
    assert "Nan, Inf or huge value" not in captured.out + captured.err, captured.err
    log = out / "logs" / "validate-stiff.log"
    warned = log.read_text().splitlines()
    assert warned and all(w.startswith("MuJoCo warning: Nan, Inf or huge value") for w in warned)
    assert f"MuJoCo warned {len(warned)} time(s)" in captured.out and str(log) in captured.out
    assert "euler at 0.002 s is not stable: unstable (diverged" in captured.out


@pytest.mark.parametrize("kind", ["csv", "keyframes"])
def test_user_scenario_file(tmp_path, kind):
    model = tmp_path / "two.xml"
    model.write_text(TWO_JOINTS.format(keys=""))
    if kind == "csv":
        sc = tmp_path / "motion.csv"
        sc.write_text("time,mb,ma\n0,0,0\n0.1,0.2,1\n0.3,0.2,1\n")
    else:
        sc = tmp_path / "motion.xml"
        sc.write_text("<mujoco><keyframe><key time='0' ctrl='0 0' qpos='0.5 0'/><key time='0.1' ctrl='1 0.2'/>"
                      "<key time='0.3' ctrl='1 0.2'/></keyframe></mujoco>")
    form = load_user_mjcf(str(model))
    s = load_scenario_file(str(sc), form)
    assert s.duration == pytest.approx(0.3) and s.name == "file:motion"
    np.testing.assert_allclose(s.excitation(0.05), [0.5, 0.1])  # ma, mb in the model's order
    if kind == "keyframes":
        assert s.initial_state[0] == 0.5
    res = validate_mjcf(str(model), scenario_file=str(sc), groups=("joint_limits",), log=lambda *a: None)
    assert [n for n, _ in res["scenarios"]] == ["constant_0.5", "ramp", "file:motion"]
    by = {c.subject: c for c in res["checks"]}
    assert "a" in by and not by["a"].passed  # 50 N m drive the hinge past its limit


@pytest.mark.parametrize("text, message", [
    ("time,ma\n0,0\n1,1\n", "missing \\['mb'\\]"),
    ("time,ma,mb,mc\n0,0,0,0\n", "unknown \\['mc'\\]"),
    ("t,ma,mb\n0,0,0\n", "first column must be 'time'"),
    ("time,ma,mb\n0,0,0\n1,1,1\n1,0,0\n", "increase strictly"),
    ("time,ma,mb\n0,0,0\n1,2,0\n", r"\[0, 1\]"),
    ("time,ma,mb\n0,0,x\n", "line 2: not numbers"),
])
def test_bad_scenario_file_is_a_clear_error(tmp_path, capsys, text, message):
    model = tmp_path / "two.xml"
    model.write_text(TWO_JOINTS.format(keys=""))
    sc = tmp_path / "bad.csv"
    sc.write_text(text)
    with pytest.raises(ValueError, match=message):
        load_scenario_file(str(sc), load_user_mjcf(str(model)))
    assert main(["validate", "--mjcf", str(model), "--scenario", str(sc), "--out", str(tmp_path / "v")]) == 2
    assert "--scenario" in capsys.readouterr().err and not (tmp_path / "v").exists()


def test_missing_file(tmp_path):
    with pytest.raises(MJCFError, match="does not exist"):
        load_user_mjcf(str(tmp_path / "nope.xml"))


def test_invalid_xml(tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body></mujoco>")
    with pytest.raises(MJCFError, match="bad.xml.*MuJoCo could not read it: XML parse error"):
        load_user_mjcf(str(bad))


def test_no_actuators(tmp_path):
    f = tmp_path / "noact.xml"
    f.write_text("<mujoco><worldbody><body><joint type='hinge'/><geom size='0.1'/></body>"
                 "</worldbody></mujoco>")
    with pytest.raises(MJCFError, match="no <actuator>"):
        load_user_mjcf(str(f))


def test_user_actuator_named(tmp_path):
    f = tmp_path / "user.xml"
    f.write_text("<mujoco><worldbody><body><joint name='j' type='hinge'/><geom size='0.1'/></body>"
                 "</worldbody><actuator><general name='mine' joint='j' dyntype='user'/></actuator>"
                 "</mujoco>")
    with pytest.raises(MJCFError, match="actuator 'mine' has dyntype='user'"):
        load_user_mjcf(str(f))


def test_cli_bad_mjcf_exits_2(tmp_path, capsys):
    assert main(["validate", "--mjcf", str(tmp_path / "x.xml"), "--out", str(tmp_path)]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_diverging_model_is_a_finished_validation(tmp_path):
    # A very stiff joint spring driven by a motor: explicit Euler diverges at every step.
    f = tmp_path / "stiff.xml"
    f.write_text("<mujoco><option timestep='0.001'/><worldbody><body><joint name='j' type='hinge' "
                 "stiffness='1e9'/><inertial pos='0 0 0' mass='1e-3' diaginertia='1e-6 1e-6 1e-6'/>"
                 "</body></worldbody><actuator><motor joint='j' gear='1'/></actuator></mujoco>")
    res = validate_mjcf(str(f), steps=(1e-3, 1e-2), log=lambda *a: None)
    euler = [s for s in res["summary"] if s["method"] == "mujoco_euler"]
    assert euler and all(s["max_stable_step_s"] is None for s in euler)


def test_a_check_group_that_raises_is_a_failed_check():
    from mskbench.bench.validate.checks import GroupClock, guarded

    checks, clock = [], GroupClock()
    assert guarded(checks, clock, "span", lambda: [][1]) is None
    assert len(checks) == 1 and not checks[0].passed and "IndexError" in checks[0].detail
    assert guarded(checks, clock, "span", lambda: 7) == 7 and set(clock.wall_s) == {"span"}


#: A knee whose translation and a patella via point follow the knee angle through soft
#: joint couplings (mjEQ_JOINT), as converted OpenSim models write them; the via point's
#: coupling is made soft (solref 0.2 s) so that the quadriceps pulls it off its path.
COUPLED_KNEE = """<mujoco model="coupled_knee">
  <option timestep="0.002"/>
  <worldbody>
    <body name="thigh" pos="0 0 1">
      <geom type="capsule" fromto="0 0 0 0 0 -0.4" size="0.04" mass="0"/>
      <site name="orig" pos="0.05 0 -0.1"/>
      <body name="shank" pos="0 0 -0.4">
        <joint name="knee" type="hinge" axis="0 1 0" range="-120 0" limited="true" damping="0.5"/>
        <joint name="knee_tx" type="slide" axis="1 0 0" range="-0.02 0.02" limited="true"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.4" size="0.035" mass="3"/>
        <site name="ins" pos="0.03 0 -0.08"/>
      </body>
      <body name="patella" pos="0.06 0 -0.4">
        <joint name="patella_tz" type="slide" axis="0 0 1" range="-0.05 0.05" limited="true"/>
        <geom type="sphere" size="0.01" mass="0.01"/>
        <site name="via" pos="0 0 0"/>
      </body>
    </body>
  </worldbody>
  <equality>
    <joint joint1="knee_tx" joint2="knee" polycoef="0 0.01 0.002 0 0"/>
    <joint joint1="patella_tz" joint2="knee" polycoef="0 0.02 0 0 0" solref="0.2 1"/>
  </equality>
  <tendon>
    <spatial name="quad_t"><site site="orig"/><site site="via"/><site site="ins"/></spatial>
  </tendon>
  <actuator>
    <muscle name="quad" tendon="quad_t" force="3000"/>
  </actuator>
</mujoco>
"""


def test_couplings_sampled_on_their_manifold_and_checked_over_the_runs(tmp_path):
    """Postures and sweeps on the coupled manifold (no coupled joint sampled alone, moment
    arms about the knee only); the soft couplings violated under muscle force are named
    with their size and time (issue 28: the defect showed only as a joint past its limit)."""
    from mskbench.bench.validate.mjcf import coupling_violation, sample_configurations

    path = tmp_path / "knee.xml"
    path.write_text(COUPLED_KNEE)
    form = load_user_mjcf(str(path))
    samples = sample_configurations(form)
    assert max(coupling_violation(form.model, q).max() for q in samples) < 1e-12
    r = validate_mjcf(str(path), groups=("span", "moment_arms", "couplings"))
    by = {(c.group, c.subject): c for c in r["checks"]}
    span = by["span", "quad"]
    assert span.passed and "about knee" in span.detail and span.value < 0.2, span  # not ~1 m/m about a slide
    assert by["moment_arms", "quad"].passed, by["moment_arms", "quad"]
    for joint in ("knee_tx", "patella_tz"):
        c = by["couplings", joint]
        assert not c.passed and c.unit == "mm" and c.value > 10, c
        assert "off its coupling to knee at t = " in c.detail, c.detail


def test_an_inconclusive_check_is_no_verdict_on_the_model():
    """A check our own reference could not judge makes the battery INCONCLUSIVE (exit 3),
    not FAIL."""
    from mskbench.bench.validate.checks import Check, headline

    ok = Check("span", "spans", "a", 1.0, "> 0", "m", True)
    open_ = Check("timestep", "reference converged", "ramp", 0.5, "<= 0.01", "deg", True, "RK4 differs",
                  inconclusive=True)
    assert not open_.passed and not open_.failed and open_.verdict == "inconclusive"
    head = headline("model", [ok, open_], ("span", "timestep"))
    assert head[0] == "model: INCONCLUSIVE (1/2 checks pass, 1 inconclusive)", head
    assert "inconclusive: ramp: reference converged" in head[2]
    bad = Check("span", "spans", "b", 0.0, "> 0", "m", False)
    assert headline("model", [ok, open_, bad], ("span",))[0].startswith("model: FAIL")


def _elbow_release(tmp_path, name, edits=()):
    """A copy of the elbow's folder (:func:`myo_copy`) with ``edits`` ((file, old, new),
    relative to myo_sim/) applied: a release as releases change models."""
    (tmp_path / name).mkdir()

    def edit(folder):
        for rel, old, new in edits:
            replace_in(folder.parent / rel, old, new)
    return myo_copy(tmp_path / name, ELBOW, edit)


#: A release of the elbow edited as releases change models: the elbow's range narrowed,
#: a biceps via point moved by 1 cm, the timestep raised.
RELEASE_EDITS = (
    ("elbow/assets/myoelbow_2dof6muscles_body.xml", 'range="0 2.26893"', 'range="0 1.6"'),
    ("elbow/assets/myoelbow_2dof6muscles_body.xml", '<site name="BICshort-P3" pos="0.0112 -0.0758 -0.011">',
     '<site name="BICshort-P3" pos="0.0212 -0.0758 -0.011">'),
    ("elbow/assets/myoelbow_assets.xml", '<option timestep="0.002"/>', '<option timestep="0.005"/>'),
)


@needs_data("myo_sim", ELBOW)
def test_a_release_against_the_last_one(tmp_path):
    """Issue 29: MyoSuite's elbow (myo_sim 0.1.0) against an identical copy is not worse and
    moves no path; against a copy edited as releases change models (a range, a via point,
    the timestep) the biceps' path change is listed, the range change's verdicts named and
    the shipped timestep reported."""
    from mskbench.bench.validate.against import compare_mjcf

    groups = ("span", "moment_arms", "continuity", "length_range", "operating_range", "joint_limits")
    old_path = str(MYO / ELBOW)
    old = validate_mjcf(old_path, groups=groups, log=lambda *a: None)
    same_path = _elbow_release(tmp_path, "same")
    same = compare_mjcf(old, validate_mjcf(same_path, groups=groups, log=lambda *a: None),
                        load_user_mjcf(old_path), load_user_mjcf(same_path))
    assert not same["worse"] and not same["paths"] and not same["shipped"], same["lines"]
    assert not same["structure"], same["structure"]
    new_path = _elbow_release(tmp_path, "edited", RELEASE_EDITS)
    new = validate_mjcf(new_path, groups=groups, log=lambda *a: None)
    side = compare_mjcf(old, new, load_user_mjcf(old_path), load_user_mjcf(new_path))
    assert any(p.startswith("BICshort: length moved") for p in side["paths"]), side["lines"]
    # what was edited is listed by name and size, beside its effects (issue 43)
    assert any(s.startswith("site BICshort-P3: moved by 10 mm in body") for s in side["structure"]), side["structure"]
    assert any(s.startswith("joint r_elbow_flex: range 0 to 2.26893 -> 0 to 1.6")
               for s in side["structure"]), side["structure"]
    assert not any(p.startswith(("TRIlong", "TRIlat", "TRImed")) for p in side["paths"]), side["paths"]
    assert side["shipped"] == ["shipped timestep 0.002 -> 0.005"], side["shipped"]
    # the narrowed range: the elbow is now driven past its upper limit (worse), and BICshort's
    # lengthrange now covers its lengths (better)
    assert any(w.startswith("joint_limits: r_elbow_flex:") for w in side["worse"]), side["lines"]
    assert side["lines"][0].split(": ")[1].startswith("WORSE"), side["lines"]
    assert side["lines"][0].startswith("release myoelbow_2dof6muscles against myoelbow_2dof6muscles: ")


def test_an_identical_model_is_not_worse_and_a_grown_one_is_listed(tmp_path):
    """Issue 43: the cost of a release is judged on repeated, interleaved timings at the same
    step (an identical model is not worse however noisy one run of under 2 ms is), and what
    a release adds is listed: bodies, geoms and a moved site, by name."""
    from mskbench.bench.validate.against import compare_mjcf, cost_changes, structure_changes
    from mskbench.formulations.problems.chain import chain_mjcf

    old, same = tmp_path / "old.xml", tmp_path / "same.xml"
    old.write_text(chain_mjcf(2, 1))
    same.write_text(chain_mjcf(2, 1))
    fo, fs = load_user_mjcf(str(old)), load_user_mjcf(str(same))
    summary = {"summary": [{"scenario": "ramp", "method": "mujoco_euler", "recommended_timestep_s": 0.005},
                           {"scenario": "constant_0.5", "method": "mujoco_rk4", "recommended_timestep_s": 0.01}]}
    worse, lines = cost_changes(fo, fs, summary, summary)
    assert not worse and len(lines) == 2 and all("7 samples a side" in line for line in lines), lines
    side = compare_mjcf({"checks": [], **summary}, {"checks": [], **summary}, fo, fs)
    assert side["lines"][0].split(": ")[1].startswith("not worse"), side["lines"]
    text = chain_mjcf(2, 1)
    grown = text.replace("</worldbody>", "".join(
        f"<body name='extra{i}' pos='{i} 5 0'><geom type='sphere' size='0.01' mass='0.01'/></body>"
        for i in range(3)) + "</worldbody>")
    assert "<site name='m1_0_o' pos='0.02 0 -0.21'" in grown
    grown = grown.replace("<site name='m1_0_o' pos='0.02 0 -0.21'", "<site name='m1_0_o' pos='0.025 0 -0.21'")
    new = tmp_path / "grown.xml"
    new.write_text(grown)
    listed = structure_changes(fo.model, load_user_mjcf(str(new)).model)
    assert any(s.startswith("bodies added: extra0, extra1, extra2") for s in listed), listed
    assert any(s.startswith("geoms: 2 -> 5") for s in listed), listed
    assert "site m1_0_o: moved by 5 mm in body seg0" in listed, listed


def test_validate_welds_a_floating_base_as_import_does(tmp_path):
    """Issue 43: `validate --mjcf` welds a floating pelvis as `mskbench import` does (so the
    two judge one model), rewrites what names its joints and its keyframe, and says so in
    the headline; --no-weld keeps it."""
    from test_mjcf_import import PELVIS

    path = tmp_path / "pelvis.xml"
    path.write_text(PELVIS.replace("</mujoco>", "<keyframe><key name='k' qpos='0.1 0.2 0.3 0.4 0.005'/>"
                                                "</keyframe></mujoco>"))
    form = load_user_mjcf(str(path))
    assert form.model.nq == 2 and form.start_qpos == (0.4, 0.005), form.start_qpos  # hip and patella
    assert any("floating base of body 'pelvis' welded" in n for n in form.preparation), form.preparation
    assert load_user_mjcf(str(path), weld=False).model.nq == 5
    res = validate_mjcf(str(path), groups=("span",), log=lambda *a: None)
    assert "floating base of body 'pelvis' welded at the pose the file gives it" in res["headline"][0], \
        res["headline"][0]


def test_validate_names_every_muscle_whose_length_range_fails(tmp_path):
    """Issue 43: validate printed MuJoCo's raw error naming one actuator by number; it names
    all three muscles whose search fails, and the fix, as the import does."""
    from test_mjcf_import import LENGTHRANGE

    path = tmp_path / "lr.xml"
    path.write_text(LENGTHRANGE)
    with pytest.raises(MJCFError, match="actuators 'SE', 'EE', 'BE' did not converge.*explicit lengthrange"):
        load_user_mjcf(str(path))
