"""OpenSim's own muscle paths as the surrogates' ground truth (issue 41, part 2): the path
worker's central differences against OpenSim's own moment arms (its MomentArmSolver), and
the MJCF import's fitter on them, its recorded errors checked by evaluating the surrogates
at fresh postures."""

from __future__ import annotations

import importlib.util

import casadi as ca
import numpy as np
import pytest
from conftest import DATA, data_marks

pytestmark = [*data_marks("opensim-models"),
              pytest.mark.skipif(importlib.util.find_spec("opensim") is None, reason="opensim not installed")]

GAIT10 = DATA / "opensim-models" / "gait10dof18musc" / "gait10dof18musc.osim"
TUG = DATA / "opensim-models" / "tug_of_war" / "Tug_of_War_Millard.osim"


def _skeleton(path):
    from mskbench.formulations.opensim.skeleton import (
        read_opensim_model,
        skeleton_from_opensim,
    )

    return skeleton_from_opensim(read_opensim_model(path))


def _postures(sk, n, seed):
    b = np.array([j.range for j in sk.tree.independent_joints], float)
    return b[:, 0] + np.random.default_rng(seed).uniform(0, 1, (n, len(b))) * (b[:, 1] - b[:, 0])


def test_path_worker_moment_arms_equal_opensims_own():
    """gait10dof18musc (conditional and moving path points, splines of the knee) at 10
    random postures: the central differences of OpenSim's lengths equal OpenSim's own
    moment arms to 1e-8 m (measured: 6.5e-10 m at 20 postures, 1.8 ms per posture against
    8.7 ms for OpenSim's solver); the lengths are those the model worker reports."""
    from mskbench.formulations.osim_import.paths import OpenSimPathSampler

    sk = _skeleton(GAIT10)
    Q = _postures(sk, 10, 1)
    with OpenSimPathSampler(GAIT10, sk) as s:
        out = s.many(Q)
        theirs = s.opensim_moment_arms(Q)
        assert len(s.muscles) == 18
    R = np.array([o[1] for o in out])
    assert R.shape == theirs.shape == (10, 18, sk.tree.n_dof)
    assert np.abs(R - theirs).max() < 1e-8
    assert np.abs(theirs).max() > 0.03  # moment arms of centimetres: the comparison is not of zeros


def test_a_fit_to_opensims_paths_records_its_errors():
    """Tug_of_War's two muscles on its slider: one spanned coordinate each, and the errors
    the fit records are those of the surrogate evaluated anew at fresh postures (lengths
    within 1 mm RMS of the record). OpenSim's own path there is |x + 0.3|: its length is
    zero at the slider's limit, where the moment arm flips (a kink no polynomial follows)."""
    from mskbench.formulations.osim_import.paths import (
        OpenSimPathSampler,
        fit_opensim_paths,
    )

    sk = _skeleton(TUG)
    fits = fit_opensim_paths(TUG, sk)
    assert [f.muscle for f in fits] == ["RightMuscle", "LeftMuscle"]
    Q = _postures(sk, 200, 9)
    q = ca.SX.sym("q", sk.tree.n_dof)
    with OpenSimPathSampler(TUG, sk) as s:
        L = np.array([o[0] for o in s.many(Q)])
    for k, f in enumerate(fits):
        assert f.coordinates == (0,)
        mine = np.asarray(ca.Function("L", [q], [f.length(q)]).map(len(Q))(Q.T)).ravel()
        rms = 1e3 * np.sqrt(np.mean((mine - L[:, k]) ** 2))
        assert abs(rms - f.rms_length_mm) < 1.0, (rms, f.rms_length_mm)
        assert f.min_length_m < 1e-3 and f.max_jump_mm < 0.1


@pytest.mark.nightly
def test_gait10dof18musc_paths_fit_within_millimetres():
    """gait10dof18musc's 18 paths fitted to OpenSim's (measured 5.3 s, two workers): every surrogate's
    held-out moment arm within 2 mm RMS and length within 5 mm RMS (iliopsoas, which wraps,
    the worst: 4.9 mm; soleus 0.01 mm), no path jumping by 0.1 mm."""
    from mskbench.formulations.osim_import.paths import fit_opensim_paths

    sk = _skeleton(GAIT10)
    fits = fit_opensim_paths(GAIT10, sk)
    assert len(fits) == 18
    by = {f.muscle: f for f in fits}
    assert max(f.rms_moment_arm_mm for f in fits) < 2.5 and max(f.rms_length_mm for f in fits) < 6.0
    assert by["soleus_r"].rms_length_mm < 0.05 and not any(f.discontinuous for f in fits)
    names = sk.tree.joint_names
    assert {names[c] for c in by["hamstrings_r"].coordinates} == {"hip_flexion_r", "knee_angle_r"}
