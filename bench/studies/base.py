"""The study protocol: a unit of work whose cases depend on each other, run whole.

A step-size sweep's cases are independent (:mod:`bench.sweeps`); a study's are not (hot
starts, warm starts, one reference for many solvers), so the engine
(:mod:`bench.harness.engine`) runs a study as one unit in one worker and stores each
batch of rows it yields as one case. What a study provides (scipy's ``_ivp/base.py`` is
the model for writing it down):

1. ``kind`` (class data): its rows are stored with kind ``study:<kind>``; the report's
   section for that kind reads them (:data:`reports.sections.SECTIONS`).
2. ``title`` (property): one line saying what it does (the console and the logs).
3. :attr:`Study.solves` (a tuple of problem names): what ``--problem`` selects it by. A
   study of one problem has a field ``problem``; a study over several
   (:class:`MultiProblemStudy`) has the fields ``problems`` and ``scenario``.
4. ``n_cases``: how many cases it records (``mskbench list``).
5. ``run(data_dir=None, cache_dir=None, log=print)``: yields ``(rows, series)`` batches,
   each committed as one case as it comes. A solve that fails, a missing data file, a
   timeout are rows with a status and a message; only a bug raises (then the engine
   records the whole study ``failed``).
6. :meth:`select` and :meth:`on_scenario`: the study restricted to the problems
   ``--problem`` names, and on the scenario ``--scenario`` names.
7. ``with_every_method`` (class data): kept whatever ``--method`` selects (the scaling
   study: every method's cost is read against it). ``version`` (a string, optional):
   pins the study's version across edits that do not change its results (asv's override).

A study is a frozen dataclass of its parameters (the parameters are its definition:
:func:`bench.results.versioning.study_version`) subclassing :class:`Study`.
"""

from __future__ import annotations

import math
import statistics
from dataclasses import replace

from ..results.store import ResultRow
from ..sweeps.calibration import calibration_samples


class Study:
    """Base of every study (see the module docstring for the contract)."""

    kind: str = "other"
    with_every_method: bool = False

    @property
    def title(self) -> str:
        return type(self).__name__

    @property
    def solves(self) -> tuple:
        """The problems this study solves (a single-problem study: its ``problem``)."""
        return (self.problem,)

    @property
    def n_cases(self) -> int:
        raise NotImplementedError

    def run(self, data_dir=None, cache_dir=None, log=print):
        raise NotImplementedError

    def select(self, names) -> Study | None:
        """This study if it solves one of ``names`` (problem names), else None."""
        return self if self.problem in names else None

    def on_scenario(self, scenario: str) -> Study:
        """This study on ``scenario`` of its problems; a study that has no scenario to
        change raises ValueError saying so."""
        raise ValueError(f"--scenario applies to step-size sweeps and to studies over several problems, "
                         f"not to {self.title!r}; narrow the run with --problem or --method")

    @property
    def failure_case_id(self) -> str:
        """The case id recorded when the whole study fails or times out in its worker."""
        return f"{self.problem}/{type(self).__name__}"

    @property
    def failure_problem(self) -> str:
        """The problem of that case's row."""
        return self.problem


class MultiProblemStudy(Study):
    """A study over several problems on one scenario (fields ``problems`` and ``scenario``):
    ``--problem`` keeps the selected ones and ``--scenario`` changes the scenario."""

    @property
    def solves(self) -> tuple:
        return tuple(self.problems)

    def select(self, names) -> Study | None:
        kept = tuple(p for p in self.problems if p in names)
        return replace(self, problems=kept) if kept else None

    def on_scenario(self, scenario: str) -> Study:
        return replace(self, scenario=scenario)

    @property
    def failure_case_id(self) -> str:
        return f"study/{type(self).__name__}"

    @property
    def failure_problem(self) -> str:
        return ""


#: Timed solves faster than this (s) are repeated (:func:`timed_samples`); longer ones are
#: timed once and judged by :data:`bench.results.compare.SINGLE_FACTOR` until history gives
#: them a noise floor.
REPEAT_BELOW_S = 10.0


def timed_samples(first, again, repeats: int, below_s: float = REPEAT_BELOW_S, calibration: dict | None = None,
                  ok: bool | None = None) -> list:
    """The process times of a timed solve: ``first``'s (a solve's result with ``cpu_s``)
    and, when it succeeded (``ok``; default ``first.success``) in under ``below_s`` s,
    those of ``repeats - 1`` more solves by ``again()`` (the same problem from the same
    start). A timing measured once cannot be told from noise by a rank test
    (:mod:`bench.results.compare`): with three samples a side, a solve twice as slow is a
    regression on the first comparison. ``calibration`` (a dict) receives, per metric,
    one sample of the calibration workload taken beside each solve
    (:func:`bench.sweeps.calibration.calibration_samples`; its rows:
    :func:`calibration_rows`), so the compare divides each solve by the speed of the
    process and the moment it ran in."""
    cpu = [first.cpu_s]

    def beside():
        if calibration is not None:
            for metric, v in calibration_samples().items():
                calibration.setdefault(metric, []).append(v)

    beside()
    if (first.success if ok is None else ok) and first.cpu_s < below_s:
        for _ in range(repeats - 1):
            cpu.append(again().cpu_s)
            beside()
    return cpu


def calibration_rows(calibration: dict, **common) -> list:
    """The rows of :func:`timed_samples`' calibration samples (median as the value, the
    samples stored), for the case whose timing they were taken beside."""
    common = {"status": "ok", "message": "", **common}
    return [ResultRow(metric=metric, value=statistics.median(values), unit="s", samples=list(values), **common)
            for metric, values in calibration.items()]


def row(case_id, problem, form, method, params, metric, value, unit="1", status="ok", message="",
        **extra) -> ResultRow:
    """One result row of a study; a value that is None or not finite is stored as NULL."""
    v = None if value is None or not math.isfinite(float(value)) else float(value)
    return ResultRow(case_id=case_id, problem=problem, form=form, method=method, params=params,
                     metric=metric, value=v, unit=unit, status=status, message=message, **extra)
