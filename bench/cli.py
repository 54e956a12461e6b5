"""The ``mskbench`` command line.

    mskbench run [--suite quick] [--out DIR] [--problem NAME ...]
    mskbench simulate --problem NAME --method NAME --step H[,H...] [--form F] [--scenario S]
                      [--excitation E] [--out DIR]
    mskbench report [--out DIR] [--run RUN]
    mskbench validate --mjcf PATH [--budget DEG] [--scenario FILE] [--full] [--out DIR]
    mskbench validate --osim MODEL --ik IK.mot --grf GRF.xml --coordinates C [C ...]
                      [--muscles M ...] [--window T0 T1] [--intervals N] [--checks G,G]
    mskbench export [--out DIR] [--run RUN] [--format csv|latex|json] [--dest DIR]
    mskbench import PATH [--name NAME] [--tendon compliant|rigid] [--no-weld]
    mskbench list

Bad input (unknown names, a non-positive step, an excitation outside [0, 1], an
unwritable --out) is rejected before any work starts, with exit code 2.
"""

from __future__ import annotations

import argparse
import math
import json
import os
import sys
import tempfile
import time
from dataclasses import replace

DEFAULT_OUT = "mskbench-results"


class UsageError(Exception):
    """Bad command-line input; printed without a traceback, exit code 2."""


def _prepare_out(path: str, arg: str = "--out") -> str:
    """Create the output directory ``path`` (the option ``arg``) and check it is writable."""
    try:
        os.makedirs(path, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".mskbench-write-test-"):
            pass
    except OSError as exc:
        raise UsageError(f"{arg} {path!r}: cannot write there ({exc.strerror or exc}). "
                         f"Choose a directory you can write to.") from None
    return path


def _check_out_store(out: str) -> None:
    """Refuse a bad results store in ``out`` (exit 2) before anything is created or written;
    nothing to check where ``out`` or its store does not exist yet."""
    from .store import check_store

    check_store(os.path.join(out, "results.sqlite"), writable=True)


def _choice(arg: str, value: str, valid) -> str:
    if value not in valid:
        raise UsageError(f"{arg} {value!r} is not known; valid: {', '.join(valid)}")
    return value


