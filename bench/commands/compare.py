"""``mskbench compare``: two stored runs judged case by case (:mod:`bench.results.compare`);
the exit code is the comparison's verdict (:func:`bench.results.verdict.comparison_verdict`):
0 no regression, 1 a regression, 3 nothing judged or timings disturbed."""

from __future__ import annotations

import math
import os

from ..harness.options import UsageError
from ..harness.report import write_run_report
from ..results.compare import compare_runs, format_comparison
from ..results.store import ResultsStore
from ..results.verdict import comparison_verdict
from .common import DEFAULT_OUT, positive


def add_arguments(c) -> None:
    c.add_argument("--out", default=DEFAULT_OUT)
    c.add_argument("--baseline", help="run id (default: the previous run of the candidate's suite "
                                      "on this machine)")
    c.add_argument("--candidate", help="run id (default: the latest run)")
    c.add_argument("--threshold", default="1.5", help="timing ratio counted as a regression when the samples "
                   "differ too (default 1.5; raised to each timing's noise floor from history)")
    c.add_argument("--alpha", default="0.05", help="significance level of the samples' rank test (default 0.05)")


def run(args) -> int:
    path = os.path.join(args.out, "results.sqlite")
    if not os.path.exists(path):
        raise UsageError(f"--out {args.out!r}: no results.sqlite there; run `mskbench run --out "
                         f"{args.out}` first")
    threshold = positive("--threshold", args.threshold)
    if threshold <= 1.0:
        raise UsageError(f"--threshold must be a ratio > 1 (e.g. 1.5), got {args.threshold!r}")
    try:
        alpha = float(args.alpha)
    except ValueError:
        alpha = math.nan
    if not 0.0 < alpha < 1.0:
        raise UsageError(f"--alpha must be a significance level in (0, 1) (e.g. 0.05), got {args.alpha!r}")
    with ResultsStore(path, readonly=True) as store:
        try:
            cmp = compare_runs(store, args.baseline, args.candidate, threshold=threshold, alpha=alpha)
        except ValueError as exc:
            raise UsageError(str(exc)) from None
        print(format_comparison(cmp))
        _ = write_run_report(store, cmp.candidate, os.path.join(args.out, "report.html"), comparison=cmp)
    return comparison_verdict(cmp).exit_code
