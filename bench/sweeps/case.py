"""A fixed-step case and a sweep of them: their definitions, as frozen data.

A :class:`Case` is one fixed-step simulation (problem, form, method, step); a
:class:`Sweep` is the same (problem, form, method) over a list of steps, followed by a
summary case (:mod:`bench.sweeps.summary`). The constants below are the definitions the
package docstring states.
"""

from __future__ import annotations

from dataclasses import dataclass

from mskbench.formulations.catalog import default_scenario, scenario_duration
from mskbench.formulations.mujoco.base import VARIANTS

from ..methods import check_backend, check_step, require_form

#: Most fixed steps one case may take (``simulate --step`` refuses smaller steps): at the
#: cheapest step measured here (about 3 us on the built-in problems) that is 5 minutes of
#: CPU; the suites' smallest steps need at most 4e6 (stiff_arm, 1 us over 4 s).
MAX_STEPS = 1e8
#: Largest angle error (deg) a bounded run may have and still count as stable.
ERROR_CEILING_DEG = 10.0
#: Largest translation error (mm, slide joints) a bounded run may have and still count as
#: stable: about what 10 deg moves a point 6 cm from its joint (a slide's range in the
#: converted models is of the order of centimetres).
ERROR_CEILING_MM = 10.0
#: RMS error (deg) whose step size every sweep reports.
TARGET_RMS_DEG = 0.1
#: RMS errors (deg) every sweep summary reports the step and CPU per simulated second at.
TARGETS = ((TARGET_RMS_DEG, "0p1deg"), (1.0, "1deg"))
#: Shortest timing sample, CPU s, and fewest samples per case (see _timing_repeats);
#: asv's defaults are 10 ms and 2-10 samples.
SAMPLE_CPU_S = 0.02
MIN_SAMPLES = 3


@dataclass(frozen=True)
class Case:
    """One fixed-step simulation: ``problem`` in ``form`` with ``method`` at ``step`` (s)."""

    problem: str
    form: str
    method: str
    step: float
    scenario: str | None = None
    time_limit: float | None = 600.0
    repeats: int = 1
    timing_steps: int = 2000
    variant: str | None = None
    backend: str | None = None

    @property
    def form_label(self) -> str:
        return self.form if self.variant is None else f"{self.form}-{self.variant}"

    @property
    def case_id(self) -> str:
        return f"{self.problem}/{self.scenario_name}/{self.form_label}/{self.method}/h={self.step:g}"

    @property
    def params(self) -> dict:
        p = {"step_s": self.step, "scenario": self.scenario_name, "repeats": self.repeats}
        if self.variant is not None:
            p["variant"] = self.variant
        if self.backend is not None:
            p["backend"] = self.backend
        return p

    @property
    def scenario_name(self) -> str:
        return self.scenario or default_scenario(self.problem)


@dataclass(frozen=True)
class Sweep:
    """A (problem, form, method) over a set of fixed steps."""

    problem: str
    form: str
    method: str
    steps: tuple
    scenario: str | None = None
    repeats: int = 1
    time_limit: float | None = 600.0
    variant: str | None = None
    backend: str | None = None

    def __post_init__(self):
        if self.backend is not None:
            check_backend(self.backend)
        if self.form == "mujoco":
            if self.variant not in VARIANTS:
                raise ValueError(f"sweep {self.problem}/{self.method}: the mujoco form needs a "
                                 f"variant, one of {', '.join(VARIANTS)}; got {self.variant!r}")
        elif self.variant is not None:
            raise ValueError(f"form {self.form!r} has no variants")
        if len(self.steps) == 0:
            raise ValueError(f"sweep {self.problem}/{self.form}/{self.method}: the step list is "
                             f"empty; give at least one step in s")
        for h in self.steps:
            check_step(h)
        require_form(self.method, self.form)
        duration = scenario_duration(self.problem, self.scenario)
        too_long = [h for h in self.steps if h > duration]
        if too_long:
            raise ValueError(f"sweep {self.problem}/{self.method}: steps {too_long} s are longer "
                             f"than the scenario ({duration} s)")

    def cases(self) -> list[Case]:
        return [Case(self.problem, self.form, self.method, float(h), self.scenario,
                     self.time_limit, self.repeats, variant=self.variant, backend=self.backend)
                for h in sorted(self.steps)]

    @property
    def summary_id(self) -> str:
        sc = self.scenario or default_scenario(self.problem)
        label = self.form if self.variant is None else f"{self.form}-{self.variant}"
        return f"{self.problem}/{sc}/{label}/{self.method}/summary"