def _positive(arg: str, text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise UsageError(f"{arg} must be a number, got {text!r}") from None
    if not math.isfinite(v) or v <= 0:
        raise UsageError(f"{arg} must be a finite number > 0, got {text!r}")
    return v


def _positive_int(arg: str, text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise UsageError(f"{arg} must be a whole number, got {text!r}") from None
    if v <= 0:
        raise UsageError(f"{arg} must be > 0, got {text!r}")
    return v


def _unit_interval(arg: str, text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise UsageError(f"{arg} must be a number in [0, 1], got {text!r}") from None
    if not (0.0 <= v <= 1.0):
        raise UsageError(f"{arg} must lie in [0, 1] (normalised neural drive), got {text!r}")
    return v


def _backend(args) -> str:
    """--backend, checked (default: compiled where a C compiler runs, else vm)."""
    from .methods import BACKENDS, check_backend, default_backend

    if getattr(args, "backend", None) is None:
        try:
            return default_backend()
        except ValueError as exc:
            raise UsageError(f"MSKBENCH_BACKEND: {exc}") from None
    _choice("--backend", args.backend, BACKENDS)
    try:
        return check_backend(args.backend)
    except ValueError as exc:
        raise UsageError(f"--backend: {exc}") from None


def _log(*args):
    print(*args, flush=True)  # progress must reach a redirected log as it happens


def _outcome_from_rows(rows) -> dict:
    """A stored case's outcome for its sweep summary (when resuming a run)."""
    get = {r["metric"]: r["value"] for r in rows}
    status = rows[0]["status"] if rows else "failed"
    return {"step": json.loads(rows[0]["params"]).get("step_s") if rows else None, "status": status,
            "stable": bool(get.get("stable")), "rms": get.get("rms_error_deg"),
            "per_step": get.get("cpu_s_per_step")}


#: With --timeout T a worker's case is killed after T + this (s of wall time): its loading
#: and setup (problem, kernels, reference from the disk cache) are outside the case's own
#: CPU limit of T.
TIMEOUT_GRACE_S = 10.0


def _references_in_parallel(sweeps, ctx, refs_dir: str, workers, backend, console, output=None) -> None:
    """Compute the references the sweeps need that are not in ``ctx``'s disk cache (the
    certified ones, and the native MuJoCo variant's own), ``workers`` at a time (spawned
    processes, as the run's workers), into that cache. A reference that fails here is
    computed again (and its failure recorded) by the serial pass that follows; nothing is
    recorded from here."""
    from concurrent.futures import ProcessPoolExecutor
    import multiprocessing as mp

    from formulations.forms import cached_form
    from formulations.problems import default_scenario, get_problem

    from .executor import init_process
    from .native_reference import native_reference_key
    from .runner import warm_reference

    missing = []
    for sweep in sweeps:
        sc = sweep.scenario or default_scenario(sweep.problem)
        for kind in ("certified", "native") if sweep.variant == "native" else ("certified",):
            if (kind, sweep.problem, sc) in missing:
                continue
            try:
                if kind == "native":
                    key = native_reference_key(sweep.problem, sc, ctx.settings)
                else:
                    key = ctx.cache.key(get_problem(sweep.problem).scenario(sc), ctx.settings,
                                        explicit=cached_form(sweep.problem, "explicit"),
                                        implicit=cached_form(sweep.problem, "implicit"))
            except Exception:  # noqa: BLE001 - the serial pass records why
                continue
            if ctx.cache.load(key) is None:
                missing.append((kind, sweep.problem, sc))
    n = min(len(missing), workers or os.cpu_count() or 1)
    if n < 2:
        return
    start = time.perf_counter()
    with ProcessPoolExecutor(n, mp_context=mp.get_context("spawn"), initializer=init_process,
                             initargs=(output,)) as pool:
        futures = [(job, pool.submit(warm_reference, *job, refs_dir, backend)) for job in missing]
        for k, ((kind, problem, sc), fut) in enumerate(futures):
            console.progress(k, len(futures), f"references: {problem}/{sc}")
            try:
                fut.result()
            except Exception as exc:  # noqa: BLE001 - recomputed and recorded below
                console.line(f"{kind} reference {problem}/{sc}: {type(exc).__name__}: {exc} (computed again "
                             f"in order)")
    console.line(f"references: {len(missing)} computed {n} at a time [{time.perf_counter() - start:.1f} s]")


def _run_sweeps(sweeps, out: str, suite: str, report: bool = True, console: str = "auto",
                data_dir: str | None = None, workers: int | None = None, scheduler: str | None = None,
                resume: str | None = None, timeout: float | None = None,
                selection: dict | None = None,
                backend: str | None = None) -> str:
    """Run a suite's items (step-size sweeps and studies) into DIR/results.sqlite.

    ``backend`` (``compiled`` or ``vm``; default :func:`bench.methods.default_backend`)
    is set on every sweep; with ``compiled`` each (problem, form)'s kernels are compiled
    (or found in the cache) here first, recorded in a ``.../kernels`` case, so the workers
    only load them.

    Units (one fixed-step case, or one whole study) run in worker processes (``workers``,
    default one per core; 0 = in this process) or on a Dask scheduler; each unit's rows are
    committed as it comes back. ``resume`` continues an interrupted run, skipping the cases
    it already holds. ``timeout`` (s) overrides every unit's time limit.

    ``console`` is ``auto``, ``verbose`` or ``quiet`` (:mod:`bench.console`): except
    verbose, the C libraries' output of this process and of the workers goes to
    DIR/logs/<run id>.log (quiet: nowhere).
    """
    from .console import Console, capture_fds
    from .environment import git_commit, machine_info, package_versions
    from .store import ResultsStore

    if data_dir:  # workers (forked or spawned) inherit it: MyoSuite models are found by name
        os.environ["MSKBENCH_DATA"] = os.path.abspath(data_dir)
    store = ResultsStore(os.path.join(out, "results.sqlite"))
    existing = {}
    if resume:
        info = store.run_info(resume)
        if info["suite"] != suite:
            store.close()
            raise UsageError(f"--resume {resume}: that run is of suite {info['suite']!r}, not {suite!r}")
        df = store.results(resume)
        for cid, g in df.groupby("case_id"):
            existing[cid] = g.to_dict("records")
        run_id = resume
    else:
        run_id = store.begin_run(suite, git_commit=git_commit(), machine=machine_info(),
                                 versions=package_versions(), selection=selection)
    log_path = {"verbose": None, "quiet": os.devnull}.get(console, os.path.join(out, "logs", f"{run_id}.log"))
    mode = console
    try:
        with capture_fds(log_path) as term:
            console = Console(term, mode)
            _run_captured(sweeps, out, suite, report, console, store, run_id, existing, data_dir, workers,
                          scheduler, resume, timeout, backend, log_path)
    finally:
        store.close()
    return run_id


def _run_captured(sweeps, out, suite, report, console, store, run_id, existing, data_dir, workers, scheduler,
                  resume, timeout, backend, log_path):
    """The body of :func:`_run_sweeps`, with the console set up and the C output captured."""
    from reference import ReferenceCache

    from reports import write_report

    from .executor import Unit, run_units, study_kind, unit_failure_rows
    from .methods import default_backend
    from formulations.problems import default_scenario

    from .runner import (RunContext, kernel_rows, kernels_case_id, native_reference_for, reference_for,
                         sweep_summary)
    from .versioning import study_version, sweep_version

    log = console.line
    worker_output = log_path  # workers append their C output to the same log
    log(f"run {run_id} of suite {suite!r} -> {out}"
        + (f"; C-library output to {log_path}" if log_path and log_path != os.devnull else ""))
    studies = [s for s in sweeps if hasattr(s, "run")]
    backend = backend or default_backend()
    sweeps = [replace(s, backend=backend) for s in sweeps if not hasattr(s, "run")]
    refs_dir = os.path.join(out, "references")
    cache_dir = os.path.join(out, "redundancy_inputs")

    def stamp(rows, version, kind="case"):
        for r in rows:
            r.version = version
            r.kind = r.kind or kind
        return rows

    # Problems loaded here first (imports fitted and cached): one whose data are missing, or
    # that cannot be imported, has its sweeps recorded as skipped or failed, not run.
    sweeps = _available_sweeps(sweeps, store, run_id, existing, log, console.detail)
    # Certified references first, here: the workers then read them from the disk cache.
    # Those not on disk yet are computed side by side first (each is two solvers on one
    # core), then read below like any cached one.
    ctx = RunContext(cache=ReferenceCache(refs_dir))
    if workers != 0 and not scheduler:
        _references_in_parallel(sweeps, ctx, refs_dir, workers, backend, console, worker_output)
    versions = {}
    for k, sweep in enumerate(sweeps):
        versions[k] = sweep_version(sweep)
        sc = sweep.scenario or default_scenario(sweep.problem)
        try:
            _, ref_rows = reference_for(sweep.problem, sc, ctx)
        except Exception as exc:  # recorded by the cases themselves
            ref_rows = []
            log(f"reference {sweep.problem}/{sc}: {type(exc).__name__}: {exc}")
        if sweep.variant == "native":
            try:
                _, native_rows = native_reference_for(sweep.problem, sc, ctx, backend)
                ref_rows = ref_rows + native_rows
            except Exception as exc:  # recorded by the cases themselves
                log(f"native reference {sweep.problem}/{sc}: {type(exc).__name__}: {exc}")
        ref_rows = [r for r in ref_rows if r.case_id not in existing]
        if ref_rows:
            store.add_case(run_id, stamp(ref_rows, versions[k]))
            existing.update({r.case_id: [] for r in ref_rows})
    if backend == "compiled":  # compile time here, apart from every case's run time
        start, sources = time.perf_counter(), {}
        for k, sweep in enumerate(sweeps):
            label = sweep.form if sweep.variant is None else f"{sweep.form}-{sweep.variant}"
            cid = kernels_case_id(sweep.problem, label)
            if cid in existing:
                continue
            console.progress(k, len(sweeps), f"kernels {sweep.problem}/{label}")
            t0 = time.perf_counter()
            rows = kernel_rows(sweep.problem, sweep.form, sweep.variant)
            store.add_case(run_id, stamp(rows, versions[k]))
            existing[cid] = []
            source = "skipped" if rows[0].status == "skipped" else rows[0].message
            sources[source] = sources.get(source, 0) + 1
            console.detail(f"kernels {sweep.problem}/{label}: {rows[0].message} [{time.perf_counter() - t0:.1f} s]")
            if rows[0].status == "skipped":
                log(f"kernels {sweep.problem}/{label}: {rows[0].message}")
        if sources:
            log(f"kernels of {sum(sources.values())} (problem, form) pairs: "
                + ", ".join(f"{v} {k}" for k, v in sources.items()) + f" [{time.perf_counter() - start:.1f} s]")
    units, outcomes, expected = [], {}, {}
    for k, sweep in enumerate(sweeps):
        cases = sweep.cases()
        expected[k] = len(cases)
        outcomes[k] = []
        for case in cases:
            if case.case_id in existing and existing[case.case_id]:
                outcomes[k].append(_outcome_from_rows(existing[case.case_id]))
                continue
            if timeout:
                # --timeout holds in every mode: the case's own loop stops at it (CPU s; recorded
                # as timeout, with the steps done), and a worker past it plus a start-up
                # allowance is killed
                case = replace(case, time_limit=min(case.time_limit or math.inf, timeout))
                limit = timeout + TIMEOUT_GRACE_S
            else:
                limit = (case.time_limit or 600.0) * 2 + 120.0
            units.append(Unit(len(units), "case", case, case.case_id, limit, sweep=k))
    # Studies first: each is one long unit (a minute in the quick suite), and started first
    # they run beside the many short cases instead of after them (the run ends sooner).
    units = [Unit(i, "study", study, study.title, timeout) for i, study in enumerate(studies)] + [
        replace(u, index=len(studies) + u.index) for u in units]
    n_total = len(units)
    log(f"{len(sweeps)} sweeps, {sum(expected.values())} cases"
        + (f", {len(studies)} studies" if studies else "")
        + (f" (resuming: {sum(len(v) for v in outcomes.values())} cases already done)" if resume else ""))
    wall = time.perf_counter()

    def summary_if_complete(k):
        """Store sweep ``k``'s summary once its cases are done; its max-stable-step row."""
        if len(outcomes[k]) == expected[k] and sweeps[k].summary_id not in existing:
            rows = sweep_summary(sweeps[k], outcomes[k])
            store.add_case(run_id, stamp(rows, versions[k]))
            existing[sweeps[k].summary_id] = []
            return rows[0]
        return None

    for k in list(outcomes):
        summary_if_complete(k)
    done = 0
    for res in run_units(units, workers=workers, scheduler=scheduler, refs_dir=refs_dir,
                         data_dir=data_dir, cache_dir=cache_dir, output=worker_output):
        done += 1
        u = res.unit
        version = versions[u.sweep] if u.kind == "case" else study_version(u.payload)
        if res.status != "ok":
            batches = [(unit_failure_rows(res), {})]
            outcome = {"step": getattr(u.payload, "step", None), "status": res.status, "stable": False,
                       "rms": None}
        else:
            batches, outcome = res.batches, res.outcome
        for rows, series in batches:
            rows = [r for r in rows if not (r.case_id in existing and r.method == "certified_reference")]
            rows = [r for r in rows if r.case_id not in existing or r.case_id == getattr(u.payload, "case_id", None)]
            if rows or series:
                store.add_case(run_id, stamp(rows, version, "case" if u.kind == "case" else study_kind(u.payload)),
                               series)
        if u.kind == "case":
            outcomes[u.sweep].append(outcome)
            summary = summary_if_complete(u.sweep)
            rms = outcome.get("rms")
            mine = [r for r in batches[0][0] if r.case_id == u.label] if batches else []
            msg = mine[0].message.splitlines()[0] if mine and outcome["status"] != "ok" and mine[0].message else ""
            console.detail(f"[{done}/{n_total}] {u.label}: {outcome['status']}"
                           + ("" if outcome.get("stable") or outcome["status"] != "ok" else " (not stable)")
                           + (f", rms error {rms:.3g} deg" if rms is not None else "")
                           + (f" ({msg})" if msg else "")
                           + f" [{res.elapsed:.1f} s; {time.perf_counter() - wall:.0f} s elapsed]")
            if summary is not None:  # the sweep's line: its summary, as stored
                h = summary.value
                console.unit_done(f"[{done}/{n_total}] {sweeps[u.sweep].summary_id.removesuffix('/summary')}: "
                                  + (f"max stable step {h:g} s ({summary.message})" if h is not None
                                     else summary.message)
                                  + f" [{time.perf_counter() - wall:.0f} s elapsed]")
        else:
            n = sum(len(rows) for rows, _ in batches)
            line = (f"[{done}/{n_total}] {u.label}: {res.status}, {n} rows"
                    + (f" ({res.message.splitlines()[0]})" if res.message else "")
                    + f" [{res.elapsed:.1f} s; {time.perf_counter() - wall:.0f} s elapsed]")
            console.detail(line)
            if not console.verbose:
                console.unit_done(line)
        console.progress(done, n_total, u.label)
    store.finish_run(run_id)
    console.close()
    table = store.results(run_id)
    cases = table[table["kind"] == "case"].groupby("case_id")["status"].first()
    log(f"finished in {time.perf_counter() - wall:.1f} s wall time: {len(cases)} fixed-step cases ("
        + ", ".join(f"{k} {v}" for k, v in sorted(cases.value_counts().to_dict().items()))
        + (f"), {len(studies)} studies" if studies else ")"))
    if report:
        path = write_report(store, run_id, os.path.join(out, "report.html"))
        log(f"report: {path}")


def _available_sweeps(sweeps, store, run_id, existing, log, detail=None) -> list:
    """``sweeps`` whose problems load; the others' cases are stored as skipped or failed."""
    from formulations import get_problem
    from formulations.redundancy import DataUnavailable

    from formulations.problems import is_imported

    from .runner import import_rows, unavailable_rows
    from .versioning import IMPORT, version_hash

    status = {}
    for name in dict.fromkeys(s.problem for s in sweeps):
        start = time.perf_counter()
        try:
            get_problem(name)
            status[name] = None
            if is_imported(name) and f"{name}/import" not in existing:
                rows = import_rows(name)
                for r in rows:
                    r.version = version_hash((name, get_problem(name).model_key), IMPORT)
                store.add_case(run_id, rows)
                existing[f"{name}/import"] = []
        except DataUnavailable as exc:
            status[name] = ("skipped", f"skipped: {exc}")
        except Exception as exc:  # a model that cannot be imported is a result, not a crash
            status[name] = ("failed", f"{type(exc).__name__}: {exc}")
        elapsed = time.perf_counter() - start
        if status[name]:
            log(f"problem {name}: {status[name][1]}")
        elif elapsed > 1.0 and detail:
            detail(f"problem {name}: loaded [{elapsed:.1f} s]")
    keep = []
    for sweep in sweeps:
        if status[sweep.problem] is None:
            keep.append(sweep)
            continue
        rows = [r for r in unavailable_rows(sweep, *status[sweep.problem]) if r.case_id not in existing]
        for r in rows:  # nothing to compare: the definition alone (the model is not loaded)
            r.version = version_hash((sweep, "unavailable"))
        if rows:
            store.add_case(run_id, rows)
        existing.update({r.case_id: [] for r in rows})
    return keep


def cmd_run(args) -> int:
    from .suites import SUITES, get_suite, problem_sweeps

    from .methods import METHODS

    from formulations.redundancy import REDUNDANCY_PROBLEMS

    _choice("--suite", args.suite, SUITES)
    backend = _backend(args)
    if args.data is not None and not os.path.isdir(args.data):
        raise UsageError(f"--data {args.data!r} is not a directory; give the directory that holds "
                         f"opensim-models/ and myo_sim/ (or set MSKBENCH_DATA)")
    sweeps = get_suite(args.suite)
    # Problems only studies solve (the time-optimal kick, the costate checks) select them too.
    study_problems = set(REDUNDANCY_PROBLEMS) | {s.problem for s in sweeps if hasattr(s, "run")
                                                 and isinstance(getattr(s, "problem", None), str)}
    problems = [p if p in study_problems else _problem_arg(p, args.data) for p in args.problem or []]
    for m in args.method or []:
        _choice("--method", m, METHODS)
    if problems:
        sweeps = [s for s in sweeps if getattr(s, "problem", None) in problems
                  or set(getattr(s, "problems", ())) & set(problems)]
        # a study over several problems (the scaling study) keeps the selected ones
        sweeps = [replace(s, problems=tuple(p for p in s.problems if p in problems))
                  if hasattr(s, "problems") else s for s in sweeps]
        held = {getattr(s, "problem", None) for s in sweeps}
        for p in problems:  # a problem the suite does not hold: every method, the suite's grid
            if p not in held and p not in study_problems:
                sweeps += problem_sweeps(args.suite, p)
    if args.method:
        # the scaling study's structure and kernel costs are what every method's cost is read against
        sweeps = [s for s in sweeps if getattr(s, "method", None) in args.method
                  or getattr(s, "with_every_method", False)]
    if args.scenario:
        sweeps = _on_scenario(sweeps, args.scenario)
    if not sweeps:
        from formulations.problems import PROBLEMS

        raise UsageError(f"the selection holds nothing to run: suite {args.suite!r}"
                         + (f" with --problem {', '.join(args.problem)}" if args.problem else "")
                         + (f" and --method {', '.join(args.method)}" if args.method else "")
                         + f". Problems: {', '.join(list(PROBLEMS) + list(REDUNDANCY_PROBLEMS))} (and "
                         f"imported ones, `mskbench list`); methods: {', '.join(METHODS)}")
    # Everything is checked before --out is created: a rejected command leaves nothing behind.
    out = args.out
    _check_out_store(out)
    baseline = None
    if args.compare_to and args.compare_to != "latest":
        from .store import ResultsStore

        path = os.path.join(out, "results.sqlite")
        with ResultsStore(path, readonly=True) as store:
            try:
                store.run_info(args.compare_to)
            except ValueError as exc:
                raise UsageError(f"--compare-to: {exc}") from None
        baseline = args.compare_to
    if args.scheduler:
        from .executor import check_scheduler

        try:
            check_scheduler(args.scheduler).close()
        except (ValueError, RuntimeError) as exc:
            raise UsageError(str(exc)) from None
    selection = {"suite": args.suite, "problems": sorted(set(args.problem or [])),
                 "methods": sorted(set(args.method or [])), "scenario": args.scenario, "backend": backend}
    if args.resume:
        from .store import ResultsStore

        with ResultsStore(os.path.join(out, "results.sqlite"), readonly=True) as store:
            try:
                info = store.run_info(args.resume)
            except ValueError as exc:
                raise UsageError(f"--resume: {exc}") from None
        stored = info.get("selection")
        if stored is not None and stored != selection:
            names = {"suite": "--suite", "problems": "--problem", "methods": "--method",
                     "scenario": "--scenario", "backend": "--backend"}
            diff = "; ".join(f"{names.get(k, k)} was {stored.get(k)!r}, now {selection.get(k)!r}"
                             for k in sorted(set(stored) | set(selection)) if stored.get(k) != selection.get(k))
            raise UsageError(f"--resume {args.resume}: that run selected other cases ({diff}); repeat "
                             f"its selection to finish it, or start a new run")
    timeout = _positive("--timeout", args.timeout) if args.timeout else None
    workers = None
    if args.workers is not None:
        try:
            workers = int(args.workers)
        except ValueError:
            raise UsageError(f"--workers must be a whole number (0 = run in this process), got "
                             f"{args.workers!r}") from None
        if workers < 0:
            raise UsageError(f"--workers must be >= 0, got {workers}")
    out = _prepare_out(args.out)
    run_id = _run_sweeps(sweeps, out, args.suite, data_dir=args.data, workers=workers,
                         scheduler=args.scheduler, resume=args.resume, timeout=timeout,
                         console="quiet" if args.quiet else "verbose" if args.verbose else "auto",
                         backend=backend, selection=selection)
    from .compare import compare_runs, failed_by_error, format_comparison
    from .store import ResultsStore

    code = 0
    with ResultsStore(os.path.join(out, "results.sqlite"), readonly=True) as store:
        failed = failed_by_error(store.results(run_id))
        if len(failed):  # an error is not a result: the run fails
            print(f"{len(failed)} case(s) failed by an error (exit 1; messages in the report):", file=sys.stderr)
            for r in list(failed.itertuples())[:5]:
                print(f"  {r.case_id}: {str(r.message).splitlines()[0] if r.message else ''}", file=sys.stderr)
            code = 1
        if args.compare_to:
            from reports import write_report

            try:
                cmp = compare_runs(store, baseline, run_id)
            except ValueError as exc:
                print(f"mskbench run: comparison not possible: {exc}", file=sys.stderr)
                return 2
            print(format_comparison(cmp))
            write_report(store, run_id, os.path.join(out, "report.html"), comparison=cmp)
            code = code or (1 if cmp.has_regression else 0)
    return code


def _on_scenario(sweeps, scenario: str) -> list:
    """--scenario: the selected sweeps (and the scaling study) on another scenario of their
    problems; every selected problem must have it."""
    from formulations import get_problem

    if not sweeps:
        return sweeps
    names = {getattr(s, "problem", None) for s in sweeps} | {p for s in sweeps for p in getattr(s, "problems", ())}
    lacking = {}
    for name in sorted(n for n in names if n):
        try:
            have = tuple(get_problem(name).scenarios)
        except Exception:  # a problem that cannot load: its sweeps are recorded as such later
            continue
        if scenario not in have:
            lacking[name] = have
    if lacking:
        detail = "; ".join(f"{n} has {', '.join(h)}" for n, h in lacking.items())
        raise UsageError(f"--scenario {scenario!r} is not a scenario of every selected problem ({detail}); "
                         f"select problems that share it with --problem")
    out = []
    for s in sweeps:
        if hasattr(s, "steps") or hasattr(s, "problems"):
            s = replace(s, scenario=scenario)
        elif hasattr(s, "run"):
            raise UsageError(f"--scenario applies to step-size sweeps and the scaling study, not to "
                             f"{s.title!r}; narrow the run with --problem or --method")
        out.append(s)
    return out


def _problem_arg(value: str, data: str | None = None) -> str:
    """--problem: a problem's name, or an MJCF file (imported and registered by its stem)."""
    from formulations.problems import get_problem, is_problem, problem_names

    if value.endswith(".xml") or os.sep in value:
        return _import_model(value, None, "compliant", True).name
    if data is not None:
        os.environ["MSKBENCH_DATA"] = os.path.abspath(data)
    try:
        known = is_problem(value)
    except ValueError as exc:  # a damaged registry
        raise UsageError(str(exc)) from None
    if not known:
        raise UsageError(f"--problem {value!r} is not known; valid: {', '.join(problem_names())}, "
                         f"chain_n<N>_m<M>, or the path of an MJCF model")
    try:
        get_problem(value)
    except Exception as exc:  # data not available, or a registered model that no longer imports
        raise UsageError(f"--problem {value}: {exc}") from None
    return value


def _import_model(path: str, name: str | None, tendon: str, weld: bool, log=_log):
    from formulations.mjcf_import import ImportOptions, MJCFImportError
    from formulations.problems.imported import register_mjcf
    from formulations.scenarios import ScenarioError

    _choice("--tendon", tendon, ("compliant", "rigid"))
    start = time.perf_counter()
    log(f"importing {path} (path surrogates fitted once, then cached) ...")
    try:
        problem = register_mjcf(path, name, ImportOptions(tendon=tendon, weld_free_joints=weld))
    except (MJCFImportError, ScenarioError) as exc:
        raise UsageError(str(exc)) from None
    log(f"imported {problem.name!r} in {time.perf_counter() - start:.1f} s: {problem.description}")
    return problem


def cmd_import(args) -> int:
    import numpy as np

    problem = _import_model(args.path, args.name, args.tendon, not args.no_weld)
    fits = problem.path_fits
    ma = np.array([f.rms_moment_arm_mm for f in fits])
    ln = np.array([f.rms_length_mm for f in fits])
    print(f"  {problem.n_dof} coordinates, {problem.n_muscles} muscles, {problem.n_states} states")
    for note in problem.preparation:
        print(f"  preparation: {note}")
    print(f"  path surrogates vs MuJoCo's tendons on {problem.options.test_postures} held-out postures: "
          f"moment-arm RMS median {np.median(ma):.3g} mm, worst {ma.max():.3g} mm "
          f"({fits[int(ma.argmax())].muscle}); length RMS median {np.median(ln):.3g} mm, worst {ln.max():.3g} mm")
    for note in problem.muscle_notes:
        print(f"  muscle mapping: {note}")
    sc = problem.scenario("ramp")
    print(f"  scenarios: {', '.join(problem.scenarios)}; {sc.description}")
    print(f"registered as {problem.name!r}: e.g. mskbench simulate --problem {problem.name} "
          f"--method rosenbrock1 --step 0.001 --scenario ramp_short")
    return 0


def cmd_simulate(args) -> int:
    from formulations.problems import get_problem
    from formulations.scenario import ExcitationSchedule

    from .methods import METHODS
    from .runner import Sweep

    args.problem = _problem_arg(args.problem, args.data)
    _choice("--method", args.method, METHODS)
    backend = _backend(args)
    form = args.form or METHODS[args.method].form_kind
    _choice("--form", form, ("explicit", "implicit", "mujoco"))
    variant = None
    if form == "mujoco":
        from formulations.mujoco_form import VARIANTS

        variant = _choice("--variant", args.variant or "matched", VARIANTS)
    elif args.variant is not None:
        raise UsageError(f"--variant {args.variant!r} applies to the mujoco form only; --method "
                         f"{args.method!r} integrates the {form} form (drop --variant, or pick a mujoco_* method)")
    if form != METHODS[args.method].form_kind:
        fitting = [n for n, c in METHODS.items() if c.form_kind == form]
        raise UsageError(f"--method {args.method!r} integrates the "
                         f"{METHODS[args.method].form_kind} form, not --form {form!r}; "
                         f"methods for the {form} form: {', '.join(fitting)}")
    steps = [_positive("--step", v) for v in args.step.split(",") if v.strip()]
    if not steps:
        raise UsageError("--step needs at least one step in s (e.g. 0.001 or 0.001,0.002)")
    twice = sorted({v for v in steps if steps.count(v) > 1})
    if twice:
        raise UsageError(f"--step lists {', '.join(f'{v:g}' for v in twice)} more than once; give each step once")
    problem = get_problem(args.problem)
    if args.scenario is not None:
        _choice("--scenario", args.scenario, problem.scenarios)
    excitation = None if args.excitation is None else _unit_interval("--excitation", args.excitation)
    scenario = problem.scenario(args.scenario)
    if max(steps) > scenario.duration:
        raise UsageError(f"--step {max(steps)} s is longer than scenario {scenario.name!r} "
                         f"({scenario.duration} s)")
    from .runner import MAX_STEPS

    if scenario.duration / min(steps) > MAX_STEPS:
        raise UsageError(f"--step {min(steps):g} s needs {scenario.duration / min(steps):.3g} steps for "
                         f"scenario {scenario.name!r} ({scenario.duration} s), more than the {MAX_STEPS:.0e} "
                         f"a run may take; use a step of at least {scenario.duration / MAX_STEPS:.2g} s")
    out = _prepare_out(args.out)
    name = scenario.name
    if excitation is not None:
        # A constant-excitation variant of the scenario, registered under its own name.
        name = f"{scenario.name}_const{excitation:g}"
        const = replace(scenario, name=name, excitation=ExcitationSchedule(
            times=(0.0,), values=((excitation,) * problem.n_muscles,)))
        problem.scenarios.setdefault(name, lambda p, s=const: s)
    run_id = _run_sweeps([Sweep(args.problem, form, args.method, tuple(steps), name, variant=variant)], out,
                         "adhoc", workers=0, backend=backend)  # one short sweep: no worker start-up
    from .store import ResultsStore

    with ResultsStore(os.path.join(out, "results.sqlite"), readonly=True) as store:
        df = store.results(run_id)
    for cid, g in df[df["kind"] == "case"].groupby("case_id", sort=False):
        v = dict(zip(g["metric"], g["value"]))
        status, msg = g["status"].iloc[0], str(g["message"].iloc[0] or "").splitlines()
        print(f"{cid}: {status}" + (f", rms error {v['rms_error_deg']:.3g} deg" if v.get("rms_error_deg") == v.get(
            "rms_error_deg") and v.get("rms_error_deg") is not None else "")
              + (f", {1e6 * v['cpu_s_per_step']:.3g} us/step" if v.get("cpu_s_per_step") else "")
              + (f" ({msg[0]})" if status != "ok" and msg else ""))
    return 0


def cmd_validate(args) -> int:
    if bool(args.mjcf) == bool(args.osim):
        raise UsageError("validate needs exactly one of --mjcf PATH (a MuJoCo model) or --osim PATH "
                         "(an OpenSim model, with --ik, --grf and --coordinates)")
    if args.osim and args.budget is not None:
        raise UsageError("--budget (the error budget of --mjcf's integrator checks) does not apply to "
                         "--osim; drop it (the OpenSim battery's thresholds are in its report)")
    if args.osim and args.scenario:
        raise UsageError("--scenario (excitations for --mjcf's simulations) does not apply to --osim, "
                         "whose motion is the trial's (--ik); drop it")
    return _validate_osim(args) if args.osim else _validate_mjcf(args)


def _store_validation(out, rows):
    from .environment import git_commit, machine_info, package_versions
    from .store import ResultsStore

    with ResultsStore(os.path.join(out, "results.sqlite")) as store:
        run = store.begin_run("validate", git_commit=git_commit(), machine=machine_info(),
                              versions=package_versions())
        store.add_case(run, rows)
        store.finish_run(run)


def _validate_mjcf(args) -> int:
    from .validate_mjcf import MJCFError, as_json, load_scenario_file, validate_mjcf, validation_html

    try:
        budget = _positive("--budget", args.budget if args.budget is not None else "1.0")
        from .validate_mjcf import load_user_mjcf

        form = load_user_mjcf(args.mjcf)  # bad files fail here, before any work or any directory
        if args.scenario:
            load_scenario_file(args.scenario, form)
    except (MJCFError, ValueError) as exc:
        raise UsageError(str(exc)) from None
    _check_out_store(args.out)
    out = _prepare_out(args.out)
    result = validate_mjcf(args.mjcf, budget_deg=budget, scenario_file=args.scenario, full=args.full)
    _store_validation(out, result["rows"])
    base = os.path.join(out, f"validate-{result['model']}")
    with open(base + ".html", "w", encoding="utf-8") as fh:
        fh.write(validation_html(result))
    with open(base + ".json", "w", encoding="utf-8") as fh:
        json.dump(as_json(result), fh, indent=1, default=str)
    print("\n".join(result["headline"]))
    print(f"report: {base}.html (and .json)")
    return 0 if result["passed"] else 1


#: validate_osim's argument names -> the options a CLI user typed.
_OSIM_OPTIONS = {"model": "--osim", "ik": "--ik", "grf_xml": "--grf", "window": "--window",
                 "coordinates": "--coordinates", "checks": "--checks"}


def _osim_option_names(message: str) -> str:
    """An error of :func:`~bench.validate_osim.validate_osim` with its argument name (``model:``)
    replaced by the CLI option (``--osim``)."""
    for name, option in _OSIM_OPTIONS.items():
        if message.startswith((f"{name}:", f"{name} ")):
            return option + message[len(name):]
    return message


def _validate_osim(args) -> int:
    """Exit 0 when every check passes, 1 when one fails (the failing checks are printed)."""
    from .validate_osim import GROUPS, as_json, validate_osim, validation_html

    missing = [f"--{k}" for k in ("ik", "grf", "coordinates") if not getattr(args, k)]
    if missing:
        raise UsageError(f"--osim needs {', '.join(missing)}: the IK .mot of the trial, its GRF "
                         f".xml external loads and the coordinates to validate")
    window = None
    if args.window:
        try:
            window = tuple(float(v) for v in args.window)
        except ValueError:
            raise UsageError(f"--window expects two times in s (T0 T1), got {args.window}") from None
        if not window[0] < window[1]:
            raise UsageError(f"--window {window[0]:g} {window[1]:g}: T0 must be before T1")
    groups = tuple(g.strip() for g in args.checks.split(",")) if args.checks else GROUPS
    bad = [g for g in groups if g not in GROUPS]
    if bad:
        raise UsageError(f"--checks {args.checks!r}: unknown {bad}; choose from {', '.join(GROUPS)}")
    intervals = _positive_int("--intervals", args.intervals)
    costate_n = _positive_int("--costate-muscles", args.costate_muscles)
    time_limit = _positive("--time-limit", args.time_limit)
    from formulations.redundancy.opensim_inputs import check_request

    from .validate_osim import default_window

    try:  # the files, coordinates and window first: bad input creates nothing
        w = window
        if w is None:
            if not os.path.isfile(args.ik):
                raise FileNotFoundError(f"ik: file {args.ik!r} does not exist")
            try:
                w = default_window(args.ik)
            except Exception as exc:  # noqa: BLE001 - any reader error is a bad file
                raise ValueError(f"ik: {args.ik!r} could not be read as an OpenSim table: {exc}") from None
        check_request(args.osim, args.ik, args.grf, args.coordinates, args.muscles, w)
    except (ValueError, FileNotFoundError) as exc:
        raise UsageError(_osim_option_names(str(exc))) from None
    _check_out_store(args.out)
    out = _prepare_out(args.out)
    try:
        result = validate_osim(args.osim, args.ik, args.grf, args.coordinates, args.muscles, window,
                               n_intervals=intervals, groups=groups, costate_muscles=costate_n,
                               time_limit=time_limit, full=args.full)
    except (ValueError, FileNotFoundError) as exc:
        raise UsageError(_osim_option_names(str(exc))) from None
    _store_validation(out, result["rows"])
    base = os.path.join(out, f"validate-{result['name']}")
    with open(base + ".html", "w", encoding="utf-8") as fh:
        fh.write(validation_html(result))
    with open(base + ".json", "w", encoding="utf-8") as fh:
        json.dump(as_json(result), fh, indent=1, default=str)
    print("\n".join(result["headline"]))
    print(f"report: {base}.html (and .json)")
    return 0 if result["passed"] else 1


def _open_run(args):
    """The store at ``--out`` and the run ``--run`` (default: the latest), checked."""
    from .store import ResultsStore

    path = os.path.join(args.out, "results.sqlite")
    if not os.path.exists(path):
        raise UsageError(f"--out {args.out!r}: no results.sqlite there; run `mskbench run --out "
                         f"{args.out}` first")
    store = ResultsStore(path, readonly=True)
    run = args.run or store.latest_run()
    if run is None:
        store.close()
        raise UsageError(f"{path}: the store holds no runs yet")
    try:
        store.run_info(run)
    except ValueError as exc:
        store.close()
        raise UsageError(str(exc)) from None
    return store, run


def cmd_report(args) -> int:
    from reports import write_report

    store, run = _open_run(args)
    with store:
        print(write_report(store, run, os.path.join(args.out, "report.html")))
    return 0


def cmd_compare(args) -> int:
    from reports import write_report

    from .compare import compare_runs, format_comparison
    from .store import ResultsStore

    path = os.path.join(args.out, "results.sqlite")
    if not os.path.exists(path):
        raise UsageError(f"--out {args.out!r}: no results.sqlite there; run `mskbench run --out "
                         f"{args.out}` first")
    threshold = _positive("--threshold", args.threshold)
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
        write_report(store, cmp.candidate, os.path.join(args.out, "report.html"), comparison=cmp)
    return 1 if cmp.has_regression else 0


def cmd_ingest(args) -> int:
    from reports import write_report

    from .ingest import ingest_benchmarks, read_benchmark_json
    from .store import ResultsStore

    try:  # the file first: a bad one creates and writes nothing
        doc = read_benchmark_json(args.benchmark_json)
    except (ValueError, FileNotFoundError) as exc:
        raise UsageError(str(exc)) from None
    _check_out_store(args.out)
    out = _prepare_out(args.out)
    with ResultsStore(os.path.join(out, "results.sqlite")) as store:
        try:
            run = ingest_benchmarks(args.benchmark_json, store, doc=doc)
        except (ValueError, FileNotFoundError) as exc:
            raise UsageError(str(exc)) from None
        print(f"ingested {args.benchmark_json} as run {run} (suite 'micro')")
        write_report(store, run, os.path.join(out, "report.html"))
    return 0


def cmd_export(args) -> int:
    from .export import FORMATS, export_run

    _choice("--format", args.format, FORMATS)
    store, run = _open_run(args)
    with store:
        dest = args.dest or os.path.join(args.out, "export", run)
        written = export_run(store, run, _prepare_out(dest, "--dest" if args.dest else "--out"), args.format)
    print(f"wrote {len(written)} files to {dest}")
    return 0


def cmd_list(args) -> int:
    from formulations.forms import FORMS
    from formulations.muscles import MUSCLE_MODELS
    from formulations.problems import PROBLEMS, get_problem

    from .methods import METHODS
    from .suites import SUITES

    print("problems:")
    for name in PROBLEMS:
        p = get_problem(name)
        print(f"  {name:16s} {p.n_dof} dof, {p.n_muscles} muscles, {p.n_states} states; "
              f"scenarios: {', '.join(p.scenarios)}\n  {'':16s} {p.description}")
    from formulations.collocation import SCHEMES
    from formulations.redundancy import REDUNDANCY_PROBLEMS

    print("  chain_n<N>_m<M>[_rigid] the chain family of any size (N segments, M muscles per joint)")
    from formulations.problems.imported import MYOSUITE, registry
    from formulations.redundancy.problems import DATA_ENV

    data = os.environ.get(DATA_ENV)
    print(f"MyoSuite models (need --data or {DATA_ENV} with myo_sim/; {'set: ' + data if data else 'not set'}):")
    for name, rel in MYOSUITE.items():
        print(f"  {name:16s} myo_sim/{rel}")
    try:
        models = registry()
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    print("imported models (mskbench import PATH):" + ("" if models else " none yet"))
    for name, entry in models.items():
        sm = entry.get("summary", {})
        print(f"  {name:16s} {sm.get('n_dof')} dof, {sm.get('n_muscles')} muscles, {sm.get('n_states')} states, "
              f"{sm.get('tendon')} tendons; paths: moment-arm RMS median {sm.get('moment_arm_rms_mm_median', 0):.3g} "
              f"mm, worst {sm.get('moment_arm_rms_mm_worst', 0):.3g} mm\n  {'':16s} {entry.get('source')} "
              f"(imported {entry.get('imported')})")
    print("redundancy problems (paper 001):")
    for name, trial in REDUNDANCY_PROBLEMS.items():
        print(f"  {name:28s} {trial.description if trial else 'synthesised from kick_compliant; no data needed'}")
    print("transcriptions:", ", ".join(SCHEMES))
    print("forms:")
    for name in FORMS:
        print(f"  {name}")
    from .methods import BACKENDS, default_backend

    print(f"backends: {', '.join(BACKENDS)} (default here: {default_backend()})")
    print("methods:")
    for name, cls in METHODS.items():
        print(f"  {name:16s} order {cls.order}, {cls.form_kind} form: {cls.description}")
    print("muscle models:")
    for name, desc in MUSCLE_MODELS.items():
        print(f"  {name:16s} {desc}")
    print("suites:")
    for name, make in SUITES.items():
        items = make()
        sweeps = [s for s in items if not hasattr(s, "run")]
        studies = [s for s in items if hasattr(s, "run")]
        print(f"  {name:16s} {len(sweeps)} sweeps, {sum(len(s.steps) for s in sweeps)} cases; "
              f"{len(studies)} studies, {sum(s.n_cases for s in studies)} cases")
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="mskbench", description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run a suite, append to DIR/results.sqlite, write DIR/report.html")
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
    r.add_argument("--data", help="directory with opensim-models/ (OpenSim redundancy problems) and "
                                  "myo_sim/ (MyoSuite models) (default: $MSKBENCH_DATA; without it "
                                  "they are skipped)")
    r.set_defaults(func=cmd_run)
    im = sub.add_parser("import", help="import an MJCF model as a problem (fits its path surrogates, "
                                       "finds its scenarios, registers it by name)")
    im.add_argument("path", help="the MJCF (.xml) file")
    im.add_argument("--name", help="problem name (default: the file's stem)")
    im.add_argument("--tendon", default="compliant", help="compliant (default) or rigid tendons")
    im.add_argument("--no-weld", dest="no_weld", action="store_true",
                    help="refuse a free (floating) base instead of welding it where the file puts it")
    im.set_defaults(func=cmd_import)
    s = sub.add_parser("simulate", help="one fixed-step simulation against the reference")
    s.add_argument("--problem", required=True, help="a problem's name (mskbench list) or an MJCF file")
    s.add_argument("--data", help="directory with myo_sim/ for the MyoSuite models (default: $MSKBENCH_DATA)")
    s.add_argument("--method", required=True)
    s.add_argument("--step", required=True, help="fixed step(s), s; comma-separated for a sweep")
    s.add_argument("--form", help="explicit, implicit or mujoco (default: the method's form)")
    s.add_argument("--variant", help="mujoco form only: matched (default) or native")
    s.add_argument("--scenario")
    s.add_argument("--excitation", help="constant excitation for every muscle, in [0, 1]")
    s.add_argument("--backend", help="compiled (default where a C compiler runs) or vm")
    s.add_argument("--out", default=DEFAULT_OUT)
    s.set_defaults(func=cmd_simulate)
    c = sub.add_parser("compare", help="compare two runs; exit 1 on a regression")
    c.add_argument("--out", default=DEFAULT_OUT)
    c.add_argument("--baseline", help="run id (default: the previous run of the candidate's suite "
                                      "on this machine)")
    c.add_argument("--candidate", help="run id (default: the latest run)")
    c.add_argument("--threshold", default="1.5", help="timing ratio counted as a regression when the samples "
                   "differ too (default 1.5; raised to each timing's noise floor from history)")
    c.add_argument("--alpha", default="0.05", help="significance level of the samples' rank test (default 0.05)")
    c.set_defaults(func=cmd_compare)
    ing = sub.add_parser("ingest", help="store pytest-benchmark JSON as a run of suite 'micro'")
    ing.add_argument("--benchmark-json", dest="benchmark_json", required=True)
    ing.add_argument("--out", default=DEFAULT_OUT)
    ing.set_defaults(func=cmd_ingest)
    ex = sub.add_parser("export", help="a run's tables (csv, latex, json), figures (pdf, svg) and versions")
    ex.add_argument("--out", default=DEFAULT_OUT, help="results directory")
    ex.add_argument("--run", help="run id (default: the latest)")
    ex.add_argument("--format", default="csv", help="csv, latex or json")
    ex.add_argument("--dest", help="where to write (default: DIR/export/RUN)")
    ex.set_defaults(func=cmd_export)
    rep = sub.add_parser("report", help="(re)write DIR/report.html for a run")
    rep.add_argument("--out", default=DEFAULT_OUT)
    rep.add_argument("--run", help="run id (default: the latest)")
    rep.set_defaults(func=cmd_report)
    v = sub.add_parser("validate", help="validate a user's MuJoCo (--mjcf) or OpenSim (--osim) model")
    v.add_argument("--mjcf", help="path of an MJCF model")
    v.add_argument("--budget", help="--mjcf: error budget, deg RMS (default 1)")
    v.add_argument("--osim", help="path of an OpenSim .osim model (exit 1 if a check fails)")
    v.add_argument("--ik", help="--osim: IK coordinates of the trial (.mot)")
    v.add_argument("--grf", help="--osim: external loads of the trial (GRF .xml)")
    v.add_argument("--coordinates", nargs="+", help="--osim: coordinates to validate")
    v.add_argument("--muscles", nargs="+", help="--osim: muscles (default: all spanning the coordinates)")
    v.add_argument("--window", nargs=2, metavar=("T0", "T1"), help="--osim: time window, s (default: the trial)")
    v.add_argument("--intervals", default="100", help="--osim: mesh intervals N (mesh accuracy: N vs 2N)")
    v.add_argument("--checks", help="--osim: comma-separated subset of span,moment_arms,curves,"
                   "fibers,redundancy,costate (default: all)")
    v.add_argument("--costate-muscles", dest="costate_muscles", default="3",
                   help="--osim: muscles in the costate check (default 3)")
    v.add_argument("--time-limit", dest="time_limit", default="600",
                   help="--osim: wall-time limit per solve, s (default 600)")
    v.add_argument("--full", action="store_true",
                   help="run the expensive checks even when a prerequisite check failed (default: "
                        "skip them, saying so)")
    v.add_argument("--scenario", help="--mjcf: a scenario file of excitations over time (CSV with a "
                   "time column and one column per actuator, or an MJCF <keyframe> sequence), judged "
                   "besides the default constant and ramp scenarios")
    v.add_argument("--out", default=DEFAULT_OUT)
    v.set_defaults(func=cmd_validate)
    lst = sub.add_parser("list", help="print problems, forms, methods, muscle models and suites")
    lst.set_defaults(func=cmd_list)
    return ap


def main(argv=None) -> int:
    from .store import StoreError

    # Single-threaded BLAS before numpy/scipy load it: the systems here are small, and idle
    # BLAS threads spinning between calls would count in the process CPU times we report.
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    args = build_parser().parse_args(argv)
    from .executor import route_mujoco_warnings

    route_mujoco_warnings()  # not into MUJOCO_LOG.TXT in the working directory
    try:
        return args.func(args)
    except UsageError as exc:
        print(f"mskbench {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except StoreError as exc:  # a damaged, foreign, newer, unreadable or locked results store
        print(f"mskbench {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
