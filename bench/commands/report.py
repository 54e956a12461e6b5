"""``mskbench report``: (re)write ``--out``/report.html for a stored run."""

from __future__ import annotations

import os

from ..harness.report import write_run_report
from .common import DEFAULT_OUT, open_run

NAME = "report"
HELP = "(re)write DIR/report.html for a run"


def add_parser(sub) -> None:
    rep = sub.add_parser(NAME, help=HELP)
    rep.add_argument("--out", default=DEFAULT_OUT)
    rep.add_argument("--run", help="run id (default: the latest)")


def run(args) -> int:
    store, run_id = open_run(args)
    with store:
        print(write_run_report(store, run_id, os.path.join(args.out, "report.html")))
    return 0
