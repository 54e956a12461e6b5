"""The results store: one SQLite file, one row per (case, metric), committed per case.

Schema (version :data:`SCHEMA_VERSION`; columns may be added, never removed)::

    runs(run_id TEXT PRIMARY KEY, suite TEXT, started_at TEXT, finished_at TEXT,
         git_commit TEXT, machine TEXT /*JSON*/, versions TEXT /*JSON*/,
         schema_version INTEGER, selection TEXT /*JSON, since v4*/)
    results(run_id TEXT, case_id TEXT, problem TEXT, form TEXT, method TEXT,
            params TEXT /*JSON*/, metric TEXT, value REAL, unit TEXT, status TEXT,
            message TEXT)
    series(run_id TEXT, case_id TEXT, name TEXT, data TEXT /*JSON*/)   -- since v2
    results.version TEXT: the case's version hash (bench/results/versioning.py)  -- since v3
    runs.selection: what the run was asked for (suite, --problem, --method, --scenario,
                    backend), which ``--resume`` must repeat  -- since v4
    results.samples TEXT: a timing's raw samples (JSON array; ``value`` is their median),
                    which :mod:`bench.results.compare` tests  -- since v5
    results.kind TEXT: what the row belongs to, one of :data:`KINDS` (the report's
                    sections are built from it)  -- since v5

``series`` holds a case's trajectories (e.g. optimal excitations) as JSON arrays, written
in the same transaction as its rows. ``status`` is one of :data:`STATUSES`. A run whose ``finished_at`` is NULL was
interrupted; every case it finished is still there, because each case's rows are
committed in one transaction as the case finishes.

Guarantees (what a user and a cron job can rely on):

- **Nothing foreign is touched.** Before anything is written, :func:`check_store` reads the
  file: a missing file is a new store; a file that is not SQLite, is empty, damaged or
  truncated (SQLite's ``quick_check``), unreadable, another program's database (no
  ``meta`` record of ours), or of a newer or unreadable ``schema_version`` raises
  :class:`StoreError` naming the file and the fix, and the file is left as it was.
- **Readers never write.** ``report``, ``compare`` and ``export`` open the store read-only
  (an older store of ours is migrated once first).
- **Kills lose nothing finished.** Each case's rows are one transaction. The store is in
  SQLite's write-ahead-log mode and is checkpointed after every case, so the
  ``results.sqlite`` file alone holds every finished case; a ``results.sqlite-wal`` left by
  a killed run is folded in by the next open.
- **Contention waits.** Readers never block on a writer (WAL). A write that meets another
  process's lock waits (SQLite's busy timeout, then retries) up to :data:`LOCK_WAIT_S`
  seconds, so a nightly run and a person reading or holding the store for a while both
  finish; only a lock held longer than that fails the write, saying so.

A store written by a newer mskbench (higher ``schema_version`` in ``meta``) is refused
with a message that names the fix; older ones are migrated step by step in
:func:`_migrate`, which records the new version.
"""

from __future__ import annotations

import errno
import json
import os
import re
import sqlite3
import stat
import time
import uuid
from urllib.parse import quote
from dataclasses import dataclass
from datetime import datetime, timezone

import pandas as pd

SCHEMA_VERSION = 5
#: The first 16 bytes of every SQLite 3 database file.
SQLITE_HEADER = b"SQLite format 3\x00"
#: SQLite's busy timeout per statement, s, and how long a write retries after it, s.
BUSY_TIMEOUT_S = 10.0
LOCK_WAIT_S = 600.0
STATUSES = ("ok", "unstable", "failed", "timeout", "not_converged", "skipped")
#: Row kinds: a fixed-step sweep's case and its summary, the references, the compiled
#: kernels, an imported model's import, a pytest-benchmark micro-benchmark, and each
#: study's own kind (``study:<name>``, e.g. ``study:redundancy``).
KINDS = ("case", "summary", "reference", "native_reference", "kernels", "import", "micro")

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT);
CREATE TABLE IF NOT EXISTS runs (
    run_id TEXT PRIMARY KEY, suite TEXT, started_at TEXT, finished_at TEXT,
    git_commit TEXT, machine TEXT, versions TEXT, schema_version INTEGER, selection TEXT);
CREATE TABLE IF NOT EXISTS results (
    run_id TEXT, case_id TEXT, problem TEXT, form TEXT, method TEXT, params TEXT,
    metric TEXT, value REAL, unit TEXT, status TEXT, message TEXT, version TEXT,
    samples TEXT, kind TEXT);
