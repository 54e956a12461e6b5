"""``mskbench export``: a run's tables (CSV, LaTeX, JSON), figures (PDF, SVG) and versions
for a paper (:mod:`reports.export`)."""

from __future__ import annotations

import os

from mskbench.reports.export import FORMATS, export_run

from ..harness.report import legend
from .common import DEFAULT_OUT, choice, open_run, prepare_out


def add_arguments(ex) -> None:
    ex.add_argument("--out", default=DEFAULT_OUT, help="results directory")
    ex.add_argument("--run", help="run id (default: the latest)")
    ex.add_argument("--format", default="csv", help="csv, latex or json")
    ex.add_argument("--dest", help="where to write (default: DIR/export/RUN)")


def run(args) -> int:
    choice("--format", args.format, FORMATS)
    store, run_id = open_run(args)
    with store:
        dest = args.dest or os.path.join(args.out, "export", run_id)
        written = export_run(store, run_id, lambda: prepare_out(dest, "--dest" if args.dest else "--out"),
                             args.format, legend=legend())
    print(f"wrote {len(written)} files to {dest}")
    return 0
