"""Running units in worker processes and on a Dask cluster: timeouts, crashes, resume."""

import os
import signal
import sqlite3
import subprocess
import sys
import time
from dataclasses import dataclass

import pytest

from mskbench.bench.harness.executor import Unit, run_units
from mskbench.bench.sweeps import Case


def mskbench(*args, **kw):
    return subprocess.run([sys.executable, "-m", "mskbench.bench.cli", *args], capture_output=True, text=True,
                          timeout=900, **kw)


@dataclass(frozen=True)
class CrashStudy:
    """A study whose worker dies (as a crash in compiled code would take it down)."""

    problem: str = "crash"

    def run(self, data_dir=None, cache_dir=None, log=print):
        os.abort()
        yield [], {}


def test_crashing_worker_is_failed_and_the_rest_runs(tmp_path):
    units = [Unit(0, "study", CrashStudy(), "crash", None),
             Unit(1, "case", Case("kick", "explicit", "rk4", 0.01), "kick rk4", 120.0)]
    results = {r.unit.index: r for r in run_units(units, workers=2, refs_dir=str(tmp_path))}
    assert results[0].status == "failed" and "worker process died" in results[0].message
    assert results[1].status == "ok" and results[1].outcome["status"] == "ok"


@pytest.mark.parametrize("workers", ["0", "1", "2"])
def test_timeout_holds_with_any_number_of_workers(workers, tmp_path):
    """--timeout T stops every case at T (its loop's CPU time, recorded ``timeout``; a worker
    past T plus start-up is killed), in this process as in workers; the sweep's summary
    judges the steps that finished and names the ones that timed out."""
    out = tmp_path / "out"
    # Nightly RK4 on kick_compliant at 10-20 us (25 000-50 000 steps, 3 timing repeats) takes
    # several seconds on the VM backend; a 1 s limit stops them while the larger steps finish.
    proc = mskbench("run", "--suite", "nightly", "--problem", "kick_compliant", "--method", "rk4",
                    "--timeout", "1", "--out", str(out), "--workers", workers, "--backend", "vm")
    assert proc.returncode == 0, proc.stderr
    con = sqlite3.connect(out / "results.sqlite")
    rows = con.execute("SELECT case_id, status, message FROM results WHERE status = 'timeout'").fetchall()
    cpu = con.execute("SELECT case_id, value FROM results WHERE metric = 'cpu_s' AND status = 'ok'").fetchall()
    ok = con.execute("SELECT COUNT(*) FROM results WHERE metric = 'stable' AND value = 1").fetchone()[0]
    summary = con.execute("SELECT value, message FROM results WHERE metric = 'max_stable_step_s'").fetchone()
    con.close()
    assert rows and any(c.endswith("h=1e-05") for c, _, _ in rows), rows
    assert all("stopped after 1" in m or "killed after 11 s" in m for _, _, m in rows), rows
    assert all(v <= 1.5 for _, v in cpu), cpu  # no case ran past the limit and was recorded ok
    assert ok >= 3  # the run went on
    assert summary[0] is not None and summary[0] > 1e-5 and "timed out and were not judged" in summary[1], summary


def test_killed_run_resumes(tmp_path):
    out = tmp_path / "out"
    # The VM backend and seven methods: 21 cases, slow enough (about 9 s) to be killed midway.
    methods = [a for m in ("rk4", "explicit_euler", "backward_euler", "implicit_midpoint", "rosenbrock1", "ros2",
                           "sdirk3") for a in ("--method", m)]
    args = ["run", "--suite", "quick", "--problem", "kick_compliant", *methods, "--out", str(out), "--workers", "1",
            "--backend", "vm"]
    p = subprocess.Popen([sys.executable, "-m", "mskbench.bench.cli", *args], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.time() + 300
    db = out / "results.sqlite"
    while time.time() < deadline:  # wait until some cases are committed
        time.sleep(0.2)
        if db.exists():
            try:
                n = sqlite3.connect(db).execute(
                    "SELECT COUNT(DISTINCT case_id) FROM results WHERE case_id LIKE '%h=%'").fetchone()[0]
            except sqlite3.OperationalError:
                n = 0
            if n >= 8:
                break
    os.killpg(p.pid, signal.SIGKILL)
    p.wait()
    con = sqlite3.connect(db)
    run, finished = con.execute("SELECT run_id, finished_at FROM runs").fetchone()
    before = con.execute("SELECT COUNT(DISTINCT case_id) FROM results").fetchone()[0]
    con.close()
    assert finished is None and before >= 8  # readable, every committed case there
    proc = mskbench(*args, "--resume", run)
    assert proc.returncode == 0, proc.stderr
    assert "resuming" in proc.stdout
    con = sqlite3.connect(db)
    finished = con.execute("SELECT finished_at FROM runs WHERE run_id = ?", (run,)).fetchone()[0]
    dup = con.execute("SELECT case_id, metric, COUNT(*) FROM results GROUP BY case_id, metric "
                      "HAVING COUNT(*) > 1").fetchall()
    from mskbench.bench.harness.suites import get_suite
    sweeps = [s for s in get_suite("quick") if getattr(s, "problem", None) == "kick_compliant" and hasattr(s, "steps")
              and s.method in methods]
    summaries = con.execute("SELECT COUNT(DISTINCT case_id) FROM results WHERE case_id LIKE '%/summary'").fetchone()[0]
    con.close()
    assert finished is not None and not dup
    assert summaries == len(sweeps)


def test_unanswering_scheduler_fails_fast(tmp_path):
    start = time.time()
    proc = mskbench("run", "--suite", "quick", "--scheduler", "tcp://127.0.0.1:9", "--out", str(tmp_path))
    assert proc.returncode == 2 and "tcp://127.0.0.1:9" in proc.stderr and "no Dask scheduler" in proc.stderr
    assert time.time() - start < 60


def test_quick_suite_on_a_local_dask_cluster(tmp_path):
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        # one problem of the quick suite with its studies (the whole suite runs in test_cli)
        proc = mskbench("run", "--suite", "quick", "--problem", "kick",
                        "--scheduler", cluster.scheduler_address, "--out", str(tmp_path), "--quiet")
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.strip() == ""  # --quiet
    con = sqlite3.connect(tmp_path / "results.sqlite")
    statuses = dict(con.execute("SELECT status, COUNT(*) FROM results GROUP BY status").fetchall())
    workers = {p for (p,) in con.execute("SELECT DISTINCT json_extract(params, '$.worker') FROM results "
                                         "WHERE case_id LIKE '%h=%'")}
    finished = con.execute("SELECT finished_at FROM runs").fetchone()[0]
    studies = {m for (m,) in con.execute("SELECT DISTINCT method FROM results WHERE kind LIKE 'study:%'")}
    con.close()
    assert finished is not None and statuses.get("ok", 0) > 500 and "failed" not in statuses, statuses
    assert {"stiffness", "cvodes_bdf"} <= studies  # the studies ran on the cluster too
    assert workers and None not in workers
