"""``mskbench ingest``: pytest-benchmark JSON (``bench/micro.py``) stored as a run of suite ``micro``."""

from __future__ import annotations

import os

from ..harness.options import UsageError
from ..harness.report import write_run_report
from ..results.ingest import ingest_benchmarks, read_benchmark_json
from ..results.store import ResultsStore
from .common import DEFAULT_OUT, apply_machine, machine_option, check_out_store, prepare_out


def add_arguments(ing) -> None:
    machine_option(ing)
    ing.add_argument("--benchmark-json", dest="benchmark_json", required=True)
    ing.add_argument("--out", default=DEFAULT_OUT)


def run(args) -> int:
    apply_machine(args)
    try:  # the file first: a bad one creates and writes nothing
        doc = read_benchmark_json(args.benchmark_json)
    except (ValueError, FileNotFoundError) as exc:
        raise UsageError(str(exc)) from None
    check_out_store(args.out)
    out = prepare_out(args.out)
    with ResultsStore(os.path.join(out, "results.sqlite")) as store:
        try:
            run_id = ingest_benchmarks(args.benchmark_json, store, doc=doc)
        except (ValueError, FileNotFoundError) as exc:
            raise UsageError(str(exc)) from None
        print(f"ingested {args.benchmark_json} as run {run_id} (suite 'micro')")
        _ = write_run_report(store, run_id, os.path.join(out, "report.html"))
    return 0
