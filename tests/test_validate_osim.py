"""``mskbench validate --osim`` on the shared gait models, a deliberately broken copy and bad input.

The OpenSim models and trials are read from ``../shared/data/opensim-models`` (skipped
where they or the opensim package are missing). The full battery on gait10dof18musc
takes about a minute; the others run the checks they are about.
"""

from __future__ import annotations

import json
import os
import shutil
import xml.etree.ElementTree as ET

import pytest

from mskbench.bench.cli import main
from conftest import DATA, data_marks

SHARED = str(DATA / "opensim-models")
G10 = os.path.join(SHARED, "gait10dof18musc")
G2392 = os.path.join(SHARED, "gait2392")
SAGITTAL = ["hip_flexion_r", "knee_angle_r", "ankle_angle_r"]
WINDOW = ["0.5333", "1.9334"]  # the right-heel-strike cycle plus five IK samples at each end

pytestmark = [
    *data_marks("opensim-models"),
    pytest.mark.skipif(shutil.which("python") is None, reason="no python on PATH"),
]


def _opensim_available() -> bool:
    import importlib.util
    return importlib.util.find_spec("opensim") is not None


needs_opensim = pytest.mark.skipif(not _opensim_available(), reason="opensim not installed")


def g10_args(model=None, *extra):
    return ["validate", "--osim", model or os.path.join(G10, "subject01_2015.osim"),
            "--ik", os.path.join(G10, "subject01_walk_IK.mot"),
            "--grf", os.path.join(G10, "subject01_walk_grf.xml"),
            "--coordinates", *SAGITTAL, "--window", *WINDOW, *extra]


def g2392_args(*extra, coordinates=None):
    return ["validate", "--osim", os.path.join(G2392, "subject01.osim"),
            "--ik", os.path.join(G2392, "subject01_walk1_ik.mot"),
            "--grf", os.path.join(G2392, "subject01_walk1_grf.xml"),
            "--coordinates", *(coordinates or ["hip_flexion_r", "hip_adduction_r", "hip_rotation_r",
                                               "knee_angle_r", "ankle_angle_r"]),
            "--window", *WINDOW, *extra]


def report(out, name):
    with open(os.path.join(out, f"validate-{name}.json")) as fh:
        return json.load(fh)


def failing(rep, group=None):
    return {(c["group"], c["subject"]): c["detail"] for c in rep["checks"]
            if not c["passed"] and (group is None or c["group"] == group)}


@needs_opensim
def test_gait10dof18musc_passes_the_path_and_fiber_checks(tmp_path, capsys):
    """CI's share of the battery below (the solves are the nightly job's): the cheap groups
    on gait10dof18musc's 9 spanning muscles."""
    out = str(tmp_path / "v")
    rc = main(g10_args(None, "--checks", "span,moment_arms,curves,fibers", "--out", out))
    rep = report(out, "subject01_2015")
    assert rc == 0, failing(rep)
    assert {c["group"] for c in rep["checks"]} == {"span", "moment_arms", "curves", "fibers"}
    assert max(c["value"] for c in rep["checks"] if c["group"] == "moment_arms") < 1e-8


