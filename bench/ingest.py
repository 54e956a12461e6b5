"""Ingest pytest-benchmark JSON (``--benchmark-json``) into the results store.

Each benchmark becomes a case of a run of suite ``micro`` (form ``micro``): metrics
``cpu_s`` (the median time per call, s; divided by ``extra_info["calls_per_round"]`` for
benchmarks whose round is a C loop of that many calls), ``cpu_s_iqr`` and ``rounds``; its version hash
is the benchmark's name and the source of the benchmark module, so comparisons pair only
unchanged benchmarks. The run records this machine, the package versions and the commit,
like every other run, so one report and one comparison cover both kinds of result.
"""

from __future__ import annotations

import hashlib
import json
import os

from .environment import git_commit, machine_info, package_versions
from .store import ResultRow, ResultsStore
from .versioning import module_source_hash


def read_benchmark_json(path: str) -> dict:
    if not os.path.isfile(path):
        raise FileNotFoundError(f"--benchmark-json: file {path!r} does not exist")
    try:
        with open(path) as fh:
            doc = json.load(fh)
    except json.JSONDecodeError as exc:
        raise ValueError(f"--benchmark-json: {path!r} is not JSON ({exc}); write it with "
                         f"`pytest bench/micro.py --benchmark-only --benchmark-json {path}`") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("benchmarks"), list):
        raise ValueError(f"--benchmark-json: {path!r} has no 'benchmarks' list; is it "
                         f"pytest-benchmark output?")
    return doc


def ingest_benchmarks(path: str, store: ResultsStore, suite: str = "micro") -> str:
    """Store a pytest-benchmark JSON file as one run; returns its run id."""
    doc = read_benchmark_json(path)
    versions = dict(package_versions(), pytest_benchmark_machine=doc.get("machine_info", {}).get("node"))
    run_id = store.begin_run(suite, git_commit=git_commit(), machine=machine_info(), versions=versions)
    source = module_source_hash("bench.micro")
    for b in doc["benchmarks"]:
        stats = b.get("stats", {})
        name = b.get("fullname") or b.get("name")
        params = dict(b.get("params") or {})
        problem = str(params.get("name", ""))
        version = hashlib.sha256(f"{name}|{source}".encode()).hexdigest()[:16]
        base = dict(case_id=f"micro/{name}", problem=problem, form="micro",
                    method=b.get("name", "").split("[")[0], params=params, status="ok", version=version)
        # Benchmarks that loop in C record how many calls one round makes.
        per_round = (b.get("extra_info") or {}).get("calls_per_round") or 1
        if isinstance(per_round, bool) or not isinstance(per_round, (int, float)) or per_round <= 0:
            per_round = 1
        scale = lambda v: None if v is None else v / per_round  # noqa: E731
        rows = [ResultRow(metric="cpu_s", value=scale(stats.get("median")), unit="s",
                          message="median time per call (pytest-benchmark)", **base),
                ResultRow(metric="cpu_s_iqr", value=scale(stats.get("iqr")), unit="s", **base),
                ResultRow(metric="rounds", value=stats.get("rounds"), unit="1", **base)]
        store.add_case(run_id, rows)
    store.finish_run(run_id)
    return run_id
