"""Shared test helpers: random consistent states of a problem, paths to shared data."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from formulations.muscles.degroote2016 import DeGrooteMuscle
from formulations.muscles.spagele import SpageleMuscle

#: ../shared next to the repository (tests may read it; the product never does).
SHARED = Path(os.environ.get("MSKBENCH_SHARED", Path(__file__).resolve().parents[2] / "shared"))


def random_state(problem, rng, *, velocity_scale=2.0, stretch=0.004):
    """A random state inside the problem's coordinate bounds.

    Compliant fibers start from their equilibrium at a random activation in [0.1, 1]
    and are moved by up to ``stretch`` (normalised), so fiber velocities are non-zero.
    """
    q = np.array([rng.uniform(lo + 0.05 * (hi - lo), hi - 0.05 * (hi - lo))
                  for lo, hi in problem.coordinate_bounds])
    qd = rng.uniform(-velocity_scale, velocity_scale, problem.n_dof)
    x = problem.initial_state(q, qd, activation=0.5)
    for a, sl in zip(problem.actuators, problem.muscle_state_slices()):
        m = a.muscle
        act = rng.uniform(0.1, 1.0)
        if isinstance(m, SpageleMuscle):
            x[sl] = [act]
        elif isinstance(m, DeGrooteMuscle) and not m.rigid_tendon:
            L = float(problem._length_function(q)[problem.actuators.index(a)])
            eq = m.equilibrium_states(act, L)
            x[sl] = [act, eq[1] + rng.uniform(-stretch, stretch)]
        else:
            x[sl] = [act]
    return x


@pytest.fixture
def rng():
    return np.random.default_rng(20261212)