CREATE INDEX IF NOT EXISTS results_run ON results(run_id);
CREATE TABLE IF NOT EXISTS series (
    run_id TEXT, case_id TEXT, name TEXT, data TEXT);
"""


@dataclass
class ResultRow:
    """One measured value of one case."""

    case_id: str
    problem: str
    form: str
    method: str
    params: dict
    metric: str
    value: float | None
    unit: str
    status: str
    message: str = ""
    version: str = ""
    #: a timing's raw samples (``value`` is their median); None for other metrics
    samples: list | None = None
    #: one of :data:`KINDS` or ``study:<name>``; "" until the run sets it
    kind: str = ""

    def __post_init__(self):
        if self.status not in STATUSES:
            raise ValueError(f"status must be one of {STATUSES}, got {self.status!r}")
        if self.kind and self.kind not in KINDS and not self.kind.startswith("study:"):
            raise ValueError(f"kind must be one of {KINDS} or 'study:<name>', got {self.kind!r}")


class StoreError(ValueError):
    """A results store that cannot be used; the message names the file and the fix."""


def _fix(path) -> str:
    return f"move it away or choose another --out directory than {os.path.dirname(os.path.abspath(path))!r}"


#: The columns of each table at each schema version (later versions add, never remove).
COLUMNS = {
    "runs": {1: ("run_id", "suite", "started_at", "finished_at", "git_commit", "machine", "versions",
                 "schema_version"), 4: ("selection",)},
    "results": {1: ("run_id", "case_id", "problem", "form", "method", "params", "metric", "value", "unit",
                    "status", "message"), 3: ("version",), 5: ("samples", "kind")},
}


def expected_columns(table: str, version: int) -> set:
    """The columns ``table`` has in a store of schema ``version``."""
    return {c for v, cols in COLUMNS[table].items() if v <= version for c in cols}


#: Free bytes below which a reader does not ask SQLite for a ``-shm`` (it needs 32 KiB).
SHM_ROOM = 1 << 16


def _room(folder) -> bool:
    """Whether ``folder`` can take a new file: writable, and with space left."""
    if not os.access(folder, os.W_OK):
        return False
    try:
        st = os.statvfs(folder)
    except OSError:
        return True
    return not (st.f_flag & os.ST_RDONLY) and st.f_bavail * st.f_frsize >= SHM_ROOM


def _read_only(path):
    """A read-only connection; in a directory that cannot take the ``-shm`` a WAL store
    needs (not writable, read-only or full) the file is opened as immutable (every
    finished case is in the file itself: the WAL is checkpointed after each)."""
    folder = os.path.dirname(os.path.abspath(path))
    mode = "mode=ro" if _room(folder) else "mode=ro&immutable=1"
    uri = f"file:{quote(os.path.abspath(path))}?{mode}"
    return sqlite3.connect(uri, uri=True, timeout=BUSY_TIMEOUT_S)


class DiskFull(OSError):
    """A write found no space left; the message names the file and the fix."""

    def __init__(self, path, what: str = "the results store"):
        super().__init__(errno.ENOSPC, f"{path}: no space left on the device writing {what}; free space "
                                       f"there or choose another --out directory (every case finished "
                                       f"before is kept)", os.fspath(path))

    def __str__(self):
        return self.strerror


def _why_not_writable(path) -> str:
    try:
        if os.statvfs(os.path.dirname(os.path.abspath(path))).f_flag & os.ST_RDONLY:
            return "it is on a read-only filesystem"
    except OSError:
        pass
    return "permission denied"


def check_store(path, *, must_exist: bool = False, writable: bool = False) -> int | None:
    """The ``schema_version`` of the mskbench store at ``path`` (None: no store yet, or an
    empty SQLite file), read without writing anything; :class:`StoreError` if the file
    cannot be one (see the module docstring). ``must_exist``: a missing file is an error
    too; ``writable``: so is one this process cannot write."""
    path = os.fspath(path)
    if os.path.islink(path) and not os.path.exists(path):
        raise StoreError(f"{path} is a symbolic link to {os.readlink(path)!r}, which does not exist; "
                         f"remove the link or choose another --out directory")
    if not os.path.exists(path):
        if must_exist:
            raise StoreError(f"{path}: no results store there; run `mskbench run --out "
                             f"{os.path.dirname(path) or '.'}` first")
        return None
    if os.path.isdir(path):
        raise StoreError(f"{path} is a directory, not a results store; {_fix(path)}")
    try:
        mode = os.stat(path).st_mode
    except OSError as exc:
        raise StoreError(f"{path}: cannot be read ({exc.strerror or exc}); {_fix(path)}") from None
    if not stat.S_ISREG(mode):
        raise StoreError(f"{path} is not a regular file (a FIFO, socket or device), not a results store; "
                         f"{_fix(path)}")
    try:
        with open(path, "rb") as fh:
            head = fh.read(100)
    except OSError as exc:
        raise StoreError(f"{path}: cannot be read ({exc.strerror or exc}); give this user read "
                         f"permission or choose another --out directory") from None
    if writable and not os.access(path, os.W_OK):
        raise StoreError(f"{path}: cannot be written ({_why_not_writable(path)}); it can still be read "
                         f"(report --dest, compare, export); give this user write permission or choose "
                         f"another --out directory")
    if not head:
        raise StoreError(f"{path} is empty (0 bytes), not a results store; {_fix(path)}")
    if not head.startswith(SQLITE_HEADER):
        raise StoreError(f"{path} is not an SQLite database, so not a results store; {_fix(path)}")
    sidecars = [f"{path}{ext}" for ext in ("-wal", "-shm") if not os.path.exists(f"{path}{ext}")]
    try:
        return _check_database(path)
    except StoreError:
        for side in sidecars:  # a WAL-mode file opened to be checked: leave no trace of it
            try:
                os.remove(side)
            except OSError:
                pass
        raise


def _check_database(path) -> int | None:
    """:func:`check_store`'s reading of the file, waited out up to :data:`LOCK_WAIT_S` while
    another process holds it locked (a rollback-journal store under an exclusive lock)."""
    deadline = time.monotonic() + LOCK_WAIT_S
    while True:
        try:
            return _check_database_once(path)
        except _Locked as exc:
            if time.monotonic() > deadline:
                raise StoreError(f"{path}: another process held it locked for more than {LOCK_WAIT_S:g} s "
                                 f"({exc}); try again when it is done") from None
            time.sleep(0.5)


class _Locked(Exception):
    pass


def _check_database_once(path) -> int | None:
    try:
        con = _read_only(path)
        try:
            tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type='table'")}
            columns = {t: {r[1] for r in con.execute(f"PRAGMA table_info({t})")}
                       for t in ("runs", "results") if t in tables}
            check = con.execute("PRAGMA quick_check").fetchone()
            version = None
            if "meta" in tables:
                version = con.execute("SELECT value FROM meta WHERE key='schema_version'").fetchone()
        finally:
            con.close()
    except sqlite3.DatabaseError as exc:  # truncated, damaged, or locked past the busy timeout
        if "locked" in str(exc) or "busy" in str(exc):
            raise _Locked(str(exc)) from None
        raise StoreError(f"{path}: SQLite cannot read it ({exc}): it is damaged or truncated; restore "
                         f"it from a copy, or {_fix(path)}") from None
    if check is None or check[0] != "ok":
        said = " ".join(str(check[0]).split()) if check else "no answer"   # its report spans lines
        raise StoreError(f"{path} is damaged (SQLite's quick_check: {said}); "
                         f"restore it from a copy, or {_fix(path)}")
    if not tables:
        return None  # an empty SQLite database: ours to initialise
    if "meta" not in tables or version is None:
        shown = ", ".join(sorted(tables)[:6])
        raise StoreError(f"{path} is another program's SQLite database (tables: {shown}; no mskbench "
                         f"schema_version), not a results store; it was not changed; {_fix(path)}")
    try:
        found = int(version[0])
    except (TypeError, ValueError):
        raise StoreError(f"{path}: its schema_version {version[0]!r} is not a whole number: the store "
                         f"is damaged; restore it from a copy, or {_fix(path)}") from None
    if found > SCHEMA_VERSION:
        raise StoreError(f"{path}: results store has schema version {found}, newer than this mskbench "
                         f"understands ({SCHEMA_VERSION}). Upgrade mskbench, or write to another --out "
                         f"directory.")
    if found < 1:
        raise StoreError(f"{path}: schema_version {found} is not one mskbench ever wrote: the store is "
                         f"damaged; restore it from a copy, or {_fix(path)}")
    missing = {"runs", "results"} - tables
    if missing:
        raise StoreError(f"{path}: an mskbench store without its {', '.join(sorted(missing))} table: it "
                         f"is damaged; restore it from a copy, or {_fix(path)}")
    for table in ("runs", "results"):
        lacking = expected_columns(table, found) - columns[table]
        extra = columns[table] - expected_columns(table, found)
        if lacking or extra:
            what = (f"lacks the columns {', '.join(sorted(lacking))}" if lacking else
                    f"has columns {', '.join(sorted(extra))} that no mskbench writes")
            raise StoreError(f"{path}: its {table} table {what} at schema version {found}: the store is "
                             f"damaged or not ours (it was not changed); restore it from a copy, or "
                             f"{_fix(path)}")
    return found


def _locked(exc: sqlite3.OperationalError) -> bool:
    return "locked" in str(exc) or "busy" in str(exc)


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


class ResultsStore:
    """A results.sqlite file (created if missing, unless ``readonly``; see the module
    docstring for what is checked first and what is guaranteed)."""

    def __init__(self, path: str | os.PathLike, readonly: bool = False):
        self.path = os.fspath(path)
        self.readonly = readonly
        found = check_store(self.path, must_exist=readonly, writable=not readonly)
        if readonly:
            if found is None:
                raise StoreError(f"{self.path}: an empty database, not a results store yet; run "
                                 f"`mskbench run --out {os.path.dirname(self.path) or '.'}` first")
            if found < SCHEMA_VERSION:  # an older store of ours is migrated once, even by a reader
                if not os.access(os.path.dirname(os.path.abspath(self.path)), os.W_OK) or \
                        not os.access(self.path, os.W_OK):
                    raise StoreError(f"{self.path}: a results store of schema version {found}, older than "
                                     f"this mskbench's {SCHEMA_VERSION}, in a place it cannot write, so it "
                                     f"cannot be migrated; copy it to a directory you can write and read it "
                                     f"there")
                ResultsStore(self.path).close()
            self._con = _read_only(self.path)
            return
        self._con = sqlite3.connect(self.path, timeout=BUSY_TIMEOUT_S)
        self._write(lambda: self._con.execute("PRAGMA journal_mode=WAL"))
        self._write(lambda: self._con.executescript(_SCHEMA))
        if found is None:
            def init():
                with self._con:
                    self._con.execute("INSERT OR IGNORE INTO meta VALUES ('schema_version', ?)",
                                      (str(SCHEMA_VERSION),))
            self._write(init)
        elif found < SCHEMA_VERSION:
            self._write(lambda: _migrate(self._con, found))

    def _write(self, fn):
        """Run ``fn`` (a write), retrying while another process holds the lock, up to
        :data:`LOCK_WAIT_S` seconds."""
        deadline = time.monotonic() + LOCK_WAIT_S
        while True:
            try:
                return fn()
            except sqlite3.OperationalError as exc:
                if "full" in str(exc):
                    raise DiskFull(self.path) from None
                if "readonly" in str(exc) or "read-only" in str(exc):
                    raise StoreError(f"{self.path}: cannot be written ({exc}); give this user write permission "
                                     f"or choose another --out directory") from None
                if not _locked(exc) or time.monotonic() > deadline:
                    if _locked(exc):
                        raise StoreError(f"{self.path}: another process held the store locked for more "
                                         f"than {LOCK_WAIT_S:g} s; the write was not done") from None
                    raise
                try:
                    self._con.rollback()
                except sqlite3.Error:
                    pass
                time.sleep(0.2)

    def close(self):
        self._con.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def begin_run(self, suite: str, *, git_commit: str | None, machine: dict, versions: dict,
                  selection: dict | None = None) -> str:
        run_id = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%S") + "-" + uuid.uuid4().hex[:6]

        def write():
            with self._con:
                self._con.execute(
                    "INSERT INTO runs (run_id, suite, started_at, finished_at, git_commit, machine, versions, "
                    "schema_version, selection) VALUES (?, ?, ?, NULL, ?, ?, ?, ?, ?)",
                    (run_id, suite, _now(), git_commit, json.dumps(machine, sort_keys=True),
                     json.dumps(versions, sort_keys=True), SCHEMA_VERSION,
                     None if selection is None else json.dumps(selection, sort_keys=True)))
        self._write(write)
        return run_id

    def add_case(self, run_id: str, rows: list[ResultRow], series: dict | None = None) -> None:
        """Write one finished case's rows (and its ``series``: {(case_id, name): data}) in
        one transaction, then fold the write-ahead log into the file."""
        series_rows = [(run_id, cid, name, json.dumps(_jsonable(data)))
                       for (cid, name), data in (series or {}).items()]
        for r in rows:
            r.kind = r.kind or infer_kind(r.method, r.form, r.case_id, r.params)
        result_rows = [(run_id, r.case_id, r.problem, r.form, r.method, json.dumps(r.params, sort_keys=True),
                        r.metric, None if r.value is None else float(r.value), r.unit, r.status, r.message,
                        r.version, None if r.samples is None else json.dumps(_jsonable(list(r.samples))),
                        r.kind or None) for r in rows]

        def write():
            with self._con:
                if series_rows:
                    self._con.executemany("INSERT INTO series VALUES (?, ?, ?, ?)", series_rows)
                self._con.executemany(
                    "INSERT INTO results (run_id, case_id, problem, form, method, params, metric, value, "
                    "unit, status, message, version, samples, kind) "
                    "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)", result_rows)
        self._write(write)
        self._checkpoint()

    def _checkpoint(self):
        try:  # PASSIVE: never waits for readers; what it cannot fold now, a later one does
            self._con.execute("PRAGMA wal_checkpoint(PASSIVE)")
        except sqlite3.OperationalError:
            pass

    def finish_run(self, run_id: str) -> None:
        def write():
            with self._con:
                self._con.execute("UPDATE runs SET finished_at=? WHERE run_id=?", (_now(), run_id))
        self._write(write)
        self._checkpoint()

    def _read(self, fn):
        """Run ``fn`` (a read), waiting while another process holds an exclusive lock (a
        rollback-journal store), up to :data:`LOCK_WAIT_S` seconds."""
        deadline = time.monotonic() + LOCK_WAIT_S
        while True:
            try:
                return fn()
            except (sqlite3.OperationalError, pd.errors.DatabaseError) as exc:
                if not _locked(exc) or time.monotonic() > deadline:
                    if _locked(exc):
                        raise StoreError(f"{self.path}: another process held the store locked for more "
                                         f"than {LOCK_WAIT_S:g} s; try again when it is done") from None
                    raise StoreError(f"{self.path}: SQLite cannot read it ({exc}); restore it from a copy, "
                                     f"or {_fix(self.path)}") from None
                time.sleep(0.2)

    def runs(self) -> pd.DataFrame:
        return self._read(lambda: pd.read_sql_query("SELECT * FROM runs ORDER BY started_at, rowid", self._con))

    def results(self, run_id: str) -> pd.DataFrame:
        """The run's rows; :class:`StoreError` naming the row when one holds damaged JSON."""
        df = self._read(lambda: pd.read_sql_query("SELECT * FROM results WHERE run_id=? ORDER BY rowid",
                                                  self._con, params=(run_id,)))
        for col in ("params", "samples"):
            if col in df:
                for case, text in zip(df["case_id"], df[col]):
                    if isinstance(text, str) and not _is_json(text, dict if col == "params" else list):
                        raise StoreError(f"{self.path}: run {run_id}, case {case!r}: its {col} {str(text)[:40]!r} "
                                         f"is not JSON: the store is damaged; restore it from a copy, or "
                                         f"{_fix(self.path)}")
        return df

    def series(self, run_id: str, case_id: str | None = None) -> dict:
        """{(case_id, name): data} of a run (one case's with ``case_id``)."""
        q = "SELECT case_id, name, data FROM series WHERE run_id=?"
        args = (run_id,)
        if case_id is not None:
            q += " AND case_id=?"
            args = (run_id, case_id)
        out = {}
        for c, n, d in self._read(lambda: self._con.execute(q, args).fetchall()):
            try:
                out[(c, n)] = json.loads(d)
            except (TypeError, ValueError, RecursionError):
                raise StoreError(f"{self.path}: run {run_id}, case {c!r}: its series {n!r} is not JSON: the "
                                 f"store is damaged; restore it from a copy, or {_fix(self.path)}") from None
        return out

    def latest_run(self, suite: str | None = None) -> str | None:
        q = "SELECT run_id FROM runs" + (" WHERE suite=?" if suite else "") + \
            " ORDER BY started_at DESC, rowid DESC LIMIT 1"
        row = self._con.execute(q, (suite,) if suite else ()).fetchone()
        return row[0] if row else None

    def run_info(self, run_id: str) -> dict:
        cur = self._con.execute("SELECT * FROM runs WHERE run_id=?", (run_id,))
        row = cur.fetchone()
        if row is None:
            raise ValueError(f"{self.path}: no run {run_id!r}; runs here: "
                             f"{', '.join(self.runs()['run_id']) or 'none'}")
        info = dict(zip([d[0] for d in cur.description], row))
        for col, kind in (("machine", dict), ("versions", dict), ("selection", dict)):
            text = info.get(col)
            if text and not _is_json(text, kind):
                raise StoreError(f"{self.path}: run {run_id}: its {col} {str(text)[:40]!r} is not JSON: the "
                                 f"store is damaged; restore it from a copy, or {_fix(self.path)}")
        info["machine"] = json.loads(info["machine"] or "{}")
        info["versions"] = json.loads(info["versions"] or "{}")
        info["selection"] = json.loads(info["selection"]) if info.get("selection") else None
        return info