@pytest.mark.nightly  # about 75 s: the nightly test job's (pytest -m nightly); CI runs the check groups above
@needs_opensim
def test_gait10dof18musc_passes_the_whole_battery(tmp_path, capsys):
    out = str(tmp_path / "v")
    rc = main(g10_args(None, "--out", out))
    text = capsys.readouterr().out
    rep = report(out, "subject01_2015")
    assert rc == 0, failing(rep)
    assert "PASS" in text.splitlines()[-8] or "PASS" in text
    groups = {c["group"] for c in rep["checks"]}
    assert groups == {"span", "moment_arms", "curves", "fibers", "redundancy", "costate"}
    assert rep["muscles"] == ["hamstrings_r", "bifemsh_r", "glut_max_r", "iliopsoas_r", "rect_fem_r",
                              "vasti_r", "gastroc_r", "soleus_r", "tib_ant_r"]  # spanning muscles
    by = {(c["group"], c["check"], c["subject"]): c for c in rep["checks"]}
    # OpenSim's moment arms equal -dL/dq to far better than the threshold.
    assert max(c["value"] for c in rep["checks"] if c["group"] == "moment_arms") < 1e-8
    # Paper 001's numbers on this model: f3 and f4 agree; reserves well below 10 % of ID.
    assert by[("redundancy", "formulations 3 and 4 reach the same optimum", "f3 vs f4")]["value"] < 1e-3
    assert all(c["value"] < 0.02 for c in rep["checks"] if c["check"].startswith("peak reserve"))
    assert len([c for c in rep["checks"] if c["group"] == "costate"]) == 3
    html = open(os.path.join(out, "validate-subject01_2015.html")).read()
    assert "Best Practices" in html and "Zajac" in html  # every threshold with its source


@needs_opensim
def test_gait2392_fails_the_fiber_check_on_the_gluteus_maximus_and_semimembranosus(tmp_path):
    out = str(tmp_path / "v")
    rc = main(g2392_args("--checks", "span,moment_arms,curves,fibers", "--out", out))
    rep = report(out, "subject01")
    assert rc == 1
    assert len(rep["muscles"]) == 43
    bad = failing(rep)
    assert set(bad) == {("fibers", m) for m in ("semimem_r", "glut_max1_r", "glut_max2_r", "glut_max3_r")}
    assert all("too short" in why for why in bad.values())


#: gait2392's sagittal-plane muscles of the right leg without the four whose fibers fail
#: (above). With fewer (12: one vastus, no adductors) the knee reserve reached 10.0 % of the
#: peak knee torque and the hot and arbitrary starts differed by 1.1e-3: validation fails.
GAIT2392_SAGITTAL = ["semiten_r", "bifemlh_r", "bifemsh_r", "add_mag1_r", "add_mag2_r", "add_mag3_r",
                     "glut_med3_r", "iliacus_r", "psoas_r", "rect_fem_r", "sar_r", "tfl_r", "vas_med_r",
                     "vas_int_r", "vas_lat_r", "med_gas_r", "lat_gas_r", "soleus_r", "tib_post_r",
                     "tib_ant_r", "per_long_r", "ext_dig_r"]


@pytest.mark.nightly  # 160-180 s: the nightly test job's (pytest -m nightly), not CI's
@needs_opensim
def test_gait2392_sagittal_muscles_pass_the_battery(tmp_path):
    """22 muscles, 3 coordinates, the default 100/200 intervals (about 160 s; at 50/100 the
    mesh accuracy, 0.0096, sits just under its 0.01 threshold, which is meant for 100/200);
    the costate check is tested on gait10dof18musc."""
    out = str(tmp_path / "v")
    rc = main(g2392_args("--muscles", *GAIT2392_SAGITTAL, "--checks",
                         "span,moment_arms,curves,fibers,redundancy", "--out", out, coordinates=SAGITTAL))
    rep = report(out, "subject01")
    assert rc == 0, failing(rep)
    assert sum(c["group"] == "redundancy" for c in rep["checks"]) == 14


def broken_copy(tmp_path) -> str:
    """gait10dof18musc with soleus_r's insertion moved onto the tibia (its path no longer
    crosses the ankle) and tib_ant_r's tendon slack length halved."""
    tree = ET.parse(os.path.join(G10, "subject01_2015.osim"))
    for el in tree.getroot().iter("Millard2012EquilibriumMuscle"):
        if el.get("name") == "soleus_r":
            for pp in el.iter("PathPoint"):
                if pp.findtext("body") == "calcn_r":
                    pp.find("body").text = "tibia_r"
                    pp.find("location").text = " -0.00237246 -0.38 0.00701851"
        if el.get("name") == "tib_ant_r":
            ls = el.find("tendon_slack_length")
            ls.text = repr(float(ls.text) / 2)
    path = tmp_path / "broken.osim"
    tree.write(path)
    return str(path)


