"""What a run is asked for beyond its items (:class:`RunOptions`), and bad input (:class:`UsageError`)."""

from __future__ import annotations

from dataclasses import dataclass


class UsageError(Exception):
    """Bad input (a command-line argument, a selection, a resume that does not fit): the
    command prints it without a traceback and exits with code 2."""


@dataclass(frozen=True)
class RunOptions:
    """How :func:`bench.harness.engine.run` runs a suite's items.

    Attributes
    ----------
    suite : str
        The suite's name, recorded with the run (``adhoc`` for ``mskbench simulate``).
    report : bool
        Write ``<out>/report.html`` when the run ends.
    console : str
        ``auto``, ``verbose`` or ``quiet`` (:mod:`bench.harness.console`).
    data_dir : str or None
        External data (``--data``): MyoSuite's models and the OpenSim trials.
    workers : int or None
        Worker processes (None: one per core; 0: run in this process).
    scheduler : str or None
        A Dask scheduler's address (``tcp://HOST:PORT``) to run on instead.
    resume : str or None
        The interrupted run to finish (its finished cases are kept).
    timeout : float or None
        Every unit's time limit, s (default: each case's and study's own).
    selection : dict or None
        What was selected (suite, problems, methods, scenario, backend): recorded, and what
        a resume must repeat.
    backend : str or None
        ``compiled`` or ``vm`` (default: :func:`bench.methods.default_backend`).
    """

    suite: str = "quick"
    report: bool = True
    console: str = "auto"
    data_dir: str | None = None
    workers: int | None = None
    scheduler: str | None = None
    resume: str | None = None
    timeout: float | None = None
    selection: dict | None = None
    backend: str | None = None
