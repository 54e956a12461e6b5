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
import math
import os

from .environment import git_commit, machine_info, package_versions
from .store import ResultRow, ResultsStore
from .versioning import module_source_hash


def _number(v) -> bool:
    """A finite JSON number (an integer of hundreds of digits is not one: it overflows a float)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return False
    try:
        return math.isfinite(float(v))
    except OverflowError:
        return False


def _shown(v) -> str:
    """A value as it reads in the file, cut short."""
    text = repr(v)
    return text if len(text) <= 40 else text[:37] + "..."


def read_benchmark_json(path: str) -> dict:
    """The pytest-benchmark document at ``path``, checked entry by entry (ValueError or
    FileNotFoundError naming the file, the benchmark and the field)."""
    how = f"write it with `pytest bench/micro.py --benchmark-only -n 0 --benchmark-json {path}`"
    if os.path.isdir(path):
        raise ValueError(f"--benchmark-json: {path!r} is a directory; give the JSON file pytest-benchmark "
                         f"wrote ({how})")
    if not os.path.isfile(path):
        raise FileNotFoundError(f"--benchmark-json: file {path!r} does not exist; {how}")
    try:
        with open(path) as fh:
            doc = json.load(fh)
    except OSError as exc:
        raise ValueError(f"--benchmark-json: {path!r} cannot be read ({exc.strerror or exc})") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"--benchmark-json: {path!r} is not JSON ({exc}); {how}") from None
    except RecursionError:
        raise ValueError(f"--benchmark-json: {path!r} is nested too deeply to be pytest-benchmark output; "
                         f"{how}") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("benchmarks"), list):
        raise ValueError(f"--benchmark-json: {path!r} has no 'benchmarks' list; is it "
                         f"pytest-benchmark output? ({how})")
    if not doc["benchmarks"]:
        raise ValueError(f"--benchmark-json: {path!r} holds no benchmarks (an empty 'benchmarks' list)")
    seen = set()
    for i, b in enumerate(doc["benchmarks"]):
        where = f"--benchmark-json: {path!r}, benchmark {i}"
        if not isinstance(b, dict):
            raise ValueError(f"{where} is {type(b).__name__} {b!r}, not an object with 'name' and 'stats'")
        name = b.get("fullname") or b.get("name")
        if not isinstance(name, str) or not name:
            raise ValueError(f"{where} has no 'name' string")
        where = f"--benchmark-json: {path!r}, benchmark {name!r}"
        if name in seen:
            raise ValueError(f"{where} appears more than once; ingest one run of each benchmark per file")
        seen.add(name)
        stats = b.get("stats")
        if not isinstance(stats, dict):
            raise ValueError(f"{where} has no 'stats' object")
        if not (_number(stats.get("median")) and stats["median"] >= 0):
            raise ValueError(f"{where}: stats.median is {_shown(stats.get('median'))}; expected a time in "
                             f"seconds (a finite number >= 0)")
        for key in ("iqr", "rounds"):
            if stats.get(key) is not None and not (_number(stats[key]) and stats[key] >= 0):
                raise ValueError(f"{where}: stats.{key} is {_shown(stats[key])}; expected a number >= 0 or none")
        data = stats.get("data")
        if data is not None:
            if not isinstance(data, list) or not all(_number(v) and v >= 0 for v in data):
                bad = next((v for v in data if not (_number(v) and v >= 0)), data) if isinstance(data, list) else data
                raise ValueError(f"{where}: stats.data holds {_shown(bad)}; expected the rounds' times in "
                                 f"seconds (numbers >= 0)")
        for key in ("params", "extra_info"):
            if b.get(key) is not None and not isinstance(b[key], dict):
                raise ValueError(f"{where}: {key} is {type(b[key]).__name__}; expected an object or none")
    return doc


def ingest_benchmarks(path: str, store: ResultsStore, suite: str = "micro", doc: dict | None = None) -> str:
    """Store a pytest-benchmark JSON file as one run; returns its run id. The file is
    checked (unless ``doc``, what :func:`read_benchmark_json` returned for it, is given)
    and every row built before the run is begun: a bad file writes nothing."""
    doc = read_benchmark_json(path) if doc is None else doc
    info = doc.get("machine_info") if isinstance(doc.get("machine_info"), dict) else {}
    versions = dict(package_versions(), pytest_benchmark_machine=info.get("node"))
    source = module_source_hash("mskbench.bench.micro")
    cases = []
    for b in doc["benchmarks"]:
        stats = b["stats"]
        name = b.get("fullname") or b.get("name")
        params = dict(b.get("params") or {})
        problem = str(params.get("name", ""))
        version = hashlib.sha256(f"{name}|{source}".encode()).hexdigest()[:16]
        base = dict(case_id=f"micro/{name}", problem=problem, form="micro",
                    method=str(b.get("name") or name).split("[")[0], params=params, status="ok", version=version,
                    kind="micro")
        # Benchmarks that loop in C record how many calls one round makes.
        per_round = (b.get("extra_info") or {}).get("calls_per_round") or 1
        if isinstance(per_round, bool) or not isinstance(per_round, (int, float)) or per_round <= 0:
            per_round = 1
        scale = lambda v: None if v is None else v / per_round  # noqa: E731
        # the rounds' own times, where pytest-benchmark kept them (--benchmark-save-data)
        data = stats.get("data")
        samples = ([scale(v) for v in data] if isinstance(data, list) and data
                   and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in data) else None)
        cases.append([ResultRow(metric="cpu_s", value=scale(stats.get("median")), unit="s",
                                message="median time per call (pytest-benchmark)", samples=samples, **base),
                      ResultRow(metric="cpu_s_iqr", value=scale(stats.get("iqr")), unit="s", **base),
                      ResultRow(metric="rounds", value=stats.get("rounds"), unit="1", **base)])
    run_id = store.begin_run(suite, git_commit=git_commit(), machine=machine_info(), versions=versions)
    for rows in cases:
        store.add_case(run_id, rows)
    store.finish_run(run_id)
    return run_id