@needs_opensim
def test_broken_copy_fails_naming_the_reasons(tmp_path, capsys):
    out = str(tmp_path / "v")
    muscles = ["hamstrings_r", "bifemsh_r", "glut_max_r", "iliopsoas_r", "rect_fem_r", "vasti_r",
               "gastroc_r", "soleus_r", "tib_ant_r"]
    rc = main(g10_args(broken_copy(tmp_path), "--muscles", *muscles, "--checks",
                       "span,moment_arms,curves,fibers", "--out", out))
    text = capsys.readouterr().out
    rep = report(out, "broken")
    assert rc == 1
    bad = failing(rep)
    assert set(bad) == {("span", "soleus_r"), ("fibers", "tib_ant_r")}
    assert "does not cross" in bad[("span", "soleus_r")]
    assert "over-stretched" in bad[("fibers", "tib_ant_r")]
    assert "soleus_r" in text and "tib_ant_r" in text and "FAIL" in text


def halved_slack_copy(tmp_path) -> str:
    """gait10dof18musc with every tendon slack length halved (every muscle over-stretched)."""
    tree = ET.parse(os.path.join(G10, "subject01_2015.osim"))
    for ls in tree.getroot().iter("tendon_slack_length"):
        ls.text = repr(float(ls.text) / 2)
    path = tmp_path / "halved_slack.osim"
    tree.write(path)
    return str(path)


@needs_opensim
def test_halved_slack_fails_fast_naming_the_fibres_and_the_skipped_solves(tmp_path, capsys):
    """The whole battery (no --checks): the fibre check fails, so the solves behind the
    redundancy and costate groups are skipped, saying why, and the verdict comes in the
    time of the cheap checks (before: no verdict after 60 minutes in the first hot start)."""
    import time

    out = str(tmp_path / "v")
    start = time.perf_counter()
    rc = main(g10_args(halved_slack_copy(tmp_path), "--out", out))
    wall = time.perf_counter() - start
    text = capsys.readouterr().out
    rep = report(out, "halved_slack")
    assert rc == 1 and wall < 120, wall
    bad = failing(rep)
    assert any(g == "fibers" for g, _ in bad) and all("over-stretched" in why or "too short" in why
                                                      for (g, _), why in bad.items() if g == "fibers")
    skipped = {c["group"]: c for c in rep["checks"] if c["skipped"]}
    assert set(skipped) == {"redundancy", "costate"}
    assert all("prerequisite checks failed: fibers" in c["detail"] and "--full" in c["detail"]
               for c in skipped.values())
    assert "skipped" in text and "FAIL" in text
    assert set(rep["wall_s"]) >= {"inputs", "span", "fibers"}
    html = open(os.path.join(out, "validate-halved_slack.html")).read()
    assert "Wall time per check group" in html and "skipped" in html


@pytest.mark.nightly  # about 2.5 min
@needs_opensim
def test_halved_slack_with_full_stops_at_ipopts_infeasibility(tmp_path):
    """--full runs the solves anyway, each stage under --time-limit: IPOPT reports both
    formulations infeasible from the hot start, and the other starts and meshes of each are
    skipped with that reason. The limit is several times what IPOPT takes on a quiet machine,
    so that a slower or loaded one gives the same verdict."""
    out = str(tmp_path / "v")
    rc = main(g10_args(halved_slack_copy(tmp_path), "--full", "--time-limit", "30", "--out", out))
    rep = report(out, "halved_slack")
    assert rc == 1
    conv = [c for c in rep["checks"] if c["group"] == "redundancy" and "converges" in c["check"]]
    assert len(conv) == 6 and not any(c["passed"] for c in conv)
    assert sum("Infeasible_Problem_Detected" in c["detail"] and "skipped" not in c["detail"] for c in conv) == 2
    assert sum(c["detail"].startswith("skipped: IPOPT reported formulation") for c in conv) == 4


