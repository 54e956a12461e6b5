"""Scenario and excitation-schedule validation."""

import numpy as np
import pytest

from mskbench.formulations.model.scenario import ExcitationSchedule, Scenario


def test_piecewise_linear_and_held():
    s = ExcitationSchedule((0.0, 1.0), ((0.0, 1.0), (1.0, 0.0)))
    np.testing.assert_allclose(s(0.25), [0.25, 0.75])
    np.testing.assert_allclose(s(5.0), [1.0, 0.0])
    assert s.breakpoints(2.0) == [1.0]


@pytest.mark.parametrize("values", [((0.0,), (1.2,)), ((-0.1,), (0.5,)), ((float("nan"),), (0.5,))])
def test_excitation_outside_unit_interval_rejected(values):
    with pytest.raises(ValueError, match=r"excitation values must lie in \[0, 1\]"):
        ExcitationSchedule((0.0, 1.0), values)


def test_bad_times_and_duration_rejected():
    with pytest.raises(ValueError, match="excitation times"):
        ExcitationSchedule((0.0, 0.0), ((0.1,), (0.2,)))
    with pytest.raises(ValueError, match="duration"):
        Scenario("s", "", 0.0, (0.0,), ExcitationSchedule((0.0,), ((0.1,),)))
