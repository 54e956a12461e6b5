"""``mskbench run``: a suite (narrowed by ``--problem``, ``--method``, ``--scenario``) into
``--out``; with ``--compare-to``, the comparison with a baseline. The exit code is the run's
verdict (:mod:`bench.results.verdict`): 0 PASS, 1 FAIL, 3 INCONCLUSIVE."""

from __future__ import annotations

import math
import os
import sys
from dataclasses import replace

from mskbench.formulations.catalog import NIGHTLY_PROBLEMS, PROBLEMS
from mskbench.formulations.ocp.gait_tracking import TrackingFileError, read_tracking
from mskbench.formulations.ocp.redundancy import REDUNDANCY_PROBLEMS

from ..harness import engine
from ..harness.executor import check_scheduler
from ..harness.options import RunOptions, UsageError
from ..harness.report import write_run_report
from ..harness.selection import (
    on_scenario,
    select_methods,
    select_problems,
    study_problems,
)
from ..harness.suites import SUITES, get_suite
from ..methods import METHODS
from ..results.compare import NoBaseline, compare_runs, format_comparison
from ..results.store import ResultsStore
from ..results.verdict import Outcome, run_verdict
from ..studies.gait import GaitTrackingStudy
from .common import (
    DEFAULT_OUT,
    apply_machine,
    backend,
    check_cache,
    check_out_store,
    choice,
    machine_option,
    positive,
    prepare_out,
    problem_arg,
)


def add_arguments(r) -> None:
    machine_option(r)
    r.add_argument("--suite", default="quick")
    r.add_argument("--out", default=DEFAULT_OUT)
    r.add_argument("--problem", action="append",
                   help="only these problems (repeatable); one the suite does not hold (an imported "
                        "model, a chain size, an MJCF file) runs every method on the suite's grid")
    r.add_argument("--method", action="append", help="only these methods (repeatable)")
    r.add_argument("--scenario", help="run the selected sweeps on this scenario of their problems instead "
                                      "(e.g. ramp_short, the 1 s version of paper 000's test)")
    r.add_argument("--workers", help="worker processes (default: one per core; 0: run in this process)")
    r.add_argument("--scheduler", help="run on a Dask distributed scheduler, tcp://HOST:PORT")
    r.add_argument("--timeout", help="time limit per unit (case or study), s (default: the suite's)")
    r.add_argument("--resume", help="finish the interrupted run RUN (skips the cases it holds)")
    r.add_argument("--quiet", action="store_true", help="no progress output")
    r.add_argument("--verbose", action="store_true", help="a line per case, and the C libraries' output "
                   "(by default in OUT/logs/<run>.log)")
    r.add_argument("--backend", help="compiled (C kernels and step loops; the default where a C "
                                     "compiler runs) or vm (CasADi's VM, Python loops)")
    r.add_argument("--compare-to", dest="compare_to",
                   help="after the run, compare with RUN or 'latest' (the previous run of the suite "
                        "on this machine); exit 1 on a regression")
    r.add_argument("--tracking", help="the gait tracking studies track this file instead of Winter's data "
                                      "(CSV: percent_cycle, then <signal>_mean and <signal>_sd per signal; "
                                      "docs/problems.md)")
    r.add_argument("--free-duration", dest="free_duration", metavar="LO,HI",
                   help="the gait tracking studies solve for the gait cycle's duration within LO..HI s "
                        "(the data tracked in phase) instead of fixing the data's")
    r.add_argument("--data", help="directory with opensim-models/ (OpenSim redundancy problems) and "
                                  "myo_sim/ (MyoSuite models) (default: $MSKBENCH_DATA; without it "
                                  "they are skipped)")


def _items(args) -> list:
    """The suite's items narrowed by --problem, --method and --scenario (checked)."""
    items = get_suite(args.suite)
    only_studies = study_problems(items)
    problems = [p if p in only_studies else problem_arg(p, args.data) for p in args.problem or []]
    for m in args.method or []:
        choice("--method", m, METHODS)
    items = select_methods(select_problems(items, args.suite, problems), args.method)
    if args.scenario:
        items = on_scenario(items, args.scenario)
    if args.tracking:
        items = _on_tracking(items, args.tracking)
    if args.free_duration:
        items = _on_free_duration(items, free_duration_arg(args.free_duration))
    if not items:
        raise UsageError(f"the selection holds nothing to run: suite {args.suite!r}"
                         + (f" with --problem {', '.join(args.problem)}" if args.problem else "")
                         + (f" and --method {', '.join(args.method)}" if args.method else "")
                         + f". Problems: {', '.join(list(PROBLEMS) + list(NIGHTLY_PROBLEMS) + list(REDUNDANCY_PROBLEMS))} (and "
                         f"imported ones, `mskbench list`); methods: {', '.join(METHODS)}")
    return items


def _on_tracking(items, path: str) -> list:
    """The gait tracking studies of ``items`` tracking the file ``path`` (checked: a malformed
    file is refused in one line naming it and its column)."""
    try:
        read_tracking(path)
    except TrackingFileError as exc:
        raise UsageError(f"--tracking: {exc}") from None
    if not any(isinstance(s, GaitTrackingStudy) for s in items):
        raise UsageError(f"--tracking applies to the gait tracking studies and the selection holds none; "
                         f"select them, e.g. --suite nightly --problem {GaitTrackingStudy.problem}")
    return [replace(s, tracking=os.path.abspath(path)) if isinstance(s, GaitTrackingStudy) else s for s in items]


def free_duration_arg(text: str) -> tuple:
    """--free-duration LO,HI as (lo, hi), checked."""
    try:
        lo, hi = (float(v) for v in str(text).split(","))
    except ValueError:
        lo = hi = float("nan")
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi):
        raise UsageError(f"--free-duration: expected LO,HI, the bounds of the gait cycle's duration in s with "
                         f"0 < LO <= HI (e.g. 0.9,1.5), got {text!r}")
    return lo, hi


