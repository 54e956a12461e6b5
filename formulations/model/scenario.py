"""A scenario: an initial state and an excitation schedule over a time span."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, replace

import numpy as np


@dataclass(frozen=True)
class ExcitationSchedule:
    """Piecewise-linear excitations, held constant after the last breakpoint.

    Attributes
    ----------
    times : tuple of float, s
        Strictly increasing breakpoints, the first at 0.
    values : tuple of tuples of float
        ``values[k][i]`` is muscle i's excitation at ``times[k]``, in [0, 1].
    """

    times: tuple[float, ...]
    values: tuple[tuple[float, ...], ...]

    def __post_init__(self):
        t = np.asarray(self.times, float)
        if t.ndim != 1 or t.size < 1 or not np.all(np.isfinite(t)) or t[0] != 0.0 or np.any(np.diff(t) <= 0):
            raise ValueError(f"excitation times must be finite, start at 0 and increase strictly; "
                             f"got {self.times!r}")
        v = np.asarray(self.values, float)
        if v.ndim != 2 or v.shape[0] != t.size:
            raise ValueError(f"excitation values must have one row per breakpoint ({t.size}); got "
                             f"shape {v.shape}")
        if not np.all(np.isfinite(v)) or np.any(v < 0) or np.any(v > 1):
            bad = v[~(np.isfinite(v) & (v >= 0) & (v <= 1))]
            raise ValueError(f"excitation values must lie in [0, 1]; found {bad.tolist()}. "
                             f"Excitations are normalised neural drive: clip or rescale them.")

        object.__setattr__(self, "_t", t)
        object.__setattr__(self, "_v", v)

    @property
    def n_controls(self) -> int:
        return len(self.values[0])

    def __call__(self, t: float) -> np.ndarray:
        """Excitations at time t (s), shape (n_controls,)."""
        tt, v = self._t, self._v
        if t <= tt[0]:
            return v[0].copy()
        if t >= tt[-1]:
            return v[-1].copy()
        k = int(np.searchsorted(tt, t, side="right")) - 1
        w = (t - tt[k]) / (tt[k + 1] - tt[k])
        return v[k] + w * (v[k + 1] - v[k])

    def breakpoints(self, t_end: float) -> list[float]:
        """Times in (0, t_end) where the schedule has a kink (integrators should stop there)."""
        return [t for t in self.times if 0 < t < t_end]


@dataclass(frozen=True)
class Scenario:
    """An initial state, an excitation schedule and a duration.

    Attributes
    ----------
    name, description : str
    duration : float, s
    initial_state : tuple of float
        In the problem's state layout (see :mod:`formulations.model.problem`).
    excitation : ExcitationSchedule
    """

    name: str
    description: str
    duration: float
    initial_state: tuple[float, ...]
    excitation: ExcitationSchedule

    def __post_init__(self):
        if not (isinstance(self.duration, (int, float)) and math.isfinite(self.duration)
                and self.duration > 0):
            raise ValueError(f"scenario {self.name!r}: duration must be a finite number > 0 s, "
                             f"got {self.duration!r}")
        if not all(math.isfinite(v) for v in self.initial_state):
            raise ValueError(f"scenario {self.name!r}: initial_state has non-finite entries")


#: ``<scenario>_const<e>``: a scenario with every excitation held at e (see :func:`constant_variant`).
_CONSTANT = re.compile(r"(.+)_const([0-9.]+(?:e-?[0-9]+)?)")


def split_constant(name: str) -> tuple[str, float | None]:
    """(``<scenario>``, e) of a name ``<scenario>_const<e>``; (name, None) for any other name."""
    m = _CONSTANT.fullmatch(name)
    if m is None:
        return name, None
    return m.group(1), float(m.group(2))


def constant_name(scenario: str, level: float) -> str:
    """The name of ``scenario`` with every excitation held at ``level``."""
    return f"{scenario}_const{level:g}"


def constant_variant(scenario: Scenario, level: float, n_controls: int) -> Scenario:
    """``scenario`` (its start and duration) with every one of ``n_controls`` excitations held
    at ``level`` in [0, 1] from t = 0 (``mskbench simulate --excitation``)."""
    return replace(scenario, name=constant_name(scenario.name, level), excitation=ExcitationSchedule(
        times=(0.0,), values=((float(level),) * n_controls,)))
