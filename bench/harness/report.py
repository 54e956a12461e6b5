"""The report of a run as mskbench writes it: every method, transcription and adaptive
solver in registry order, so each has the same colour in every report."""

from __future__ import annotations

from mskbench.formulations.collocation import SCHEMES
from mskbench.reports import write_report

from ..methods import METHODS
from ..methods.adaptive import ADAPTIVE_METHODS


def legend() -> tuple:
    """Series names in the order the reports hand out colours: the fixed-step methods, the
    transcriptions, the adaptive solvers."""
    return tuple(dict.fromkeys([*METHODS, *SCHEMES, *ADAPTIVE_METHODS]))


def write_run_report(store, run_id: str, path, comparison=None) -> str:
    """:func:`reports.write_report` with mskbench's :func:`legend`."""
    return write_report(store, run_id, path, comparison, legend=legend())
