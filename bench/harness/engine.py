"""The run engine: a suite's items into ``<out>/results.sqlite``, every finished case kept.

:func:`run` is what ``mskbench run`` and ``mskbench simulate`` call (as asv's
``run_benchmarks``: the commands parse and check, the engine runs). In order:

1. the problems the sweeps need are loaded (an imported model's import is recorded; a
   problem whose data are missing has its cases recorded ``skipped``, one that cannot be
   imported ``failed``);
2. the certified references (and the native MuJoCo variant's own) the sweeps need, those
   not on disk computed side by side first, each recorded once;
3. on the compiled backend, each (problem, form)'s kernels compiled or found in the cache,
   recorded in a ``.../kernels`` case (compile time never counts in a case);
4. the units — one fixed-step case, or one whole study; studies first, as they are long —
   in worker processes or on a Dask cluster (:mod:`bench.harness.executor`); each unit's
   rows are committed as it comes back, and a sweep's summary as soon as its cases are in;
5. the run is marked finished and the report written.

A resumed run skips what it holds. Where the console writes and where the C libraries'
output goes is :mod:`bench.harness.console`.
"""

from __future__ import annotations

import contextlib
import fcntl
import math
import multiprocessing as mp
import os
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field, replace

from mskbench.formulations.catalog import cached_form, default_scenario, form_unavailable, get_problem, is_imported
from mskbench.formulations.support.external import DATA_ENV, DataUnavailable
from mskbench.formulations.support.notices import drain
from mskbench.reference import ReferenceCache

from ..methods import default_backend
from ..results.environment import git_commit, machine_info, run_versions
from ..results.store import ResultsStore
from ..results.versioning import (definition_version, study_components, study_version, sweep_components,
                                  sweep_version)
from ..studies import Study
from ..sweeps import (RunContext, Sweep, import_rows, kernel_rows, kernels_case_id, native_reference_for,
    outcome_from_rows, reference_for, sweep_summary, unavailable_rows, warm_reference)
from ..sweeps.native_reference import native_reference_key
from ..sweeps.references import REFERENCE_METHOD
from .console import Console, capture_fds
from .executor import Unit, init_process, run_units, study_kind, unit_failure_rows
from .options import RunOptions, UsageError
from .report import write_run_report

#: With a timeout T a worker's case is killed after T + this (s of wall time): its loading
#: and setup (problem, kernels, reference from the disk cache) are outside the case's own
#: CPU limit of T.
TIMEOUT_GRACE_S = 10.0


def run(items, out: str, options: RunOptions = RunOptions()) -> str:
    """Run ``items`` (step-size sweeps and studies) into ``out``/results.sqlite; returns the run id.

    Units (one fixed-step case, or one whole study) run in worker processes
    (``options.workers``, default one per core; 0 = in this process) or on a Dask scheduler;
    each unit's rows are committed as it comes back. ``options.resume`` continues an
    interrupted run, skipping the cases it already holds; ``options.timeout`` (s) overrides
    every unit's time limit. Except with ``console="verbose"``, the C libraries' output of
    this process and of the workers goes to ``out``/logs/<run id>.log (quiet: nowhere).
    """
    if options.data_dir:  # workers (forked or spawned) inherit it: MyoSuite models are found by name
        os.environ[DATA_ENV] = os.path.abspath(options.data_dir)
    store = ResultsStore(os.path.join(out, "results.sqlite"))
    try:
        if options.resume:
            store.run_info(options.resume)  # a run the store holds (its error names the runs there)
        with owned(out, options.resume) as claim:
            run_id, existing = _begin(store, options)
            claim(run_id)
            log_path = {"verbose": None, "quiet": os.devnull}.get(options.console,
                                                                  os.path.join(out, "logs", f"{run_id}.log"))
            try:
                with capture_fds(log_path) as term:
                    _Run(list(items), out, options, store, run_id, existing, Console(term, options.console),
                         log_path).execute()
            except KeyboardInterrupt:
                raise RunInterrupted(run_id) from None
    finally:
        store.close()
    return run_id