@pytest.mark.parametrize("change, message", [
    (lambda a: a.__setitem__(a.index("--osim") + 1, "/nonexistent/model.osim"), "--osim: file"),
    (lambda a: a.__setitem__(a.index("--ik") + 1, "/nonexistent/trial.mot"), "--ik: file"),
    (lambda a: a.__setitem__(a.index("--grf") + 1, "/nonexistent/grf.xml"), "--grf: file"),
    (lambda a: a.__setitem__(a.index("--window") + 1, "9"), "T0 must be before T1"),
    (lambda a: (a.__setitem__(a.index("--window") + 1, "3"), a.__setitem__(a.index("--window") + 2, "4")),
     "outside the trial"),
    (lambda a: (a.__setitem__(a.index("--window") + 1, "1.0"), a.__setitem__(a.index("--window") + 2, "1.005")),
     "fewer than two samples"),
    (lambda a: a.__setitem__(a.index("--coordinates") + 1, "wrist_flexion_r"),
     "coordinates ['wrist_flexion_r'] are not columns"),
    (lambda a: a.extend(["--checks", "span,bogus"]), "unknown ['bogus']"),
    (lambda a: a.extend(["--intervals", "0"]), "--intervals must be > 0"),
])
def test_bad_input_is_a_clear_error(tmp_path, capsys, change, message):
    args = g10_args(None, "--out", str(tmp_path / "v"))
    change(args)
    assert main(args) == 2
    err = capsys.readouterr().err
    assert message in err, err


@needs_opensim
def test_muscle_not_in_model_and_unreadable_model(tmp_path, capsys):
    args = g10_args(None, "--muscles", "soleus_r", "deltoid_r", "--checks", "span", "--out",
                    str(tmp_path / "v"))
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "muscles ['deltoid_r'] are not in model" in err and "soleus_r" in err
    # A column of the trial that is not a coordinate of the model.
    lines = open(os.path.join(G10, "subject01_walk_IK.mot")).read().splitlines()
    head = next(i for i, line in enumerate(lines) if line.startswith("time"))
    lines[head] += "\twrist_flex_r"
    lines[head + 1:] = [line + "\t0" for line in lines[head + 1:] if line.strip()]
    ik = tmp_path / "ik_extra.mot"
    text = "\n".join(lines) + "\n"
    n_col = len(lines[head].split("\t"))
    ik.write_text("\n".join(f"nColumns={n_col}" if line.startswith("nColumns=") else line
                            for line in text.splitlines()) + "\n")
    args = g10_args(None, "--checks", "span", "--out", str(tmp_path / "v"))
    args[args.index("--ik") + 1] = str(ik)
    args[args.index("--coordinates") + 1:args.index("--coordinates") + 2] = ["hip_flexion_r", "wrist_flex_r"]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "coordinates ['wrist_flex_r'] are not in model" in err, err
    bad = tmp_path / "bad.osim"
    bad.write_text("<OpenSimDocument><Model name='x'><unclosed></OpenSimDocument>")
    assert main(g10_args(str(bad), "--checks", "span", "--out", str(tmp_path / "v"))) == 2
    err = capsys.readouterr().err
    assert "could not be loaded by OpenSim" in err and "bad.osim" in err


def test_validate_needs_exactly_one_model_kind(capsys):
    assert main(["validate"]) == 2
    assert "exactly one of --mjcf" in capsys.readouterr().err
    assert main(["validate", "--osim", "m.osim"]) == 2
    assert "--osim needs --ik, --grf, --coordinates" in capsys.readouterr().err