def _is_json(text, kind) -> bool:
    """Whether ``text`` is JSON of type ``kind``."""
    try:
        return isinstance(json.loads(text), kind)
    except (TypeError, ValueError, RecursionError):
        return False


def _params(text) -> dict:
    try:
        p = json.loads(text or "{}")
    except ValueError:
        return {}
    return p if isinstance(p, dict) else {}


def _jsonable(data):
    import numpy as np

    if isinstance(data, dict):
        return {k: _jsonable(v) for k, v in data.items()}
    if isinstance(data, (list, tuple)):
        return [_jsonable(v) for v in data]
    if isinstance(data, np.ndarray):
        return _jsonable(data.tolist())
    if isinstance(data, (float, np.floating)):
        return float(data) if np.isfinite(data) else None
    if isinstance(data, np.integer):
        return int(data)
    return data


def infer_kind(method: str, form: str, case_id: str, params: dict) -> str:
    """The kind of a row written without one (before v5, or by code that names none)."""
    named = {"certified_reference": "reference", "native_reference": "native_reference",
             "compiled_kernels": "kernels", "mjcf_import": "import"}
    if method in named:
        return named[method]
    if form == "micro":
        return "micro"
    if case_id.endswith("/summary") and "steps_s" in params:
        return "summary"
    if "step_s" in params and form in ("explicit", "implicit", "mujoco"):
        return "case"
    # studies of the suites before v5, by their case ids
    for pattern, kind in ((r"^[^/]+/f\d/amin=", "redundancy"), (r"/table5/", "post_optimality"),
                          (r"/limit/", "limit"), (r"^lq_costate/", "costate"), (r"^kick_time_optimal/", "time_optimal"),
                          (r"^scaling/", "scaling"), (r"/moco/", "moco")):
        if re.search(pattern, case_id):
            return f"study:{kind}"
    return "study:other"