class RunInterrupted(KeyboardInterrupt):
    """A run stopped by Ctrl-C or SIGTERM: every case it finished is stored; ``--resume
    run_id`` finishes it."""

    def __init__(self, run_id: str):
        super().__init__(run_id)
        self.run_id = run_id


@contextlib.contextmanager
def owned(out: str, resume: str | None):
    """Hold the run's owner lock (``<out>/locks/<run id>.lock``, an exclusive ``flock``, with
    the owner's pid) for the block: a run being resumed while its first process still runs
    is refused (:class:`UsageError`). Yields ``claim(run_id)`` to take the lock of a new run
    once its id is known. A process that dies releases its lock."""
    folder = os.path.join(out, "locks")
    handles = []

    def claim(run_id: str) -> None:
        if handles:
            return
        os.makedirs(folder, exist_ok=True)
        fh = open(os.path.join(folder, f"{run_id}.lock"), "a+")
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.seek(0)
            pid = fh.read().strip() or "?"
            fh.close()
            raise UsageError(f"--resume {run_id}: that run is still running (process {pid}); wait for it to "
                             f"finish, or stop it, then resume it") from None
        fh.seek(0)
        fh.truncate()
        fh.write(str(os.getpid()))
        fh.flush()
        handles.append(fh)

    if resume:
        claim(resume)
    try:
        yield claim
    finally:
        for fh in handles:
            fcntl.flock(fh, fcntl.LOCK_UN)
            fh.close()


def _begin(store: ResultsStore, options: RunOptions) -> tuple[str, dict]:
    """The run's id (a new run, or the one resumed) and the cases it already holds."""
    if not options.resume:
        return store.begin_run(options.suite, git_commit=git_commit(), machine=machine_info(),
                               versions=run_versions(), selection=options.selection), {}
    info = store.run_info(options.resume)
    if info["suite"] != options.suite:
        raise UsageError(f"--resume {options.resume}: that run is of suite {info['suite']!r}, not {options.suite!r}")
    existing = {cid: g.to_dict("records") for cid, g in store.results(options.resume).groupby("case_id")}
    return options.resume, existing


def stamp(rows, version: str, kind: str = "case"):
    """``rows`` with their case's version and (where unset) their row kind."""
    for r in rows:
        r.version = version
        r.kind = r.kind or kind
    return rows


