"""The stiff reference: independent stiff solvers agree; misuse is rejected."""

import numpy as np
import pytest

from mskbench.formulations import PROBLEMS, cached_form, get_problem
from mskbench.reference import stiff_reference


@pytest.mark.parametrize("name", list(PROBLEMS))
def test_radau_and_bdf_agree(name):
    p = get_problem(name)
    sc = p.scenario("ramp_short" if "ramp_short" in p.scenarios else None)  # stiff_arm's 4 s test: nightly's
    a = stiff_reference(cached_form(name, "explicit"), sc, method="Radau")
    b = stiff_reference(cached_form(name, "explicit"), sc, method="BDF", rtol=1e-11, atol=1e-11)
    assert a.success and b.success
    t = np.linspace(0, sc.duration, 201)
    diff = np.degrees(np.max(np.abs(a(t)[:, :p.n_dof] - b(t)[:, :p.n_dof])))
    print(f"{name}: max |Radau - BDF| = {diff:.3g} deg")
    assert diff < 1e-5


def test_reference_rejects_implicit_form_and_bad_tolerance():
    p = get_problem("kick")
    with pytest.raises(ValueError, match="explicit form"):
        stiff_reference(cached_form("kick", "implicit"), p.scenario())
    with pytest.raises(ValueError, match="rtol"):
        stiff_reference(cached_form("kick", "explicit"), p.scenario(), rtol=0.0)


def test_dense_output_outside_span_rejected():
    p = get_problem("single_mtu")
    ref = stiff_reference(cached_form("single_mtu", "explicit"), p.scenario(), rtol=1e-6, atol=1e-6)
    with pytest.raises(ValueError, match="outside the reference span"):
        ref([p.scenario().duration + 1.0])