def _on_free_duration(items, bounds: tuple) -> list:
    """The gait tracking studies of ``items`` with the cycle's duration free within ``bounds``."""
    if not any(isinstance(s, GaitTrackingStudy) for s in items):
        raise UsageError(f"--free-duration applies to the gait tracking studies and the selection holds none; "
                         f"select them, e.g. --suite nightly --problem {GaitTrackingStudy.problem}")
    return [replace(s, free_duration=bounds) if isinstance(s, GaitTrackingStudy) else s for s in items]


def _check_run_refs(args, out: str, selection: dict) -> str | None:
    """--compare-to and --resume checked against the store; the baseline (None: latest)."""
    baseline = None
    path = os.path.join(out, "results.sqlite")
    if args.compare_to and args.compare_to != "latest":
        with ResultsStore(path, readonly=True) as store:
            try:
                store.run_info(args.compare_to)
            except ValueError as exc:
                raise UsageError(f"--compare-to: {exc}") from None
        baseline = args.compare_to
    if args.resume:
        with ResultsStore(path, readonly=True) as store:
            try:
                info = store.run_info(args.resume)
            except ValueError as exc:
                raise UsageError(f"--resume: {exc}") from None
        stored = info.get("selection")
        if stored is not None and stored != selection:
            names = {"suite": "--suite", "problems": "--problem", "methods": "--method",
                     "scenario": "--scenario", "backend": "--backend", "tracking": "--tracking",
                     "free_duration": "--free-duration"}
            diff = "; ".join(f"{names.get(k, k)} was {stored.get(k)!r}, now {selection.get(k)!r}"
                             for k in sorted(set(stored) | set(selection)) if stored.get(k) != selection.get(k))
            raise UsageError(f"--resume {args.resume}: that run selected other cases ({diff}); repeat "
                             f"its selection to finish it, or start a new run")
    return baseline


def _workers(text: str | None) -> int | None:
    if text is None:
        return None
    try:
        workers = int(text)
    except ValueError:
        raise UsageError(f"--workers must be a whole number (0 = run in this process), got {text!r}") from None
    if workers < 0:
        raise UsageError(f"--workers must be >= 0, got {workers}")
    return workers


#: The longest time limit a unit may be given, s (a week; the timers below take no more).
MAX_TIMEOUT_S = 7 * 86400.0


def run(args) -> int:
    apply_machine(args)
    if args.quiet and args.verbose:
        raise UsageError("--quiet and --verbose contradict each other; give one of them")
    choice("--suite", args.suite, SUITES)
    chosen = backend(args)
    check_cache()
    if args.data is not None and not os.path.isdir(args.data):
        raise UsageError(f"--data {args.data!r} is not a directory; give the directory that holds "
                         f"opensim-models/ and myo_sim/ (or set MSKBENCH_DATA)")
    items = _items(args)
    # Everything is checked before --out is created: a rejected command leaves nothing behind.
    out = args.out
    check_out_store(out)
    selection = {"suite": args.suite, "problems": sorted(set(args.problem or [])),
                 "methods": sorted(set(args.method or [])), "scenario": args.scenario, "backend": chosen}
    if args.tracking:
        selection["tracking"] = os.path.abspath(args.tracking)
    if args.free_duration:
        selection["free_duration"] = list(free_duration_arg(args.free_duration))
    baseline = _check_run_refs(args, out, selection)
    if args.scheduler:
        try:
            check_scheduler(args.scheduler).close()
        except (ValueError, RuntimeError) as exc:
            raise UsageError(str(exc)) from None
    timeout = positive("--timeout", args.timeout) if args.timeout is not None else None
    if timeout is not None and timeout > MAX_TIMEOUT_S:
        raise UsageError(f"--timeout {args.timeout} s is more than the {MAX_TIMEOUT_S:g} s (a week) a unit may "
                         f"be given; give a shorter limit, or none")
    workers = _workers(args.workers)
    out = prepare_out(args.out)
    options = RunOptions(suite=args.suite, data_dir=args.data, workers=workers, scheduler=args.scheduler,
                         resume=args.resume, timeout=timeout, selection=selection, backend=chosen,
                         console="quiet" if args.quiet else "verbose" if args.verbose else "auto")
    run_id = engine.run(items, out, options)
    return _verdict(args, out, run_id, baseline)


def _verdict(args, out: str, run_id: str, baseline: str | None) -> int:
    """The run's exit code: its verdict's (:mod:`bench.results.verdict`, the rule the report's
    headline applies): 0 PASS, 1 FAIL (a case failed by an error; compared, a regression), 3
    INCONCLUSIVE (a reference not certified); 2 when the comparison asked for cannot be made."""
    with ResultsStore(os.path.join(out, "results.sqlite"), readonly=True) as store:
        cmp = None
        if args.compare_to:
            try:
                cmp = compare_runs(store, baseline, run_id)
            except NoBaseline as exc:  # the first run of a nightly job: nothing to compare with yet
                print(f"mskbench run: nothing compared: {exc}")
            except ValueError as exc:
                print(f"mskbench run: comparison not possible: {exc}", file=sys.stderr)
                return 2
        if cmp is not None:
            print(format_comparison(cmp))
            _, verdict = write_run_report(store, run_id, os.path.join(out, "report.html"), comparison=cmp)
        else:  # the report the run wrote has this verdict
            verdict = run_verdict(store.results(run_id))
    if verdict.outcome is not Outcome.PASS:
        print("\n".join(verdict.lines()), file=sys.stderr)
    return verdict.exit_code