@dataclass
class _Run:
    """One run's state between its phases (see the module docstring)."""

    items: list
    out: str
    options: RunOptions
    store: ResultsStore
    run_id: str
    existing: dict
    console: Console
    log_path: str | None
    sweeps: list = field(default_factory=list)
    studies: list = field(default_factory=list)
    versions: dict = field(default_factory=dict)
    outcomes: dict = field(default_factory=dict)
    expected: dict = field(default_factory=dict)

    def execute(self) -> None:
        log = self.console.line
        log(f"run {self.run_id} of suite {self.options.suite!r} -> {self.out}"
            + (f"; C-library output to {self.log_path}" if self.log_path and self.log_path != os.devnull else ""))
        self.backend = self.options.backend or default_backend()
        self.refs_dir = os.path.join(self.out, "references")
        self.studies = [s for s in self.items if isinstance(s, Study)]
        sweeps = [replace(s, backend=self.backend) for s in self.items if not isinstance(s, Study)]
        # Problems loaded here first (imports fitted and cached): one whose data are missing,
        # or that cannot be imported, has its sweeps recorded as skipped or failed, not run.
        self.sweeps = available_sweeps(sweeps, self.store, self.run_id, self.existing, log, self.console.detail)
        self.versions = {k: sweep_version(s) for k, s in enumerate(self.sweeps)}
        self.references()
        self.notices()
        if self.backend == "compiled":  # compile time here, apart from every case's run time
            self.kernels()
            self.notices()
        units = self.units()
        self.run_units(units)
        self.finish()

    def notices(self) -> None:
        """Print the lines about healed caches this process recorded (workers log theirs)."""
        for line in drain():
            self.console.line(line)

    def add(self, rows, version, kind="case", series=None) -> None:
        self.store.add_case(self.run_id, stamp(rows, version, kind), series)

    # -- references -------------------------------------------------------------------------
    def references(self) -> None:
        """Certified references first, here: the workers then read them from the disk cache.
        Those not on disk yet are computed side by side first (each is two solvers on one
        core), then read below like any cached one."""
        ctx = RunContext(cache=ReferenceCache(self.refs_dir))
        if self.options.workers != 0 and not self.options.scheduler:
            references_in_parallel(self.sweeps, ctx, self.refs_dir, self.options.workers, self.backend,
                                   self.console, self.log_path)
        for k, sweep in enumerate(self.sweeps):
            sc = sweep.scenario or default_scenario(sweep.problem)
            try:
                _, ref_rows = reference_for(sweep.problem, sc, ctx)
            except Exception as exc:  # recorded by the cases themselves
                ref_rows = []
                self.console.line(f"reference {sweep.problem}/{sc}: {type(exc).__name__}: {exc}")
            if sweep.variant == "native":
                try:
                    _, native_rows = native_reference_for(sweep.problem, sc, ctx, self.backend)
                    ref_rows = ref_rows + native_rows
                except Exception as exc:  # recorded by the cases themselves
                    self.console.line(f"native reference {sweep.problem}/{sc}: {type(exc).__name__}: {exc}")
            ref_rows = [r for r in ref_rows if r.case_id not in self.existing]
            if ref_rows:
                self.add(ref_rows, self.versions[k])
                self.existing.update({r.case_id: [] for r in ref_rows})

    # -- kernels ----------------------------------------------------------------------------
    def kernels(self) -> None:
        start, sources = time.perf_counter(), {}
        for k, sweep in enumerate(self.sweeps):
            label = sweep.form if sweep.variant is None else f"{sweep.form}-{sweep.variant}"
            cid = kernels_case_id(sweep.problem, label)
            if cid in self.existing:
                continue
            self.console.progress(k, len(self.sweeps), f"kernels {sweep.problem}/{label}")
            t0 = time.perf_counter()
            rows = kernel_rows(sweep.problem, sweep.form, sweep.variant)
            self.add(rows, self.versions[k])
            self.existing[cid] = []
            source = "skipped" if rows[0].status == "skipped" else rows[0].message
            sources[source] = sources.get(source, 0) + 1
            self.console.detail(f"kernels {sweep.problem}/{label}: {rows[0].message} "
                                f"[{time.perf_counter() - t0:.1f} s]")
            if rows[0].status == "skipped":
                self.console.line(f"kernels {sweep.problem}/{label}: {rows[0].message}")
        if sources:
            self.console.line(f"kernels of {sum(sources.values())} (problem, form) pairs: "
                              + ", ".join(f"{v} {k}" for k, v in sources.items())
                              + f" [{time.perf_counter() - start:.1f} s]")

    # -- units ------------------------------------------------------------------------------
    def units(self) -> list[Unit]:
        """The cases still to run (their time limits set) after the studies, which start first:
        each is one long unit (a minute in the quick suite), and started first they run beside
        the many short cases instead of after them (the run ends sooner)."""
        timeout, cases = self.options.timeout, []
        for k, sweep in enumerate(self.sweeps):
            sweep_cases = sweep.cases()
            self.expected[k] = len(sweep_cases)
            self.outcomes[k] = []
            for case in sweep_cases:
                if case.case_id in self.existing and self.existing[case.case_id]:
                    self.outcomes[k].append(outcome_from_rows(self.existing[case.case_id]))
                    continue
                if timeout:
                    # a timeout holds in every mode: the case's own loop stops at it (CPU s; recorded
                    # as timeout, with the steps done), and a worker past it plus a start-up
                    # allowance is killed
                    case = replace(case, time_limit=min(case.time_limit or math.inf, timeout))
                    limit = timeout + TIMEOUT_GRACE_S
                else:
                    limit = (case.time_limit or 600.0) * 2 + 120.0
                cases.append(Unit(len(cases), "case", case, case.case_id, limit, sweep=k))
        n = len(self.studies)
        units = [Unit(i, "study", study, study.title, timeout) for i, study in enumerate(self.studies)]
        units += [replace(u, index=n + u.index) for u in cases]
        self.console.line(f"{len(self.sweeps)} sweeps, {sum(self.expected.values())} cases"
                          + (f", {n} studies" if n else "")
                          + (f" (resuming: {sum(len(v) for v in self.outcomes.values())} cases already done)"
                             if self.options.resume else ""))
        return units

    def summary_if_complete(self, k: int):
        """Store sweep ``k``'s summary once its cases are done; its max-stable-step row."""
        sweep = self.sweeps[k]
        if len(self.outcomes[k]) == self.expected[k] and sweep.summary_id not in self.existing:
            rows = sweep_summary(sweep, self.outcomes[k])
            # what the sweep's cases ran, file by file: the compare names what changed
            rows[0].params = dict(rows[0].params, components=sweep_components(sweep))
            self.add(rows, self.versions[k])
            self.existing[sweep.summary_id] = []
            return rows[0]
        return None

    def run_units(self, units: list[Unit]) -> None:
        o = self.options
        for k in list(self.outcomes):
            self.summary_if_complete(k)
        self.wall, done = time.perf_counter(), 0
        for res in run_units(units, workers=o.workers, scheduler=o.scheduler, refs_dir=self.refs_dir,
                             data_dir=o.data_dir, cache_dir=os.path.join(self.out, "redundancy_inputs"),
                             output=self.log_path):
            done += 1
            if res.unit.kind == "case":
                self.case_done(res, done, len(units))
            else:
                self.study_done(res, done, len(units))
            self.console.progress(done, len(units), res.unit.label)

    def _store_unit(self, res, batches, version, kind) -> None:
        u = res.unit
        for rows, series in batches:
            rows = [r for r in rows if not (r.case_id in self.existing and r.method == REFERENCE_METHOD)]
            rows = [r for r in rows if r.case_id not in self.existing
                    or r.case_id == getattr(u.payload, "case_id", None)]
            if rows or series:
                self.add(rows, version, kind, series)

    def case_done(self, res, done: int, total: int) -> None:
        u = res.unit
        if res.status != "ok":
            batches = [(unit_failure_rows(res), {})]
            outcome = {"step": u.payload.step, "status": res.status, "stable": False, "rms": None}
        else:
            batches, outcome = res.batches, res.outcome
        self._store_unit(res, batches, self.versions[u.sweep], "case")
        self.outcomes[u.sweep].append(outcome)
        summary = self.summary_if_complete(u.sweep)
        rms = outcome.get("rms")
        mine = [r for r in batches[0][0] if r.case_id == u.label] if batches else []
        off = outcome["status"] != "ok" or not outcome.get("stable")
        msg = mine[0].message.splitlines()[0] if mine and off and mine[0].message else ""
        what = "integration error" if getattr(u.payload, "variant", None) == "native" else "rms error"
        elapsed = time.perf_counter() - self.wall
        self.console.detail(f"[{done}/{total}] {u.label}: {outcome['status']}"
                            + ("" if outcome.get("stable") or outcome["status"] != "ok" else " (not stable)")
                            + (f", {what} {rms:.3g} deg" if rms is not None else "")
                            + (f" ({msg})" if msg else "") + f" [{res.elapsed:.1f} s; {elapsed:.0f} s elapsed]")
        if summary is not None:  # the sweep's line: its summary, as stored
            h = summary.value
            self.console.unit_done(f"[{done}/{total}] {self.sweeps[u.sweep].summary_id.removesuffix('/summary')}: "
                                   + (f"max stable step {h:g} s ({summary.message})" if h is not None
                                      else summary.message) + f" [{elapsed:.0f} s elapsed]")

    def study_done(self, res, done: int, total: int) -> None:
        u = res.unit
        batches = [(unit_failure_rows(res), {})] if res.status != "ok" else res.batches
        key = u.payload.failure_case_id  # every row names its study; its first row records its code
        first = True
        for rows, _ in batches:
            for r in rows:
                r.params = dict(r.params, study=key)
                if first:
                    r.params["components"] = study_components(u.payload)
                    first = False
        self._store_unit(res, batches, study_version(u.payload), study_kind(u.payload))
        n = sum(len(rows) for rows, _ in batches)
        line = (f"[{done}/{total}] {u.label}: {res.status}, {n} rows"
                + (f" ({res.message.splitlines()[0]})" if res.message else "")
                + f" [{res.elapsed:.1f} s; {time.perf_counter() - self.wall:.0f} s elapsed]")
        self.console.detail(line)
        if not self.console.verbose:
            self.console.unit_done(line)

    def finish(self) -> None:
        self.store.finish_run(self.run_id)
        self.notices()
        self.console.close()
        table = self.store.results(self.run_id)
        cases = table[table["kind"] == "case"].groupby("case_id")["status"].first()
        self.console.line(f"finished in {time.perf_counter() - self.wall:.1f} s wall time: {len(cases)} fixed-step "
                          f"cases (" + ", ".join(f"{k} {v}" for k, v in sorted(cases.value_counts().to_dict().items()))
                          + (f"), {len(self.studies)} studies" if self.studies else ")"))
        if self.options.report:
            path, _ = write_run_report(self.store, self.run_id, os.path.join(self.out, "report.html"))
            self.console.line(f"report: {path}")


