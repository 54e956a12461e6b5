"""The results store: one SQLite file, one row per (case, metric), committed per case.

Schema (version :data:`SCHEMA_VERSION`; columns may be added, never removed)::

    runs(run_id TEXT PRIMARY KEY, suite TEXT, started_at TEXT, finished_at TEXT,
         git_commit TEXT, machine TEXT /*JSON*/, versions TEXT /*JSON*/,
         schema_version INTEGER)
    results(run_id TEXT, case_id TEXT, problem TEXT, form TEXT, method TEXT,
            params TEXT /*JSON*/, metric TEXT, value REAL, unit TEXT, status TEXT,
            message TEXT)
    series(run_id TEXT, case_id TEXT, name TEXT, data TEXT /*JSON*/)   -- since v2
    results.version TEXT: the case's version hash (bench/versioning.py)  -- since v3

``series`` holds a case's trajectories (e.g. optimal excitations) as JSON arrays, written
in the same transaction as its rows. ``status`` is one of :data:`STATUSES`. A run whose ``finished_at`` is NULL was
interrupted; every case it finished is still there, because each case's rows are
committed in one transaction as the case finishes.

A store written by a newer mskbench (higher ``schema_version`` in ``meta``) is refused
with a message that names the fix; older ones are migrated step by step in
:func:`_migrate`.
"""

from __future__ import annotations

import json
import os
import sqlite3
import uuid
from dataclasses import dataclass
from datetime import datetime, timezone

import pandas as pd

SCHEMA_VERSION = 3
STATUSES = ("ok", "unstable", "failed", "timeout", "not_converged", "skipped")

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT);
CREATE TABLE IF NOT EXISTS runs (
    run_id TEXT PRIMARY KEY, suite TEXT, started_at TEXT, finished_at TEXT,
    git_commit TEXT, machine TEXT, versions TEXT, schema_version INTEGER);
CREATE TABLE IF NOT EXISTS results (
    run_id TEXT, case_id TEXT, problem TEXT, form TEXT, method TEXT, params TEXT,
    metric TEXT, value REAL, unit TEXT, status TEXT, message TEXT, version TEXT);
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

    def __post_init__(self):
        if self.status not in STATUSES:
            raise ValueError(f"status must be one of {STATUSES}, got {self.status!r}")


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


class ResultsStore:
    """A results.sqlite file (created if missing)."""

    def __init__(self, path: str | os.PathLike):
        self.path = os.fspath(path)
        self._con = sqlite3.connect(self.path)
        self._con.executescript(_SCHEMA)
        row = self._con.execute("SELECT value FROM meta WHERE key='schema_version'").fetchone()
        if row is None:
            self._con.execute("INSERT INTO meta VALUES ('schema_version', ?)", (str(SCHEMA_VERSION),))
            self._con.commit()
        else:
            found = int(row[0])
            if found > SCHEMA_VERSION:
                self._con.close()
                raise ValueError(
                    f"{self.path}: results store has schema version {found}, newer than this "
                    f"mskbench understands ({SCHEMA_VERSION}). Upgrade mskbench, or write to "
                    f"another --out directory.")
            _migrate(self._con, found)

    def close(self):
        self._con.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def begin_run(self, suite: str, *, git_commit: str | None, machine: dict, versions: dict) -> str:
        run_id = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%S") + "-" + uuid.uuid4().hex[:6]
        self._con.execute("INSERT INTO runs VALUES (?, ?, ?, NULL, ?, ?, ?, ?)",
                          (run_id, suite, _now(), git_commit, json.dumps(machine, sort_keys=True),
                           json.dumps(versions, sort_keys=True), SCHEMA_VERSION))
        self._con.commit()
        return run_id

    def add_case(self, run_id: str, rows: list[ResultRow], series: dict | None = None) -> None:
        """Write one finished case's rows (and its ``series``: {(case_id, name): data}) in
        one transaction."""
        with self._con:
            if series:
                self._con.executemany(
                    "INSERT INTO series VALUES (?, ?, ?, ?)",
                    [(run_id, cid, name, json.dumps(_jsonable(data)))
                     for (cid, name), data in series.items()])
            self._con.executemany(
                "INSERT INTO results (run_id, case_id, problem, form, method, params, metric, value, "
                "unit, status, message, version) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                [(run_id, r.case_id, r.problem, r.form, r.method, json.dumps(r.params, sort_keys=True),
                  r.metric, None if r.value is None else float(r.value), r.unit, r.status, r.message,
                  r.version) for r in rows])

    def finish_run(self, run_id: str) -> None:
        with self._con:
            self._con.execute("UPDATE runs SET finished_at=? WHERE run_id=?", (_now(), run_id))

    def runs(self) -> pd.DataFrame:
        return pd.read_sql_query("SELECT * FROM runs ORDER BY started_at", self._con)

    def results(self, run_id: str) -> pd.DataFrame:
        return pd.read_sql_query("SELECT * FROM results WHERE run_id=? ORDER BY rowid", self._con,
                                 params=(run_id,))

    def series(self, run_id: str, case_id: str | None = None) -> dict:
        """{(case_id, name): data} of a run (one case's with ``case_id``)."""
        q = "SELECT case_id, name, data FROM series WHERE run_id=?"
        args = (run_id,)
        if case_id is not None:
            q += " AND case_id=?"
            args = (run_id, case_id)
        return {(c, n): json.loads(d) for c, n, d in self._con.execute(q, args)}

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
        info["machine"] = json.loads(info["machine"] or "{}")
        info["versions"] = json.loads(info["versions"] or "{}")
        return info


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


def _migrate(con: sqlite3.Connection, found: int) -> None:
    """Bring an older store up to :data:`SCHEMA_VERSION`, one version at a time."""
    if found < 2:  # v2 added the series table (created by _SCHEMA) and the 'skipped' status
        con.execute("CREATE TABLE IF NOT EXISTS series (run_id TEXT, case_id TEXT, name TEXT, data TEXT)")
        found = 2
    if found < 3:  # v3 added the per-case version hash
        cols = [r[1] for r in con.execute("PRAGMA table_info(results)")]
        if "version" not in cols:
            con.execute("ALTER TABLE results ADD COLUMN version TEXT")
        found = 3
    if found != SCHEMA_VERSION:
        con.execute("UPDATE meta SET value=? WHERE key='schema_version'", (str(SCHEMA_VERSION),))
        con.commit()
