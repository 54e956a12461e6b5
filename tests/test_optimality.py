"""Optimality studies: post-optimality (Table 5 analogue), static-dynamic limit, the
time-optimal kick of paper 002, and the OpenSim cross-checks."""

import math

import pytest

from mskbench.bench.studies.optimality import KickStudy, LimitStudy, PostOptimalityStudy
from conftest import DATA, needs_data


def _rows(study, *args):
    return [r for rows, _ in study.run(*args, log=lambda *a: None) for r in rows]


def test_discrete_sensitivity_matches_finite_differences_on_kick_redundancy():
    rows = _rows(PostOptimalityStudy("kick_redundancy", n_intervals=40, muscles=("muscle2", "muscle3")))
    by = {}
    for r in rows:
        by.setdefault(r.case_id, {})[r.metric] = r.value
    muscles = [c for c in by if c.endswith(("muscle2", "muscle3"))]
    assert len(muscles) == 4  # two muscles x formulations 3 and 4
    for c in muscles:
        m = by[c]
        # The bound multiplier is dJ/da0 of the NLP: central differences with a small delta
        # reproduce it (measured: agreement to 4 digits).
        assert abs(m["discrete_sensitivity"] - m["fd_sensitivity_small_delta"]) < \
            1e-3 * abs(m["fd_sensitivity_small_delta"]) + 1e-7, (c, m)
        assert m["costate"] is not None and math.isfinite(m["costate"])


def test_perturbation_must_be_positive():
    with pytest.raises(ValueError, match="delta .* must be a positive number"):
        PostOptimalityStudy("kick_redundancy", delta=0.0)


def test_static_dynamic_limit_brings_solutions_together():
    rows = {r.case_id.rsplit("/", 1)[-1]: r for r in _rows(LimitStudy("kick_redundancy", n_intervals=30))
            if r.metric == "rms_static_dynamic"}
    assert rows["original"].status == rows["limit"].status == "ok"
    # Paper 001: 0.0223 -> 0.0027 on gait10dof18musc; measured here on kick_redundancy
    # 0.0106 -> 0.0010 (30 intervals; static optimisation with the tendon-force bound).
    assert rows["limit"].value < 0.3 * rows["original"].value


def test_time_optimal_kick_sizes_match_paper_002():
    rows = _rows(KickStudy(forms=("explicit", "implicit"), schemes=("trapezoidal", "lgr3"),
                           grid_points=(10, 60), repeats=1))
    by = {}
    for r in rows:
        by.setdefault(r.case_id, {})[r.metric] = r.value
    assert all(v["converged"] == 1.0 for v in by.values()), by
    # Paper 002 Fig. 7: 10 grid points -> 129 variables, 81 constraints; 60 -> 531 constraints
    # (9 defects x 59 intervals) with the trapezoidal (compressed) scheme on the explicit form.
    assert by["kick_time_optimal/explicit/trapezoidal/G=10"]["n_free_variables"] == 129
    assert by["kick_time_optimal/explicit/trapezoidal/G=10"]["n_constraints"] == 81
    assert by["kick_time_optimal/explicit/trapezoidal/G=60"]["n_constraints"] == 531
    tf = [by[f"kick_time_optimal/{f}/lgr3/G=60"]["tf_s"] for f in ("explicit", "implicit")]
    assert abs(tf[0] - tf[1]) < 1e-6 and 0.3 < tf[0] < 0.6  # measured 0.4377 s


needs_opensim_data = needs_data("opensim-core-moco-tests")


def test_opensim_activation_defect_is_detected():
    from mskbench.formulations.ocp.redundancy.moco import activation_cross_check

    out = activation_cross_check(((0.015, 0.06), (0.1, 0.06)))
    assert out["defect_detected"]
    first, second = out["muscles"]
    assert first["rel_diff"] < 1e-9  # the first muscle evaluated is right
    assert second["expected"] == pytest.approx(10.3067, abs=1e-4)  # eqs. 1-2 at tau_a = 0.1 s
    assert second["opensim"] == pytest.approx(first["opensim"], rel=1e-12)  # the defect
    alone = activation_cross_check(((0.1, 0.06),))  # one muscle per process: OpenSim is right
    assert not alone["defect_detected"]


@pytest.mark.nightly  # about 65 s: the nightly suite runs the same comparison (MocoPeerTestStudy)
@needs_opensim_data
def test_moco_reproduces_its_own_test_and_ours_is_close(tmp_path):
    from mskbench.bench.studies.moco import MocoPeerTestStudy

    rows = {(r.case_id.rsplit("/", 1)[-1], r.metric): r for r in
            _rows(MocoPeerTestStudy(), str(DATA), str(tmp_path))}
    moco = rows[("MocoInverse", "rms_controls_vs_stored")]
    assert moco.status == "ok" and moco.value < 1e-2  # Moco's own acceptance
    ours = rows[("ours", "rms_excitation_diff_vs_stored")]
    assert ours.status == "ok", ours.message
    # Measured 0.027: the remaining differences are listed in the study's params.
    assert ours.value < 0.06
    assert rows[("ours", "objective_rel_diff_vs_stored")].value < 0.1


def test_missing_opensim_is_a_clear_error(tmp_path):
    import shutil

    from mskbench.formulations.ocp.redundancy.moco import OpenSimUnavailable, activation_cross_check

    # An interpreter without the opensim package (the system Python, or a bare venv).
    bare = shutil.which("python3", path="/usr/bin:/bin")
    if bare is None:
        import subprocess
        import sys
        subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(tmp_path / "v")], check=True)
        bare = str(tmp_path / "v" / "bin" / "python")
    with pytest.raises(OpenSimUnavailable, match=r"pip install 'mskbench\[opensim\]'"):
        activation_cross_check(python=bare)
