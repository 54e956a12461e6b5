"""Run a suite's work units in worker processes or on a Dask cluster; stream results back.

A *unit* is one fixed-step case of a sweep or one whole study (a study's cases depend on
each other: hot starts, warm starts). Units run

- ``inline`` — in this process, one after another (``workers=0``);
- ``local`` — in a pool of long-lived worker processes (default: one per core). A unit
  that exceeds its time limit has its worker killed and replaced and is recorded
  ``timeout``; a unit whose worker dies (a crash in compiled code) is recorded ``failed``
  with the exit code; the run goes on;
- ``dask`` — on an existing Dask distributed scheduler (``scheduler="tcp://HOST:PORT"``):
  units are submitted as tasks, results come back as they finish (``as_completed``); a
  unit past its time limit is cancelled and recorded ``timeout``.

The store stays with the caller: :func:`run_units` yields each unit's result as it
arrives, and the caller commits it. Every result carries the worker's machine, recorded
in the rows' params (``worker``) so comparisons never mix machines.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import sys
import threading
import time
import traceback
from dataclasses import dataclass, field
from multiprocessing.connection import wait

import mujoco

from mskbench.reference import ReferenceCache

from ..methods.bounded import run_bounded
from ..results.environment import machine_info
from ..results.store import ResultRow
from ..studies import Study  # every study module: loaded before a worker's first unit
from ..sweeps import RunContext, execute_case
from .console import mark


@dataclass(frozen=True)
class Unit:
    """One piece of work: ``kind`` "case" (a :class:`~bench.sweeps.Case`) or "study"
    (a :class:`~bench.studies.base.Study`)."""

    index: int
    kind: str
    payload: object
    label: str
    time_limit: float | None = None
    sweep: int | None = None


@dataclass
class UnitResult:
    unit: Unit
    batches: list = field(default_factory=list)  # [(rows, series)]
    outcome: dict | None = None
    worker: str = ""
    elapsed: float = 0.0
    status: str = "ok"  # ok | timeout | failed (of the unit's execution, not of its cases)
    message: str = ""


def _worker_name() -> str:
    """``name|cpu|cores`` of this worker's machine (the name empty where none is given:
    rows compare by hardware then, :func:`bench.results.compare.same_worker`)."""
    m = machine_info()
    return f"{m.get('name') or ''}|{m.get('cpu')}|{m.get('cores')}"


def execute_unit(unit: Unit, refs_dir: str | None, data_dir: str | None, cache_dir: str | None) -> UnitResult:
    """Run one unit here (also what every worker calls)."""
    route_mujoco_warnings()  # a Dask worker runs no init_process of ours
    start = time.perf_counter()
    res = UnitResult(unit, worker=_worker_name())
    try:
        if unit.kind == "case":
            ctx = _context(refs_dir)
            rows, outcome = execute_case(unit.payload, ctx)
            res.batches, res.outcome = [(rows, {})], outcome
        else:
            res.batches = list(unit.payload.run(data_dir, cache_dir, log=lambda *a: None))
    except Exception as exc:  # execute_case and studies turn failures into rows; this is a bug
        res.status, res.message = "failed", f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=4)}"
    res.elapsed = time.perf_counter() - start
    for rows, _ in res.batches:
        for r in rows:
            r.params = dict(r.params, worker=res.worker)
    return res


_CONTEXTS = {}


def _context(refs_dir):
    """One RunContext per worker process and reference directory (references are shared
    between the process's cases in memory and between processes through the disk cache)."""
    if refs_dir not in _CONTEXTS:
        _CONTEXTS[refs_dir] = RunContext(cache=ReferenceCache(refs_dir) if refs_dir else None)
    return _CONTEXTS[refs_dir]


def _redirect_fds(path: str) -> None:
    """Append this process's C-level stdout/stderr (solver banners, MuJoCo warnings) to ``path``."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    os.close(fd)


def _mujoco_warning(message: str) -> None:
    sys.stderr.write(f"MuJoCo warning: {message}\n")


def route_mujoco_warnings() -> None:
    """Send MuJoCo's warnings to stderr instead of its default, which also appends them to
    ``MUJOCO_LOG.TXT`` in the working directory: a run writes nothing outside ``--out``.
    (The methods read divergence from MuJoCo's warning counters, which this leaves alone.)"""
    mujoco.set_mju_user_warning(_mujoco_warning)


def init_process(output: str | None = None) -> None:
    """What every worker process does first: one BLAS thread (the workers are the
    parallelism), its C-level stdout and stderr appended to the file ``output`` (the run's
    log, or os.devnull; None: left alone), and MuJoCo's warnings routed."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    if output:
        _redirect_fds(output)
    route_mujoco_warnings()


def _worker_main(conn, refs_dir, data_dir, cache_dir, output=None):  # pragma: no cover - runs in a child
    init_process(output)  # this module's imports (the whole harness) are done before the first unit
    conn.send("ready")
    while True:
        try:
            unit = conn.recv()
        except EOFError:
            return
        if unit is None:
            return
        if output:
            mark(unit.label)  # the unit's C output follows this line in the log
        conn.send(execute_unit(unit, refs_dir, data_dir, cache_dir))


class _Worker:
    def __init__(self, ctx, args):
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_worker_main, args=(child,) + args, daemon=True)
        self.proc.start()
        child.close()
        self.unit, self.started, self.ready = None, 0.0, False

    def wait_ready(self, timeout: float = 300.0) -> bool:
        """Block until the worker has imported everything (start-up is no unit's time)."""
        if not self.ready and self.conn.poll(timeout):
            try:
                self.ready = self.conn.recv() == "ready"
            except (EOFError, OSError):
                self.ready = False
        return self.ready

    def kill(self):
        self.proc.kill()
        self.proc.join(5)


def _inline(unit: Unit, refs_dir, data_dir, cache_dir) -> UnitResult:
    """A unit run in this process. A study with a time limit runs in a forked child killed
    past it (a study's solves cannot be interrupted from Python; a case's own step loop
    stops at its limit)."""
    if unit.kind != "study" or not unit.time_limit or not hasattr(os, "fork"):
        return execute_unit(unit, refs_dir, data_dir, cache_dir)
    start = time.perf_counter()
    res, status, message = run_bounded(lambda: execute_unit(unit, refs_dir, data_dir, cache_dir),
                                       unit.time_limit, "the study")
    if res is None:
        return _failed_result(unit, status, message if status != "timeout" else
                              f"killed after {unit.time_limit:g} s (the unit's time limit)",
                              time.perf_counter() - start)
    return res


def _failed_result(unit: Unit, status: str, message: str, elapsed: float) -> UnitResult:
    res = UnitResult(unit, status=status, message=message, elapsed=elapsed)
    return res


def run_units(units, *, workers: int | None = None, scheduler: str | None = None,
              refs_dir: str | None = None, data_dir: str | None = None, cache_dir: str | None = None,
              output: str | None = None):
    """Yield a :class:`UnitResult` per unit as each finishes (order of completion);
    ``output``: the file the workers' C output is appended to (:func:`init_process`)."""
    units = list(units)
    if scheduler:
        yield from _run_dask(units, scheduler, refs_dir, data_dir, cache_dir)
        return
    if workers is None:
        workers = os.cpu_count() or 1
    if workers <= 0:
        for u in units:
            if output:
                mark(u.label)
            yield _inline(u, refs_dir, data_dir, cache_dir)
        return
    ctx = mp.get_context("spawn")
    args = (refs_dir, data_dir, cache_dir, output)
    pool = [_Worker(ctx, args) for _ in range(min(workers, len(units)) or 1)]
    queue = list(units)
    try:
        while queue or any(w.unit is not None for w in pool):
            for w in pool:
                if w.unit is None and queue:
                    w.wait_ready()
                    w.unit, w.started = queue.pop(0), time.perf_counter()
                    w.conn.send(w.unit)
            busy = [w for w in pool if w.unit is not None]
            limits = [w.started + w.unit.time_limit - time.perf_counter() for w in busy
                      if w.unit.time_limit]
            timeout = max(0.0, min(limits)) if limits else None
            ready = wait([w.conn for w in busy] + [w.proc.sentinel for w in busy], timeout)
            now = time.perf_counter()
            for i, w in enumerate(pool):
                if w.unit is None:
                    continue
                if w.conn in ready:
                    try:
                        res = w.conn.recv()
                    except (EOFError, OSError):
                        res = None
                    if res is not None:
                        w.unit = None
                        yield res
                        continue
                if not w.proc.is_alive() or (w.proc.sentinel in ready and not w.conn.poll()):
                    code = w.proc.exitcode
                    unit, w.unit = w.unit, None
                    pool[i] = _Worker(ctx, args)
                    yield _failed_result(unit, "failed", f"worker process died (exit code {code})",
                                         now - w.started)
                    continue
                if w.unit.time_limit and now - w.started > w.unit.time_limit:
                    unit, w.unit = w.unit, None
                    w.kill()
                    pool[i] = _Worker(ctx, args)
                    yield _failed_result(unit, "timeout", f"killed after {unit.time_limit:g} s "
                                                          f"(the unit's time limit)", now - w.started)
    finally:
        for w in pool:
            try:
                w.conn.send(None)
            except (OSError, BrokenPipeError):
                pass
            w.proc.join(2)
            if w.proc.is_alive():
                w.kill()


def check_scheduler(address: str, timeout: float = 5.0):
    """A connected dask.distributed Client; fails fast with the address when it does not answer."""
    try:
        from distributed import Client
    except ImportError as exc:
        raise RuntimeError("--scheduler needs dask.distributed: pip install 'mskbench[cluster]'") from exc
    got = {}

    def connect():
        try:
            got["client"] = Client(address, timeout=timeout)
        except Exception as exc:  # OSError, TimeoutError, CommClosedError, ...
            got["error"] = exc

    # A listener that accepts and never speaks Dask's protocol can hold Client() far past its
    # own timeout: the connection is made in a thread given at most twice that.
    thread = threading.Thread(target=connect, daemon=True)
    thread.start()
    thread.join(2 * timeout)
    if "client" in got:
        return got["client"]
    why = type(got["error"]).__name__ if "error" in got else "no Dask handshake"
    raise ValueError(f"--scheduler {address!r}: no Dask scheduler answered within {timeout:g} s ({why}); start "
                     f"one with `dask scheduler` or check the address") from None


def _run_dask(units, address, refs_dir, data_dir, cache_dir):
    from distributed import as_completed

    client = check_scheduler(address)
    try:
        futures = {}
        for u in units:
            f = client.submit(execute_unit, u, refs_dir, data_dir, cache_dir, pure=False, key=f"mskbench-{u.index}-{os.getpid()}-{time.time_ns()}")
            futures[f] = (u, time.perf_counter())
        pending = set(futures)
        ac = as_completed(pending)
        while pending:
            done = []
            for f in list(pending):
                u, t0 = futures[f]
                if f.done():
                    done.append(f)
                elif u.time_limit and time.perf_counter() - t0 > u.time_limit and f.status != "finished":
                    f.cancel()
                    pending.discard(f)
                    yield _failed_result(u, "timeout", f"cancelled after {u.time_limit:g} s", time.perf_counter() - t0)
            for f in done:
                pending.discard(f)
                u, t0 = futures[f]
                try:
                    yield f.result()
                except Exception as exc:
                    yield _failed_result(u, "failed", f"{type(exc).__name__}: {exc}", time.perf_counter() - t0)
            if pending and not done:
                time.sleep(0.05)
        del ac
    finally:
        client.close()


def study_kind(study: Study) -> str:
    """The row kind of a study's rows: ``study:<its kind>``."""
    return f"study:{study.kind}"


def unit_failure_rows(res: UnitResult) -> list[ResultRow]:
    """Rows for a unit that timed out or whose worker died (its own rows never came back)."""
    u = res.unit
    if u.kind == "case":
        c = u.payload
        return [ResultRow(case_id=c.case_id, problem=c.problem, form=c.form, method=c.method,
                          params=dict(c.params, worker=res.worker), metric="cpu_s", value=res.elapsed,
                          unit="s", status=res.status, message=res.message, kind="case")]
    s = u.payload
    return [ResultRow(case_id=s.failure_case_id, problem=s.failure_problem,
                      form="study", method=type(s).__name__, params={"worker": res.worker}, metric="wall_s",
                      value=res.elapsed, unit="s", status=res.status, message=res.message,
                      kind=study_kind(s))]
