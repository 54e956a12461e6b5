"""Sweep definitions and their summaries: max stable step, step for 0.1 deg, bad input."""

import pytest

from bench.sweeps import ERROR_CEILING_DEG, Sweep, sweep_summary
from bench.harness.suites import SUITES, get_suite, steps_125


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


def test_nothing_stable():
    sw = Sweep("kick", "explicit", "rk4", (1e-2,))
    rows = sweep_summary(sw, [_o(1e-2, False, None)])
    assert _metric(rows, "max_stable_step_s").status == "unstable"


def test_steps_125():
    assert steps_125(1e-5, 2e-4) == (1e-5, 2e-5, 5e-5, 1e-4, 2e-4)


def test_suites_cover_every_problem_form_and_method():
    from bench.methods import METHODS
    from formulations import PROBLEMS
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
