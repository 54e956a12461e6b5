"""The results store under damage and contention: bad stores refused by every command with
one line naming the file and the fix, exit 2 and nothing written; migrations recorded;
finished cases readable from the file alone after a kill; a run finishing under another
process's long write lock while a reader still reads."""

import hashlib
import json
import os
import shutil
import sqlite3
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from bench.cli import main
from bench.results.store import SCHEMA_VERSION, ResultRow, ResultsStore, StoreError

ROOT = Path(__file__).resolve().parents[1]


def _foreign(path):
    con = sqlite3.connect(path)
    con.execute("CREATE TABLE results (id INTEGER, score REAL)")
    con.execute("INSERT INTO results VALUES (1, 2.5)")
    con.commit()
    con.close()


def _meta_only(version):
    def make(path):
        con = sqlite3.connect(path)
        con.executescript("CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT); CREATE TABLE runs (run_id TEXT);"
                          "CREATE TABLE results (run_id TEXT);")
        con.execute("INSERT INTO meta VALUES ('schema_version', ?)", (version,))
        con.commit()
        con.close()
    return make


def _good_store(path):
    with ResultsStore(path) as st:
        run = st.begin_run("quick", git_commit=None, machine={}, versions={})
        st.add_case(run, [ResultRow("c/1", "kick", "explicit", "rk4", {}, "rms_error_deg", float(i), "deg", "ok")
                          for i in range(200)])
        st.finish_run(run)


