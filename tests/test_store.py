"""The results store: the documented schema, per-case commits, a killed run keeps its
finished cases, newer schemas refused."""

import os
import signal
import sqlite3
import subprocess
import sys
import time

import pytest

from mskbench.bench.results.store import SCHEMA_VERSION, ResultRow, ResultsStore

RUNS = ["run_id", "suite", "started_at", "finished_at", "git_commit", "machine", "versions",
        "schema_version"]
RESULTS = ["run_id", "case_id", "problem", "form", "method", "params", "metric", "value", "unit",
           "status", "message"]


def _columns(path, table):
    con = sqlite3.connect(path)
    cols = [r[1] for r in con.execute(f"PRAGMA table_info({table})")]
    con.close()
    return cols


def test_schema_has_the_documented_columns(tmp_path):
    path = tmp_path / "results.sqlite"
    ResultsStore(path).close()
    assert _columns(path, "runs")[:len(RUNS)] == RUNS
    assert _columns(path, "results")[:len(RESULTS)] == RESULTS


def test_rows_round_trip(tmp_path):
    with ResultsStore(tmp_path / "r.sqlite") as s:
        run = s.begin_run("quick", git_commit="abc", machine={"cores": 2}, versions={"casadi": "x"})
        s.add_case(run, [ResultRow("c1", "kick", "explicit", "rk4", {"step_s": 1e-3}, "cpu_s", 0.5,
                                   "s", "ok"),
                         ResultRow("c1", "kick", "explicit", "rk4", {"step_s": 1e-3}, "stable", 0.0,
                                   "1", "unstable", "diverged")])
        s.finish_run(run)
        df = s.results(run)
        info = s.run_info(run)
    assert list(df["metric"]) == ["cpu_s", "stable"]
    assert info["schema_version"] == SCHEMA_VERSION and info["machine"] == {"cores": 2}
    assert info["finished_at"] is not None


def test_bad_status_rejected():
    with pytest.raises(ValueError, match="status must be one of"):
        ResultRow("c", "p", "f", "m", {}, "cpu_s", 1.0, "s", "diverged")


def test_newer_schema_refused(tmp_path):
    path = tmp_path / "r.sqlite"
    ResultsStore(path).close()
    con = sqlite3.connect(path)
    con.execute("UPDATE meta SET value='99' WHERE key='schema_version'")
    con.commit()
    con.close()
    with pytest.raises(ValueError, match="schema version 99.*Upgrade mskbench"):
        ResultsStore(path)


def test_killed_run_keeps_finished_cases(tmp_path):
    out = tmp_path / "out"
    # two problems' sweeps (no studies): cases finish from the start
    proc = subprocess.Popen([sys.executable, "-m", "mskbench.bench.cli", "run", "--suite", "quick", "--problem", "kick",
                             "--problem", "kick_compliant", "--out", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    db = out / "results.sqlite"
    deadline = time.time() + 400
    n = 0
    try:
        while time.time() < deadline:
            if db.exists():
                try:
                    con = sqlite3.connect(db)
                    n = con.execute("SELECT COUNT(DISTINCT case_id) FROM results "
                                    "WHERE case_id LIKE '%h=%'").fetchone()[0]
                    con.close()
                except sqlite3.OperationalError:
                    n = 0
                if n >= 3:
                    break
            if proc.poll() is not None:
                pytest.fail(f"run ended early: {proc.stderr.read().decode()}")
            time.sleep(0.1)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
    assert n >= 3
    with ResultsStore(db) as s:
        runs = s.runs()
        assert len(runs) == 1 and runs["finished_at"].isna().all()
        df = s.results(runs["run_id"][0])
    assert df["case_id"].nunique() >= 3
    # Every case that is there is whole: the simulation cases have their stable row.
    sims = df[df["kind"] == "case"]
    assert len(sims) and set(sims.groupby("case_id")["metric"].apply(lambda m: "stable" in set(m))) == {True}
