"""The OpenSim inverse-dynamics pipeline (subprocess) and paper 001's simple model."""

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from conftest import DATA, data_marks
from mskbench.formulations.collocation import CollocationSolver
from mskbench.formulations.ocp.redundancy import (DataUnavailable, arbitrary_guess, load_redundancy_data,
    redundancy_problem)
from mskbench.formulations.ocp.redundancy.data import read_opensim_table
from mskbench.formulations.ocp.redundancy.opensim_inputs import opensim_redundancy_data
from mskbench.formulations.ocp.redundancy.problem import reserve_torques
from mskbench.formulations.ocp.redundancy.problems import GAIT10DOF18MUSC

G10 = DATA / "opensim-models" / "gait10dof18musc"
pytestmark = data_marks("opensim-models", "gait10dof18musc")


@pytest.fixture(scope="module")
def g10(tmp_path_factory):
    return load_redundancy_data("gait10dof18musc_redundancy", str(DATA),
                                cache_dir=str(tmp_path_factory.mktemp("osim")))


def test_inverse_dynamics_matches_opensim_reference(g10):
    labels, table, _ = read_opensim_table(G10 / "subject01_walk_ID.sto")
    for k, c in enumerate(g10.coordinates):
        ref = np.interp(g10.time, table[:, 0], table[:, labels.index(f"{c}_moment")])
        assert np.sqrt(np.mean((ref - g10.joint_torque[k]) ** 2)) < 0.01, c  # N m
        assert np.max(np.abs(ref)) > 50.0


def test_window_is_one_cycle_plus_five_samples(g10):
    # Right heel strikes at about 0.618 s and 1.853 s (shared/README), IK at 60 Hz.
    assert abs(g10.cycle[0] - 0.618) < 1 / 60 and abs(g10.cycle[1] - 1.853) < 1 / 60
    assert abs(g10.cycle[0] - g10.window[0] - 5 / 60) < 1e-6
    assert abs(g10.window[1] - g10.cycle[1] - 5 / 60) < 1e-6


def test_muscle_parameters_are_the_model_files(g10):
    # Read the .osim XML independently of OpenSim.
    root = ET.parse(G10 / "subject01_2015.osim").getroot()
    for i, name in enumerate(g10.muscles):
        el = next(e for e in root.iter() if e.tag.endswith("Muscle") and e.get("name") == name)
        assert float(el.findtext("max_isometric_force")) == g10.param("max_isometric_force")[i]
        assert float(el.findtext("optimal_fiber_length")) == pytest.approx(
            g10.param("optimal_fiber_length")[i], rel=1e-12)
        assert float(el.findtext("tendon_slack_length")) == pytest.approx(
            g10.param("tendon_slack_length")[i], rel=1e-12)


def test_moment_arms_and_velocities(g10):
    i = g10.muscles.index
    k = g10.coordinates.index
    d = g10.moment_arm
    # Signs from anatomy: soleus plantarflexes (negative ankle arm), tibialis anterior
    # dorsiflexes, vasti extend the knee (OpenSim's knee_angle is positive in extension),
    # iliopsoas flexes the hip; uniarticular muscles have no arm elsewhere.
    assert np.all(d[i("soleus_r"), k("ankle_angle_r")] < 0)
    assert np.all(d[i("tib_ant_r"), k("ankle_angle_r")] > 0)
    assert np.all(d[i("vasti_r"), k("knee_angle_r")] > 0)
    assert np.all(d[i("iliopsoas_r"), k("hip_flexion_r")] > 0)
    assert np.max(np.abs(d[i("soleus_r"), k("hip_flexion_r")])) < 1e-9
    # Lengthening speed = d(length)/dt (central differences on the 60 Hz samples).
    fd = np.gradient(g10.mtu_length, g10.time, axis=1)
    assert np.max(np.abs(fd[:, 2:-2] - g10.mtu_velocity[:, 2:-2])) < 0.02  # m/s