def available_sweeps(sweeps, store, run_id, existing, log, detail=None) -> list:
    """``sweeps`` whose problems load; the others' cases are stored as skipped or failed."""
    status = {}
    for name in dict.fromkeys(s.problem for s in sweeps):
        start = time.perf_counter()
        try:
            get_problem(name)
            status[name] = None
            if is_imported(name) and f"{name}/import" not in existing:
                rows = import_rows(name)
                for r in rows:
                    r.version = definition_version(name, "import")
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
        why = status[sweep.problem]
        if why is None:
            unbuilt = form_unavailable(get_problem(sweep.problem), sweep.form)
            if unbuilt is None:
                keep.append(sweep)
                continue
            why = ("skipped", f"skipped: {unbuilt}")
        rows = [r for r in unavailable_rows(sweep, *why) if r.case_id not in existing]
        for r in rows:  # nothing to compare: the definition alone (the model is not loaded)
            r.version = definition_version(sweep_version(sweep), "unavailable")
        if rows:
            store.add_case(run_id, rows)
        existing.update({r.case_id: [] for r in rows})
    return keep


def _missing_references(sweeps: list[Sweep], ctx: RunContext) -> list:
    """(kind, problem, scenario) of the references the sweeps need that are not on disk."""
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
    return missing


def references_in_parallel(sweeps, ctx, refs_dir: str, workers, backend, console, output=None) -> None:
    """Compute the references the sweeps need that are not in ``ctx``'s disk cache (the
    certified ones, and the native MuJoCo variant's own), ``workers`` at a time (spawned
    processes, as the run's workers), into that cache. A reference that fails here is
    computed again (and its failure recorded) by the serial pass that follows; nothing is
    recorded from here."""
    missing = _missing_references(sweeps, ctx)
    n = min(len(missing), workers or os.cpu_count() or 1)
    if n < 2:
        return
    start = time.perf_counter()
    pool = ProcessPoolExecutor(n, mp_context=mp.get_context("spawn"), initializer=init_process, initargs=(output,))
    try:
        futures = [(job, pool.submit(warm_reference, *job, refs_dir, backend)) for job in missing]
        for k, ((kind, problem, sc), fut) in enumerate(futures):
            console.progress(k, len(futures), f"references: {problem}/{sc}")
            try:
                fut.result()
            except Exception as exc:  # noqa: BLE001 - recomputed and recorded below
                console.line(f"{kind} reference {problem}/{sc}: {type(exc).__name__}: {exc} (computed again "
                             f"in order)")
    except BaseException:  # an interrupt: the computing processes go with the run, none is left behind
        for proc in list(getattr(pool, "_processes", {}).values()):
            proc.kill()
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)
    console.line(f"references: {len(missing)} computed {n} at a time [{time.perf_counter() - start:.1f} s]")
