"""The curve checks of ``mskbench validate --osim`` on curves with known defects."""

import math

import pytest

from mskbench.formulations.muscles.curve_checks import check_curve


def orders(res):
    return [d["order"] for d in res["discontinuities"]]


def test_smooth_monotone_curve_passes():
    res = check_curve("exp", lambda x: math.exp(3 * x), 0.0, 2.0, monotone=True)
    assert res["ok"] and not res["discontinuities"] and not res["negative_stiffness"]


def test_jump_in_value_is_found_and_located():
    res = check_curve("step", lambda x: x + (0.01 if x > 0.3137 else 0.0), 0.0, 1.0)
    assert not res["ok"] and orders(res) == [0]
    assert res["discontinuities"][0]["x"] == pytest.approx(0.3137, abs=1e-9)
    assert res["discontinuities"][0]["jump"] == pytest.approx(0.01, rel=1e-6)


def test_kink_on_a_grid_point_is_a_jump_in_slope():
    res = check_curve("abs", lambda x: abs(x - 0.4), 0.0, 1.0)  # 0.4 is a grid point
    assert not res["ok"] and 1 in orders(res)
    assert res["discontinuities"][0]["x"] == pytest.approx(0.4, abs=1e-4)


@pytest.mark.parametrize("analytic", [True, False])
def test_c1_curve_with_a_curvature_jump_fails(analytic):
    """An exponential toe joined to a linear region with matching slope (Thelen-style
    tendon): C1 but not C2."""
    k, e0 = 40.0, 0.04
    f = lambda x: math.exp(k * (x - 1)) - 1 if x < 1 + e0 else \
        k * math.exp(k * e0) * (x - 1 - e0) + math.exp(k * e0) - 1
    d1 = lambda x: k * math.exp(k * (x - 1)) if x < 1 + e0 else k * math.exp(k * e0)
    d2 = lambda x: k * k * math.exp(k * (x - 1)) if x < 1 + e0 else 0.0
    res = check_curve("toe", f, 0.99, 1.1, d1=d1 if analytic else None, d2=d2 if analytic else None,
                      monotone=True)
    assert not res["ok"] and orders(res) == [2]
    assert res["discontinuities"][0]["x"] == pytest.approx(1 + e0, abs=1e-3)
    assert not res["negative_stiffness"]


def test_negative_stiffness_is_found():
    res = check_curve("dip", lambda x: x - 0.3 * math.sin(8 * x), 0.0, 1.0, monotone=True)
    assert not res["ok"] and res["negative_stiffness"] and res["min_slope"] < 0
    assert check_curve("dip", lambda x: x - 0.3 * math.sin(8 * x), 0.0, 1.0)["ok"]  # C2 though


def test_non_finite_values_fail_and_bad_domain_is_refused():
    res = check_curve("log", lambda x: math.log(x) if x > 0.5 else float("nan"), 0.0, 1.0)
    assert not res["ok"] and res["nonfinite"]
    with pytest.raises(ValueError, match="domain"):
        check_curve("x", lambda x: x, 1.0, 1.0)


def test_solver_curves_pass():
    """The De Groote 2016 curves the redundancy problem uses are C2 and monotone where needed."""
    from mskbench.bench.validate.osim import _solver_curve_checks

    res = _solver_curve_checks(None)
    assert [c["name"] for c in res["curves"]] == ["active_force_length", "passive_force_length",
                                                 "force_velocity", "tendon_force_length"]
    assert all(c["ok"] for c in res["curves"]), res
