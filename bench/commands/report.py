"""``mskbench report``: (re)write ``--out``/report.html for a stored run."""

from __future__ import annotations

import os

from ..harness.report import write_run_report
from .common import DEFAULT_OUT, open_run


def add_arguments(rep) -> None:
    rep.add_argument("--out", default=DEFAULT_OUT)
    rep.add_argument("--run", help="run id (default: the latest)")


def run(args) -> int:
    store, run_id = open_run(args)
    with store:
        path, _ = write_run_report(store, run_id, os.path.join(args.out, "report.html"))
        print(path)
    return 0
