"""What every report section reads: a run's results as data, never the code that made them.

The reports read results through a :class:`ReportSource` (the results store satisfies it;
anything with the same four methods does), so they depend on no part of mskbench above
them. :class:`ReportContext` is what one render of one run hands every section
(:mod:`reports.sections`): the run's record, its case table (one row per case,
:func:`case_table`), the comparison with a baseline if there is one, the figure encoder
and the colour legend.
"""

from __future__ import annotations

import base64
import io
import json
from dataclasses import dataclass, field
from functools import cached_property
from typing import Callable, Protocol

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from .style import Legend  # noqa: E402

#: Metrics every row of the results table has a column for (NaN where a case lacks one).
TABLE_METRICS = ("stable", "rms_error_deg", "max_abs_error_deg", "rms_translation_error_mm",
                 "max_translation_error_mm", "rms_integration_error_deg", "rms_model_form_error_deg",
                 "cpu_s", "cpu_s_per_step",
                 "realtime_factor", "kernel_s_per_step", "harness_overhead", "newton_iterations",
                 "n_steps")


class ReportSource(Protocol):
    """Where the reports read a run from (``bench.results.store.ResultsStore`` is one)."""

    def runs(self) -> pd.DataFrame:
        """Every run: columns run_id, suite, started_at, ... (the store's ``runs`` table)."""

    def run_info(self, run_id: str) -> dict:
        """One run's record: run_id, suite, started_at, finished_at, git_commit, machine,
        versions (dicts)."""

    def results(self, run_id: str) -> pd.DataFrame:
        """The run's result rows (the store's ``results`` table)."""

    def series(self, run_id: str, case_id: str | None = None) -> dict:
        """The run's stored trajectories: {case_id: {name: array}}."""


def png_data_uri(fig) -> str:
    """A matplotlib figure as an inline PNG (``data:`` URI); the figure is closed."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def case_table(df: pd.DataFrame) -> pd.DataFrame:
    """One row per case (in run order) with its status, message, parameters and metrics."""
    records = {}
    for r in df.itertuples(index=False):
        rec = records.get(r.case_id)
        if rec is None:
            params = json.loads(r.params) if r.params else {}
            form = r.form if "variant" not in params else f"{r.form}-{params['variant']}"
            rec = records[r.case_id] = {"case_id": r.case_id, "problem": r.problem, "form": form,
                                        "method": r.method, "step_s": params.get("step_s"),
                                        "scenario": params.get("scenario"), "params": params,
                                        "status": r.status, "message": r.message,
                                        "kind": getattr(r, "kind", None) or ""}
        rec[r.metric] = r.value
        if r.message and r.status == "ok" and r.metric.startswith("gflops_"):  # a kernel's bound
            rec[f"{r.metric}_message"] = r.message
        if r.metric.startswith("replay_") and r.metric.endswith("_certified"):  # a solve's replay
            rec[r.metric.replace("_certified", "_status")] = r.status
            rec[r.metric.replace("_certified", "_message")] = r.message
        if r.metric == "verdict":  # a check's verdict: its reason is the row's message
            rec["verdict_reason"] = r.message
    table = pd.DataFrame(list(records.values()))
    for c in TABLE_METRICS:
        if len(table) and c not in table:
            table[c] = np.nan
    return table


def of_kind(table: pd.DataFrame, *kinds) -> pd.DataFrame:
    """The case table's rows of the given store kinds (case, summary, reference, ...,
    ``study:<kind>``)."""
    if not len(table) or "kind" not in table:
        return table.iloc[0:0] if len(table) else table
    return table[table["kind"].isin(kinds)].copy()


@dataclass
class ReportContext:
    """One run as every section of its report sees it.

    Attributes
    ----------
    source : ReportSource
    run_id : str
    info : dict
        The run's record (:meth:`ReportSource.run_info`).
    table : pandas.DataFrame
        One row per case (:func:`case_table`).
    comparison : object or None
        A comparison with a baseline (``baseline``, ``table``, ``regressions``,
        ``has_regression``, ``counts()``, ``settings``), when the report shows one.
    png : callable figure -> str
        Encodes a matplotlib figure for an ``<img src=...>`` (default: an inline PNG).
    legend : Legend
        The colour of each method, transcription and solver.
    verdict : object or None
        The run's verdict (``bench.results.verdict.Verdict``: ``outcome``, ``findings``),
        decided by whoever writes the report; the report shows it and decides nothing.
    """

    source: ReportSource
    run_id: str
    info: dict
    table: pd.DataFrame
    comparison: object = None
    png: Callable = png_data_uri
    legend: Legend = field(default_factory=Legend)
    verdict: object = None

    @classmethod
    def of_run(cls, source: ReportSource, run_id: str, comparison=None, *, png: Callable = png_data_uri,
               legend: Legend | None = None, verdict=None) -> ReportContext:
        return cls(source, run_id, source.run_info(run_id), case_table(source.results(run_id)), comparison,
                   png, legend or Legend(), verdict)

    @cached_property
    def sims(self) -> pd.DataFrame:
        """The fixed-step cases of the run's step-size sweeps."""
        return of_kind(self.table, "case")

    def of_kind(self, *kinds) -> pd.DataFrame:
        return of_kind(self.table, *kinds)

    def series(self) -> dict:
        """The run's stored trajectories (:meth:`ReportSource.series`)."""
        return self.source.series(self.run_id)
