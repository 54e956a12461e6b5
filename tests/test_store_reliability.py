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

from mskbench.bench.results import store as store_module
from mskbench.bench.cli import main
from mskbench.bench.results.store import SCHEMA_VERSION, ResultRow, ResultsStore, StoreError
from conftest import returns_within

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


def _free_space_corrupt(path):
    """Every b-tree page's first free block pointed past its end: SQLite opens the file and
    its quick_check reports the damage over several lines (one per page)."""
    _good_store(path)
    data = bytearray(Path(path).read_bytes())
    size = int.from_bytes(data[16:18], "big")
    for off in range(size, len(data), size):
        if data[off] in (0x02, 0x05, 0x0A, 0x0D):   # interior or leaf page of a table or index
            data[off + 1:off + 3] = (size - 2).to_bytes(2, "big")
    Path(path).write_bytes(bytes(data))


BAD_STORES = {
    "free_space": (_free_space_corrupt, "free space corruption"),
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
    from mskbench.bench.results.store import ResultRow, ResultsStore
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
    sys.stdin.readline()  # held until told, then for {hold} s more
    time.sleep({hold})
    con.execute("ROLLBACK")
""")
#: How long the lock holders hold a store, s: several of the busy timeouts the tests set.
HOLD_S = 6


def test_run_finishes_under_a_foreign_write_lock_and_a_reader_still_reads(tmp_path, capsys, monkeypatch):
    """A write lock held longer than SQLite's busy timeout (here 1 s, so that the hold can be
    short) is waited out by the retries: the run stores everything, and a reader is not
    blocked meanwhile."""
    monkeypatch.setattr(store_module, "BUSY_TIMEOUT_S", 1.0)
    out = tmp_path / "out"
    args = ["run", "--problem", "kick", "--method", "rk4", "--workers", "0", "--out", str(out)]
    assert main(args) == 0
    capsys.readouterr()
    store = out / "results.sqlite"
    holder = subprocess.Popen([sys.executable, "-c", LOCK_HOLDER.format(path=str(store), hold=HOLD_S)],
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        # the reader is not blocked: it finishes while the lock is held (until told otherwise)
        assert returns_within(lambda: main(["report", "--out", str(out)]), 300) == 0
        assert holder.poll() is None
        holder.stdin.write("release\n")
        holder.stdin.flush()
        start = time.monotonic()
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
    "huge_median": ('{"benchmarks": [{"name": "test_x", "stats": {"median": 1' + "0" * 400 + '}}]}',
                    "stats.median is 1000"),
    "nested_deep": ("[" * 100_000 + "]" * 100_000, "nested too deeply"),
    "nan_samples": ({"benchmarks": [_bench(data=[1e-3, float("nan")])]}, "stats.data holds nan"),
    "infinite_samples": ({"benchmarks": [_bench(data=[float("inf")])]}, "stats.data holds inf"),
    "negative_samples": ({"benchmarks": [_bench(data=[1e-3, -1.0])]}, "stats.data holds -1.0"),
    "duplicate_names": ({"benchmarks": [_bench(), _bench()]}, "appears more than once"),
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


# -- round three: columns, damaged rows, special files, read-only and full disks, locks ----
def _wrong_columns(table, drop=None, add=None):
    def make(path):
        _good_store(path)
        con = sqlite3.connect(path)
        if drop:
            con.execute(f"ALTER TABLE {table} DROP COLUMN {drop}")
        if add:
            con.execute(f"ALTER TABLE {table} ADD COLUMN {add} TEXT")
        con.commit()
        con.close()
    return make


def _no_table(table):
    def make(path):
        _good_store(path)
        con = sqlite3.connect(path)
        con.execute(f"DROP TABLE {table}")
        con.commit()
        con.close()
    return make


WRONG_COLUMNS = {
    "runs_without_suite": (_wrong_columns("runs", drop="suite"), "runs", "suite"),
    "results_without_value": (_wrong_columns("results", drop="value"), "results", "value"),
    "results_with_extra": (_wrong_columns("results", add="colour"), "results", "colour"),
    "runs_missing": (_no_table("runs"), "runs", "runs"),
}


@pytest.mark.parametrize("command", ["report", "compare", "run"])
@pytest.mark.parametrize("kind", sorted(WRONG_COLUMNS))
def test_our_meta_with_wrong_columns_is_refused_unchanged(kind, command, tmp_path, capsys):
    make, table, column = WRONG_COLUMNS[kind]
    out = tmp_path / "out"
    out.mkdir()
    store = out / "results.sqlite"
    make(store)
    con = sqlite3.connect(store)
    con.execute("PRAGMA journal_mode=DELETE")  # as a copy of a store may be: the check must not turn it to WAL
    con.close()
    before = _snapshot(out)
    args = {"report": ["report"], "compare": ["compare"],
            "run": ["run", "--problem", "kick", "--method", "rk4", "--workers", "0"]}[command]
    assert main(args + ["--out", str(out)]) == 2
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(lines) == 1 and str(store) in lines[0] and table in lines[0] and column in lines[0], lines
    assert _snapshot(out) == before


DAMAGED_ROWS = {
    "params": ("UPDATE results SET params='{oops' WHERE rowid=3", "params"),
    "params_list": ("UPDATE results SET params='[1, 2]' WHERE rowid=3", "params"),
    "samples": ("UPDATE results SET samples='[1, 2' WHERE rowid=5", "samples"),
    "samples_number": ("UPDATE results SET samples='7' WHERE rowid=5", "samples"),
    "machine": ("UPDATE runs SET machine='{x'", "machine"),
    "versions": ("UPDATE runs SET versions='[]'", "versions"),
}


@pytest.mark.parametrize("command", ["report", "export", "compare"])
@pytest.mark.parametrize("kind", sorted(DAMAGED_ROWS))
def test_damaged_row_contents_are_named_with_file_and_row(kind, command, tmp_path, capsys):
    sql, column = DAMAGED_ROWS[kind]
    out = tmp_path / "out"
    out.mkdir()
    store = out / "results.sqlite"
    _good_store(store)
    with ResultsStore(store) as st:  # a second run: compare has a baseline
        run = st.begin_run("quick", git_commit=None, machine={}, versions={})
        st.add_case(run, [ResultRow("c/1", "kick", "explicit", "rk4", {}, "rms_error_deg", 1.0, "deg", "ok")])
        st.finish_run(run)
    con = sqlite3.connect(store)
    con.execute(sql)
    con.commit()
    con.close()
    args = {"report": ["report"], "export": ["export", "--dest", str(tmp_path / "exp")],
            "compare": ["compare"]}[command]
    assert main(args + ["--out", str(out)]) == 2
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    assert str(store) in lines[0] and column in lines[0] and "run" in lines[0], lines[0]
    assert not (tmp_path / "exp").exists()


@pytest.mark.parametrize("command", ["report", "run", "ingest"])
def test_a_fifo_as_the_store_is_refused_at_once(command, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    os.mkfifo(out / "results.sqlite")
    args = {"report": ["report"], "run": ["run", "--problem", "kick", "--method", "rk4", "--workers", "0"],
            "ingest": ["ingest", "--benchmark-json", _benchmark_json(tmp_path)]}[command]
    assert returns_within(lambda: main(args + ["--out", str(out)]), 30) == 2
    err = capsys.readouterr().err
    assert "not a regular file" in err and str(out / "results.sqlite") in err


@pytest.mark.parametrize("target", ["elsewhere/results.sqlite", "missing_dir/x.sqlite"])
def test_a_dangling_symlink_store_is_refused_and_nothing_created(target, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "results.sqlite").symlink_to(tmp_path / target)
    if "elsewhere" in target:
        (tmp_path / "elsewhere").mkdir()
    assert main(["run", "--problem", "kick", "--method", "rk4", "--workers", "0", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "symbolic link" in err and str(tmp_path / target) in err
    assert not (tmp_path / target).exists() and sorted(os.listdir(out)) == ["results.sqlite"]


def test_a_store_on_a_read_only_filesystem_is_read(tmpfs, tmp_path, capsys):
    out = tmpfs.path / "out"
    assert main(["run", "--problem", "kick", "--method", "rk4", "--workers", "0", "--out", str(out)]) == 0
    tmpfs.read_only()
    capsys.readouterr()
    assert main(["compare", "--out", str(out)]) == 2  # one run: nothing to compare, said as such
    assert "damaged" not in capsys.readouterr().err
    assert main(["export", "--out", str(out), "--dest", str(tmp_path / "exp")]) == 0
    assert (tmp_path / "exp").is_dir()
    capsys.readouterr()
    assert main(["report", "--out", str(out)]) == 1  # the report itself cannot be written there
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(lines) == 1 and "Read-only file system" in lines[0] and str(out) in lines[0], lines
    assert main(["run", "--problem", "kick", "--method", "rk4", "--workers", "0", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "read-only" in err and str(out) in err and "damaged" not in err


@pytest.mark.parametrize("command", ["run", "ingest", "report", "export", "kernels"])
def test_a_full_filesystem_is_one_line_and_exit_1(command, tmpfs, tmp_path, capsys, monkeypatch):
    out = tmpfs.path / "out"
    if command in ("report", "export"):
        out.mkdir()
        _good_store(out / "results.sqlite")
    if command == "kernels":
        from mskbench.formulations.catalog import cached_form

        monkeypatch.setenv("MSKBENCH_CACHE", str(tmpfs.path / "cache"))
        cached_form.cache_clear()  # this process's forms hold their kernels: build them anew
    tmpfs.fill()
    args = {"run": ["run", "--problem", "kick", "--method", "rk4", "--workers", "0", "--out", str(out)],
            "ingest": ["ingest", "--benchmark-json", _benchmark_json(tmp_path), "--out", str(out)],
            "report": ["report", "--out", str(out)],
            "export": ["export", "--out", str(out), "--dest", str(tmpfs.path / "exp")],
            "kernels": ["simulate", "--problem", "kick", "--method", "rk4", "--step", "0.01",
                        "--out", str(tmp_path / "o")]}[command]
    assert main(args) == 1
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    assert "No space left" in lines[0] or "full" in lines[0], lines[0]
    assert str(tmpfs.path) in lines[0], lines[0]


EXCLUSIVE_HOLDER = textwrap.dedent("""
    import sqlite3, time
    con = sqlite3.connect({path!r}, isolation_level=None)
    con.execute("PRAGMA journal_mode=DELETE")
    con.execute("BEGIN EXCLUSIVE")  # blocks readers too, on a rollback-journal store
    print("locked", flush=True)
    time.sleep({hold})
    con.execute("ROLLBACK")