def _migrate(con: sqlite3.Connection, found: int) -> None:
    """Bring an older store up to :data:`SCHEMA_VERSION`, one version at a time, and record
    the new version in ``meta``."""
    start = found
    if found < 2:  # v2 added the series table (created by _SCHEMA) and the 'skipped' status
        con.execute("CREATE TABLE IF NOT EXISTS series (run_id TEXT, case_id TEXT, name TEXT, data TEXT)")
        found = 2
    if found < 3:  # v3 added the per-case version hash
        cols = [r[1] for r in con.execute("PRAGMA table_info(results)")]
        if "version" not in cols:
            con.execute("ALTER TABLE results ADD COLUMN version TEXT")
        found = 3
    if found < 4:  # v4 added each run's selection (what --resume must repeat)
        cols = [r[1] for r in con.execute("PRAGMA table_info(runs)")]
        if "selection" not in cols:
            con.execute("ALTER TABLE runs ADD COLUMN selection TEXT")
        found = 4
    if found < 5:  # v5 added timing samples and row kinds (inferred here for older rows)
        cols = [r[1] for r in con.execute("PRAGMA table_info(results)")]
        for col in ("samples", "kind"):
            if col not in cols:
                con.execute(f"ALTER TABLE results ADD COLUMN {col} TEXT")
        rows = con.execute("SELECT rowid, method, form, case_id, params FROM results WHERE kind IS NULL").fetchall()
        con.executemany("UPDATE results SET kind=? WHERE rowid=?",
                        [(infer_kind(m or "", f or "", c or "", _params(p)), rid) for rid, m, f, c, p in rows])
        found = 5
    if start != SCHEMA_VERSION:
        con.execute("UPDATE meta SET value=? WHERE key='schema_version'", (str(SCHEMA_VERSION),))
    con.commit()