@needs_opensim
def test_worker_curve_checks_for_other_muscle_classes():
    """DeGrooteFregly2016Muscle's curves through its calc* functions pass; a Thelen2003Muscle's
    are not exposed by the API and are reported as not checked (in the worker's process)."""
    import subprocess
    import sys

    here = os.path.join(os.path.dirname(__file__), os.pardir, "formulations", "opensim")
    code = (
        "import json, sys, opensim as osim\n"
        f"sys.path.insert(0, {os.path.abspath(here)!r})\n"
        "import id_worker as w\n"
        "m = osim.DeGrooteFregly2016Muscle(); m.setName('p'); m.set_optimal_fiber_length(0.1)\n"
        "m.set_tendon_slack_length(0.2); m.set_max_isometric_force(1000); m.finalizeFromProperties()\n"
        "t = osim.Thelen2003Muscle(); t.setName('t')\n"
        "print(json.dumps([w.curve_checks(osim, m), w.curve_checks(osim, t)]))\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    dgf, thelen = json.loads(proc.stdout.strip().splitlines()[-1])
    assert dgf["class"] == "DeGrooteFregly2016Muscle" and len(dgf["curves"]) == 4
    assert all(c["ok"] for c in dgf["curves"])
    assert thelen["curves"] == [] and "not exposed" in thelen["source"]


@needs_opensim
def test_a_release_against_the_last_one(tmp_path, capsys):
    """Issue 29, ``--osim NEW --against OLD`` on the same trial: gait10dof18musc against itself
    is not worse and moves no path; a copy with rect_fem_r's origin moved 2 cm lists that
    muscle's path change (length and moment arm at the trial's postures) and no other."""
    old = os.path.join(G10, "subject01_2015.osim")
    rc = main(g10_args(old, "--checks", "span,moment_arms,fibers", "--against", old, "--out", str(tmp_path / "a")))
    text = capsys.readouterr().out
    assert rc == 0 and "not worse (0 worse, 0 better, 0 path changes)" in text, text
    edited = tmp_path / "subject01_2015.osim"
    xml = open(old).read()
    point = "<location> -0.0302251 -0.0318644 0.0991793</location>"  # rect_fem_r-P1
    assert xml.count(point) == 1
    edited.write_text(xml.replace(point, "<location> -0.0102251 -0.0318644 0.0991793</location>"))
    rc = main(g10_args(str(edited), "--checks", "span,moment_arms,fibers", "--against", old,
                       "--out", str(tmp_path / "b")))
    text = capsys.readouterr().out
    paths = [line for line in text.splitlines() if line.startswith("  path: ")]
    assert len(paths) == 1 and paths[0].startswith("  path: rect_fem_r: length moved by up to"), text
    assert rc == 0 and "not worse (0 worse" in text, text  # a moved path is listed for the releaser, not a verdict


@needs_opensim
@pytest.mark.skipif(not (DATA / "opensim-models" / "tug_of_war").is_dir(), reason="needs ../shared/data/opensim-models")
def test_the_forward_group_runs_the_model_through_the_import_against_opensim():
    """``forward`` (issue 41: validate --osim uses the import): Tug_of_War's short ramp on our
    forms against OpenSim's own simulation (0.11 mm RMS, under 1 mm), and both muscles equal
    OpenSim's along its trajectory; on a model the import cannot read the group fails with the
    reason."""
    from mskbench.bench.validate.osim import forward_checks

    checks = forward_checks(DATA / "opensim-models" / "tug_of_war" / "Tug_of_War_Millard.osim", log=lambda m: None)
    form = [c for c in checks if c.unit == "mm"]
    assert len(form) == 1 and form[0].passed and 0 < form[0].value < 1.0 and not form[0].inconclusive
    assert not any(c.unit == "deg" for c in checks)  # a slider: no rotation to judge
    muscles = [c for c in checks if c.unit == "F_max"]
    assert [c.subject for c in muscles] == ["RightMuscle", "LeftMuscle"] and all(c.passed for c in muscles)
