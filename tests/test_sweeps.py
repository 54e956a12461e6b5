"""Sweep definitions and their summaries: max stable step, step for 0.1 deg, bad input."""

import pytest

from mskbench.bench.sweeps import ERROR_CEILING_DEG, Sweep, sweep_summary
from mskbench.bench.harness.suites import SUITES, get_suite, steps_125


def _o(step, stable, rms):
    return {"step": step, "status": "ok" if stable else "unstable", "stable": stable, "rms": rms,
            "per_step": 1e-5}


def _metric(rows, name):
    return next(r for r in rows if r.metric == name)


def test_max_stable_step_is_the_end_of_the_stable_prefix():
    sw = Sweep("kick", "explicit", "rk4", (1e-4, 1e-3, 1e-2, 2e-2))
    rows = sweep_summary(sw, [_o(1e-4, True, 1e-4), _o(1e-3, True, 1e-2), _o(1e-2, False, None),
                              _o(2e-2, True, 5.0)])  # a lucky island above an unstable step
    assert _metric(rows, "max_stable_step_s").value == 1e-3
    step = _metric(rows, "step_for_0p1deg_s")
    assert step.value is not None and "at least" in step.message  # 0.1 deg never exceeded


def test_step_for_target_is_interpolated_log_log():
    sw = Sweep("kick", "implicit", "rosenbrock1", (1e-3, 1e-2))
    rows = sweep_summary(sw, [_o(1e-3, True, 0.01), _o(1e-2, True, 1.0)])  # slope 2
    assert _metric(rows, "step_for_0p1deg_s").value == pytest.approx(10 ** -2.5)


def test_step_for_target_follows_the_error_up_from_the_smallest_step():
    # errors cancelling at one large step (a first-order method across a hard switch:
    # 0.23 deg at 1 ms, 0.70 at 5 ms, 0.09 at 20 ms) do not make 20 ms the 0.1 deg step
    sw = Sweep("kick", "implicit", "rosenbrock1", (1e-4, 1e-3, 5e-3, 2e-2))
    rows = sweep_summary(sw, [_o(1e-4, True, 0.02), _o(1e-3, True, 0.23), _o(5e-3, True, 0.7),
                              _o(2e-2, True, 0.09)])
    step = _metric(rows, "step_for_0p1deg_s")
    assert 1e-4 < step.value < 1e-3
    assert "again at 0.02 s" in step.message
    assert _metric(rows, "cpu_per_sim_s_at_0p1deg").value == pytest.approx(1e-5 / step.value)
    rows = sweep_summary(sw, [_o(1e-4, True, 0.2), _o(1e-3, True, 0.05), _o(5e-3, True, 0.7),
                              _o(2e-2, True, 0.09)])
    step = _metric(rows, "step_for_0p1deg_s")
    assert step.value is None and "smallest stable step" in step.message


def test_nothing_stable():
    sw = Sweep("kick", "explicit", "rk4", (1e-2,))
    rows = sweep_summary(sw, [_o(1e-2, False, None)])
    assert _metric(rows, "max_stable_step_s").status == "unstable"


def test_steps_125():
    assert steps_125(1e-5, 2e-4) == (1e-5, 2e-5, 5e-5, 1e-4, 2e-4)


def test_suites_cover_every_problem_form_and_method():
    from mskbench.bench.methods import METHODS
    from mskbench.formulations import PROBLEMS
    for name in SUITES:
        sweeps = get_suite(name)
        for p in PROBLEMS:
            assert {s.method for s in sweeps if getattr(s, "problem", None) == p} == set(METHODS), (name, p)
    assert ERROR_CEILING_DEG > 0


@pytest.mark.parametrize("kwargs,needle", [
    (dict(steps=()), "step list is empty"),
    (dict(steps=(1e-3, 5.0)), "longer than the scenario"),
    (dict(steps=(0.0,)), "step must be"),
    (dict(form="implicit"), "integrates the explicit form"),
    (dict(method="rk45"), "unknown method"),
])
def test_bad_sweeps_rejected(kwargs, needle):
    args = dict(problem="kick", form="explicit", method="rk4", steps=(1e-3,))
    args.update(kwargs)
    with pytest.raises(ValueError, match=needle):
        Sweep(**args)


def test_nightly_runs_paper000_on_das3():
    """The nightly suite holds paper 000's experiment on DAS3: Rosenbrock-1 at the paper's 3 and
    6 ms and between them, explicit steps from 1 us, ode23's pair at MATLAB's defaults, and
    the DAS3 study (recorded as skipped without --data, not failed: tested in test_das3)."""
    from mskbench.bench.harness.suites import nightly
    from mskbench.bench.studies import AdaptiveStudy, Das3Study

    items = nightly()
    ros = [i for i in items if getattr(i, "problem", None) == "das3" and getattr(i, "method", None) == "rosenbrock1"]
    assert len(ros) == 1 and ros[0].scenario == "paper000" and {3e-3, 4e-3, 6e-3} <= set(ros[0].steps)
    euler = next(i for i in items if getattr(i, "problem", None) == "das3" and getattr(i, "method", None) == "explicit_euler")
    assert min(euler.steps) == 1e-6
    assert any(isinstance(i, Das3Study) and i.scenario == "paper000" for i in items)
    adaptive = next(i for i in items if isinstance(i, AdaptiveStudy) and i.problems == ("das3",))
    assert ("scipy_rk23", 1e-3, 1e-6) in adaptive.runs
    for variant in ("das3_2019", "das3_osim"):  # the other path sets: Rosenbrock-1 and the study
        assert [i.method for i in items if getattr(i, "problem", None) == variant and hasattr(i, "method")] == ["rosenbrock1"]
        assert any(isinstance(i, Das3Study) and i.problem == variant for i in items)


def test_das3_without_its_data_is_skipped_with_the_reason(tmp_path, monkeypatch):
    """A user's clone without the DAS3 files: the study's rows and the adaptive study's are
    'skipped' with what to pass, never failures; the sweeps' durations need no data."""
    from mskbench.bench.studies import AdaptiveStudy, Das3Study
    from mskbench.formulations.catalog import _data_problem, scenario_duration

    monkeypatch.setenv("MSKBENCH_DATA", str(tmp_path))
    _data_problem.cache_clear()
    assert scenario_duration("das3", "paper000") == 4.0 and scenario_duration("das3", "paper000_short") == 0.3
    rows = [r for batch, _ in Das3Study().run(cache_dir=str(tmp_path / "refs"), log=lambda *a: None) for r in batch]
    rows += [r for batch, _ in AdaptiveStudy(problems=("das3",), scenario="paper000").run(
        cache_dir=str(tmp_path / "refs"), log=lambda *a: None) for r in batch]
    assert rows and {r.status for r in rows} == {"skipped"}
    assert all("das3/das3.osim" in r.message and "--data" in r.message for r in rows)
    rows = [r for batch, _ in Das3Study(problem="das3_2019").run(cache_dir=str(tmp_path / "refs"), log=lambda *a: None)
            for r in batch]
    assert {r.status for r in rows} == {"skipped"} and all("musclepoly_2019.txt" in r.message for r in rows)
    assert {r.case_id for r in rows} <= {"das3_2019/checks", "das3_2019/paper000/experiment"}