def test_bad_input_names_the_item(tmp_path):
    model, ik, xml = (G10 / "subject01_2015.osim", G10 / "subject01_walk_IK.mot",
                      G10 / "subject01_walk_grf.xml")
    with pytest.raises(ValueError, match=r"coordinates \['knee_r'\] are not columns"):
        opensim_redundancy_data("x", model, ik, xml, ["knee_r"], ["vasti_r"], (0.6, 1.0), (0.7, 0.9))
    with pytest.raises(ValueError, match=r"muscles \['quads_r'\] are not in model"):
        opensim_redundancy_data("x", model, ik, xml, ["knee_angle_r"], ["quads_r"], (0.6, 1.0),
                                (0.7, 0.9))
    with pytest.raises(ValueError, match=r"window \(2, 3\) s lies outside the trial"):
        opensim_redundancy_data("x", model, ik, xml, ["knee_angle_r"], ["vasti_r"], (2.0, 3.0),
                                (2.1, 2.9))
    with pytest.raises(FileNotFoundError, match="model: file .*nope.osim"):
        opensim_redundancy_data("x", tmp_path / "nope.osim", ik, xml, ["knee_angle_r"], ["vasti_r"],
                                (0.6, 1.0), (0.7, 0.9))
    with pytest.raises(ValueError, match=r"span none of the coordinates"):
        opensim_redundancy_data("x", model, ik, xml, ["ankle_angle_r"], ["vasti_r", "soleus_r"],
                                (0.6, 1.0), (0.7, 0.9))


def test_missing_data_directory_is_reported(monkeypatch):
    monkeypatch.delenv("MSKBENCH_DATA", raising=False)
    with pytest.raises(DataUnavailable, match="--data DIR or set MSKBENCH_DATA"):
        load_redundancy_data(GAIT10DOF18MUSC.name, None)


def test_simple_model_formulation3_from_arbitrary_start(g10):
    # Paper 001 Table 1: formulation 3 converges from the arbitrary guess, optimal value
    # 0.3339, reserves below 1 N m. Our inputs differ (see the report), so the value is
    # checked loosely; measured here 0.3235.
    ocp = redundancy_problem(g10, 3, 0.01)
    res = CollocationSolver(ocp, "lgr3", 100).solve(arbitrary_guess(ocp))
    assert res.success, res.return_status
    assert 0.28 < res.objective < 0.38
    assert np.max(np.abs(reserve_torques(g10, res))) < 1.0


def test_malformed_model_is_named(tmp_path):
    bad = tmp_path / "broken.osim"
    bad.write_text("<OpenSimDocument><Model name='x'><BodySet><objects><Body name=")
    with pytest.raises(ValueError, match="broken.osim could not be loaded by OpenSim"):
        opensim_redundancy_data("x", bad, G10 / "subject01_walk_IK.mot", G10 / "subject01_walk_grf.xml",
                                ["knee_angle_r"], ["vasti_r"], (0.6, 1.0), (0.7, 0.9))
    bad_ik = tmp_path / "broken.mot"
    bad_ik.write_text("time\tknee_angle_r\n0 1\n")
    with pytest.raises(ValueError, match="broken.mot.*endheader"):
        opensim_redundancy_data("x", G10 / "subject01_2015.osim", bad_ik, G10 / "subject01_walk_grf.xml",
                                ["knee_angle_r"], ["vasti_r"], (0.6, 1.0), (0.7, 0.9))


def test_opensim_writes_no_log_beside_the_model(tmp_path):
    """The pipeline's OpenSim runs leave nothing beside the user's model (OpenSim's tools
    change into its directory, where its default log file would land)."""
    import shutil

    model = tmp_path / "model"
    model.mkdir()
    for name in ("subject01_2015.osim", "subject01_walk_IK.mot", "subject01_walk_grf.mot", "subject01_walk_grf.xml"):
        shutil.copy(G10 / name, model / name)
    before = sorted(p.name for p in model.iterdir())
    opensim_redundancy_data("g10_copy", str(model / "subject01_2015.osim"), str(model / "subject01_walk_IK.mot"),
                            str(model / "subject01_walk_grf.xml"), ["hip_flexion_r", "knee_angle_r"],
                            ["hamstrings_r", "rect_fem_r"], (0.6, 0.8), (0.6, 0.8), cache_dir=str(tmp_path / "cache"))
    assert sorted(p.name for p in model.iterdir()) == before