def _truncated(path):
    _good_store(path)
    os.truncate(path, os.path.getsize(path) // 2)


def _overwritten_middle(path):
    _good_store(path)
    size = os.path.getsize(path)
    with open(path, "r+b") as fh:
        fh.seek(size // 2)
        fh.write(os.urandom(4096))


BAD_STORES = {
    "random_bytes": (lambda p: Path(p).write_bytes(os.urandom(20000)), "not an SQLite database"),
    "text_file": (lambda p: Path(p).write_text("run_id,score\n1,2\n"), "not an SQLite database"),
    "empty_file": (lambda p: Path(p).write_bytes(b""), "empty (0 bytes)"),
    "truncated": (_truncated, "damaged or truncated"),
    "overwritten": (_overwritten_middle, "damaged"),
    "foreign_sqlite": (_foreign, "another program's SQLite database"),
    "newer_schema": (_meta_only("99"), "newer than this mskbench"),
    "text_schema": (_meta_only("abc"), "not a whole number"),
    "zero_schema": (_meta_only("0"), "not one mskbench ever wrote"),
    "directory": (lambda p: os.mkdir(p), "is a directory"),
}


def _benchmark_json(tmp_path):
    doc = {"machine_info": {"node": "here"}, "benchmarks": [
        {"name": "test_x", "fullname": "bench/micro.py::test_x", "params": None, "extra_info": {},
         "stats": {"median": 1e-3, "iqr": 1e-4, "rounds": 5}}]}
    p = tmp_path / "bench.json"
    p.write_text(json.dumps(doc))
    return str(p)


def _snapshot(d: Path) -> dict:
    out = {}
    for p in sorted(d.rglob("*")):
        out[str(p.relative_to(d))] = hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else "dir"
    return out


@pytest.mark.parametrize("command", ["run", "simulate", "report", "compare", "export", "ingest"])
@pytest.mark.parametrize("kind", sorted(BAD_STORES))
def test_bad_store_is_refused_by_every_command_and_left_alone(kind, command, tmp_path, capsys):
    make, expected = BAD_STORES[kind]
    out = tmp_path / "out"
    out.mkdir()
    store = out / "results.sqlite"
    make(str(store))
    bench_json = _benchmark_json(tmp_path)  # outside --out
    before = _snapshot(out)
    args = {"run": ["run", "--problem", "kick", "--method", "rk4", "--workers", "0"],
            "simulate": ["simulate", "--problem", "kick", "--method", "rk4", "--step", "0.01"],
            "report": ["report"], "compare": ["compare"], "export": ["export"],
            "ingest": ["ingest", "--benchmark-json", bench_json]}[command]
    code = main(args + ["--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    assert str(store) in lines[0] and expected in lines[0], lines[0]
    assert "--out" in lines[0] or "Upgrade mskbench" in lines[0]
    assert _snapshot(out) == before  # nothing written, the store byte for byte as it was


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0, reason="root reads any file")
def test_unreadable_store_is_refused(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    store = out / "results.sqlite"
    _good_store(store)
    store.chmod(0)
    try:
        assert main(["report", "--out", str(out)]) == 2
        assert "cannot be read" in capsys.readouterr().err
    finally:
        store.chmod(0o644)


def test_store_check_refuses_without_writing_in_python(tmp_path):
    p = tmp_path / "results.sqlite"
    _foreign(p)
    digest = hashlib.sha256(p.read_bytes()).hexdigest()
    with pytest.raises(StoreError, match="another program"):
        ResultsStore(p)
    with pytest.raises(StoreError, match="no results store there"):
        ResultsStore(tmp_path / "missing.sqlite", readonly=True)
    assert not (tmp_path / "missing.sqlite").exists()
    con = sqlite3.connect(p)
    assert {r[0] for r in con.execute("SELECT name FROM sqlite_master")} == {"results"}
    con.close()
    assert hashlib.sha256(p.read_bytes()).hexdigest() == digest


@pytest.mark.parametrize("version", [1, 2])
def test_migration_records_the_new_version(version, tmp_path):
    p = tmp_path / "results.sqlite"
    con = sqlite3.connect(p)
    con.executescript(
        "CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT);"
        "CREATE TABLE runs (run_id TEXT PRIMARY KEY, suite TEXT, started_at TEXT, finished_at TEXT, "
        "git_commit TEXT, machine TEXT, versions TEXT, schema_version INTEGER);"
        "CREATE TABLE results (run_id TEXT, case_id TEXT, problem TEXT, form TEXT, method TEXT, params TEXT, "
        "metric TEXT, value REAL, unit TEXT, status TEXT, message TEXT);")
    con.execute("INSERT INTO meta VALUES ('schema_version', ?)", (str(version),))
    con.execute("INSERT INTO runs VALUES ('r1', 'quick', '2026-01-01', '2026-01-01', NULL, '{}', '{}', ?)", (version,))
    con.execute("INSERT INTO results VALUES ('r1', 'c', 'kick', 'explicit', 'rk4', '{}', 'm', 1.0, 'deg', 'ok', '')")
    con.commit()
    con.close()
    with ResultsStore(p, readonly=True) as st:  # a reader migrates an older store of ours once
        assert len(st.results("r1")) == 1 and "version" in st.results("r1").columns
    con = sqlite3.connect(p)
    assert con.execute("SELECT value FROM meta WHERE key='schema_version'").fetchone()[0] == str(SCHEMA_VERSION)
    con.close()


KILLED_WRITER = textwrap.dedent("""
    import os, sys
    sys.path.insert(0, {root!r})
    from bench.results.store import ResultRow, ResultsStore
    st = ResultsStore({path!r})
    run = st.begin_run("quick", git_commit=None, machine={{}}, versions={{}})
    for k in range(3):
        st.add_case(run, [ResultRow(f"c/{{k}}", "kick", "explicit", "rk4", {{}}, "m", float(k), "1", "ok")])
    os._exit(0)  # killed: no close, no commit of the run's end
""")


def test_a_killed_run_leaves_every_finished_case_in_the_file_alone(tmp_path):
    """The WAL is checkpointed after each case: a copy of results.sqlite without its -wal
    (what a CI artifact upload takes) holds every finished case."""
    p = tmp_path / "results.sqlite"
    subprocess.run([sys.executable, "-c", KILLED_WRITER.format(root=str(ROOT), path=str(p))], check=True,
                   timeout=120)
    copy = tmp_path / "copy"
    copy.mkdir()
    shutil.copy(p, copy / "results.sqlite")
    with ResultsStore(copy / "results.sqlite", readonly=True) as st:
        run = st.latest_run()
        assert st.run_info(run)["finished_at"] is None
        assert sorted(st.results(run)["case_id"]) == ["c/0", "c/1", "c/2"]


LOCK_HOLDER = textwrap.dedent("""
    import sqlite3, sys, time
    con = sqlite3.connect({path!r}, isolation_level=None)
    con.execute("BEGIN IMMEDIATE")  # another process's write lock
    con.execute("INSERT INTO meta VALUES ('foreign_lock', 'held')")
    print("locked", flush=True)
    time.sleep({hold})
    con.execute("ROLLBACK")
""")
HOLD_S = 30


def test_run_finishes_under_a_30s_foreign_write_lock_and_a_reader_still_reads(tmp_path, capsys):
    out = tmp_path / "out"
    args = ["run", "--problem", "kick", "--method", "rk4", "--workers", "0", "--out", str(out)]
    assert main(args) == 0
    capsys.readouterr()
    store = out / "results.sqlite"
    holder = subprocess.Popen([sys.executable, "-c", LOCK_HOLDER.format(path=str(store), hold=HOLD_S)],
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        start = time.monotonic()
        assert main(["report", "--out", str(out)]) == 0  # the reader is not blocked
        assert time.monotonic() - start < HOLD_S / 2
        assert main(args) == 0  # the writer waits for the lock, then stores everything
        assert time.monotonic() - start >= HOLD_S - 1  # it did meet the lock
    finally:
        holder.kill()
        holder.wait()
    with ResultsStore(store, readonly=True) as st:
        runs = st.runs()
        assert len(runs) == 2 and runs["finished_at"].notna().all()
        first, second = (st.results(r) for r in runs["run_id"])
        assert sorted(set(second["case_id"])) == sorted(set(first["case_id"]))


def _bench(**stats):
    return {"name": "test_x", "fullname": "bench/micro.py::test_x", "stats": {"median": 1e-3, **stats}}


BAD_JSON = {
    "numbers": ({"benchmarks": [1, 2, 3]}, "benchmark 0 is int"),
    "string_median": ({"benchmarks": [_bench(median="fast")]}, "stats.median is 'fast'"),
    "negative_median": ({"benchmarks": [_bench(median=-1.0)]}, "stats.median is -1.0"),
    "bool_rounds": ({"benchmarks": [_bench(rounds=True)]}, "stats.rounds is True"),
    "no_stats": ({"benchmarks": [{"name": "test_y"}]}, "'test_y' has no 'stats' object"),
    "no_name": ({"benchmarks": [{"stats": {"median": 1.0}}]}, "has no 'name' string"),
    "params_list": ({"benchmarks": [dict(_bench(), params=[1])]}, "params is list"),
    "empty": ({"benchmarks": []}, "holds no benchmarks"),
    "not_pytest_benchmark": ({"results": []}, "has no 'benchmarks' list"),
    "not_json": ("{not json", "is not JSON"),
}


@pytest.mark.parametrize("kind", sorted(BAD_JSON))
def test_ingest_checks_its_json_first_and_writes_nothing(kind, tmp_path, capsys):
    doc, expected = BAD_JSON[kind]
    bad = tmp_path / "bad.json"
    bad.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    good_out = tmp_path / "good"
    good_out.mkdir()
    _good_store(good_out / "results.sqlite")
    before = _snapshot(good_out)
    for out in (good_out, tmp_path / "fresh"):
        assert main(["ingest", "--benchmark-json", str(bad), "--out", str(out)]) == 2
        lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
        assert len(lines) == 1 and str(bad) in lines[0] and expected in lines[0], lines
    assert _snapshot(good_out) == before  # no empty unfinished run became the report's latest
    assert not (tmp_path / "fresh").exists()


def test_ingest_refuses_a_directory_naming_it(tmp_path, capsys):
    assert main(["ingest", "--benchmark-json", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "is a directory" in err and "does not exist" not in err and not (tmp_path / "o").exists()


def test_compare_of_a_run_with_itself_is_refused(tmp_path, capsys):
    _good_store(tmp_path / "results.sqlite")
    with ResultsStore(tmp_path / "results.sqlite", readonly=True) as st:
        run = st.latest_run()
    assert main(["compare", "--out", str(tmp_path), "--baseline", run, "--candidate", run]) == 2
    assert "the same run" in capsys.readouterr().err


def test_mujoco_warnings_are_not_written_into_the_working_directory(tmp_path, monkeypatch, capsys):
    """A diverging MuJoCo case warns (MuJoCo's default appends to MUJOCO_LOG.TXT in the
    working directory); everything a run writes stays under --out."""
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    out = tmp_path / "out"
    code = main(["simulate", "--problem", "kick_compliant", "--method", "mujoco_euler", "--step", "0.01",
                 "--out", str(out)])
    assert code == 0
    captured = capsys.readouterr()
    assert "MuJoCo warning: Nan, Inf or huge value" in captured.err and "unstable" in captured.out
    assert list(work.iterdir()) == []


def test_export_dest_errors_name_dest(tmp_path, capsys):
    _good_store(tmp_path / "results.sqlite")
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    assert main(["export", "--out", str(tmp_path), "--dest", str(blocker / "sub")]) == 2
    err = capsys.readouterr().err
    assert "--dest" in err and "--out" not in err.split("cannot write there")[0]


def test_resume_with_another_selection_is_refused(tmp_path, capsys):
    """A run records what it was asked for; --resume must repeat it (else it would add other
    cases and mark the run finished)."""
    out = tmp_path / "out"
    assert main(["run", "--problem", "kick", "--method", "rk4", "--workers", "0", "--out", str(out)]) == 0
    with ResultsStore(out / "results.sqlite", readonly=True) as st:
        run = st.latest_run()
        assert st.run_info(run)["selection"]["methods"] == ["rk4"]
        n = len(st.results(run))
    capsys.readouterr()
    code = main(["run", "--problem", "kick", "--method", "explicit_euler", "--workers", "0", "--out", str(out),
                 "--resume", run])
    err = capsys.readouterr().err
    assert code == 2 and "--method was ['rk4'], now ['explicit_euler']" in err, err
    with ResultsStore(out / "results.sqlite", readonly=True) as st:
        assert len(st.results(run)) == n  # nothing added
    assert main(["run", "--problem", "kick", "--method", "rk4", "--workers", "0", "--out", str(out),
                 "--resume", run]) == 0  # the same selection finishes it


MOT = "trial\nversion=1\nnRows=3\nnColumns=2\ninDegrees=yes\nendheader\ntime\thip\n0\t1\n0.1\t2\n0.2\t3\n"


@pytest.mark.parametrize("case,needle", [
    ("no_files", "--ik: file"),
    ("no_model", "--osim: file"),
    ("model_not_osim", "--osim: "),
    ("no_grf", "--grf: file"),
    ("unknown_coordinate", "--ik: coordinates ['knee'] are not columns"),
])
def test_validate_osim_input_errors_name_the_options_and_create_nothing(case, needle, tmp_path, capsys):
    mot = tmp_path / "trial.mot"
    mot.write_text(MOT)
    model, grf = tmp_path / "m.osim", tmp_path / "grf.xml"
    model.write_text("<OpenSimDocument/>")
    grf.write_text("<OpenSimDocument/>")
    args = {"no_files": ("nope.osim", "nope.mot", "nope.xml", "hip"),
            "no_model": ("nope.osim", mot, grf, "hip"),
            "model_not_osim": (mot, mot, grf, "hip"),
            "no_grf": (model, mot, "nope.xml", "hip"),
            "unknown_coordinate": (model, mot, grf, "knee")}[case]
    out = tmp_path / "never"
    code = main(["validate", "--osim", str(args[0]), "--ik", str(args[1]), "--grf", str(args[2]),
                 "--coordinates", args[3], "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and needle in err and "model:" not in err, err
    assert not out.exists()
