"""The report of a run as mskbench writes it: its verdict (:mod:`bench.results.verdict`, the
rule ``mskbench run``'s exit code applies too), and every method, transcription and
adaptive solver in registry order, so each has the same colour in every report."""

from __future__ import annotations

from mskbench.formulations.collocation import SCHEMES

from ..methods import METHODS
from ..methods.adaptive import ADAPTIVE_METHODS
from ..results.verdict import Verdict, run_verdict


def legend() -> tuple:
    """Series names in the order the reports hand out colours: the fixed-step methods, the
    transcriptions, the adaptive solvers."""
    return tuple(dict.fromkeys([*METHODS, *SCHEMES, *ADAPTIVE_METHODS]))


def write_run_report(store, run_id: str, path, comparison=None) -> tuple[str, Verdict]:
    """The run's verdict (with its comparison, if any) and :func:`reports.write_report` with
    it and mskbench's :func:`legend`: (the report's path, the verdict)."""
    from mskbench.reports import write_report  # deferred: matplotlib, only when a report is written

    verdict = run_verdict(store.results(run_id), comparison)
    return write_report(store, run_id, path, comparison, legend=legend(), verdict=verdict), verdict