""")


def test_a_reader_waits_out_an_exclusive_lock(tmp_path, capsys, monkeypatch):
    """The audit's run gave up after SQLite's busy timeout where it may wait LOCK_WAIT_S (the
    busy timeout is 1 s here, the lock held for several)."""
    monkeypatch.setattr(store_module, "BUSY_TIMEOUT_S", 1.0)
    store = tmp_path / "results.sqlite"
    _good_store(store)
    hold = HOLD_S
    holder = subprocess.Popen([sys.executable, "-c", EXCLUSIVE_HOLDER.format(path=str(store), hold=hold)],
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        start = time.monotonic()
        assert main(["report", "--out", str(tmp_path)]) == 0
        assert time.monotonic() - start >= hold - 2
    finally:
        holder.kill()
        holder.wait()


def test_resume_of_a_run_still_running_is_refused(tmp_path, capsys):
    from mskbench.bench.harness.engine import owned

    out = tmp_path / "out"
    args = ["run", "--problem", "kick", "--method", "rk4", "--workers", "0", "--out", str(out)]
    assert main(args) == 0
    with ResultsStore(out / "results.sqlite", readonly=True) as st:
        first = st.latest_run()
    assert (out / "locks" / f"{first}.lock").read_text() == str(os.getpid())  # the run held its lock
    with ResultsStore(out / "results.sqlite") as st:
        run = st.begin_run("quick", git_commit=None, machine={}, versions={},
                           selection=st.run_info(first)["selection"])
    capsys.readouterr()
    with owned(str(out), run):  # the run's first process, still running
        assert main(args + ["--resume", run]) == 2
        err = capsys.readouterr().err
        assert "still running" in err and run in err and str(os.getpid()) in err
    with ResultsStore(out / "results.sqlite", readonly=True) as st:
        assert st.results(run).empty  # nothing duplicated, nothing written
    assert main(args + ["--resume", run]) == 0  # its owner gone, it resumes
