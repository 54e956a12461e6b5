"""Run comparison: regressions injected into a real run are caught; an unchanged rerun passes."""

import json
import os
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import own_session_env, source_copy

from mskbench.bench.commands.bisect import source_tree_cli
from mskbench.bench.results.compare import CALIBRATIONS, CPU_SHARE, compare_runs, is_timing
from mskbench.bench.results.store import ResultRow, ResultsStore


def mskbench(*args):
    return subprocess.run([sys.executable, "-m", "mskbench.bench.cli", *args], capture_output=True, text=True,
                          timeout=600)


#: Timing runs recorded on a quiet 2-core machine by ``tests/recorded/record_timings.py``
#: (its docstring says which): the comparison is judged on recorded samples, so that no test
#: depends on the speed of the machine it runs on.
#: What a sample records of the machine beside a timing (not scaled by :func:`timings_as`).
MACHINE = (*CALIBRATIONS, CPU_SHARE)
RECORDED = json.loads((Path(__file__).parent / "recorded" / "timings.json").read_text())


def replay(path, runs) -> list[str]:
    """Recorded runs stored anew at ``path``, rows as they were measured; their run ids."""
    def rows(rec):
        return [ResultRow(r["case_id"], r["problem"], r["form"], r["method"],
                          json.loads(r["params"]) if r["params"] else {}, r["metric"], r["value"], r["unit"],
                          r["status"], r["message"] or "", r["version"] or "",
                          json.loads(r["samples"]) if r["samples"] else None, r["kind"] or "")
                for r in rec["rows"]]

    ids = []
    with ResultsStore(path) as store:
        for rec in runs:
            run = store.begin_run(rec["suite"], git_commit=None, machine=rec["machine"], versions=rec["versions"])
            case_rows = rows(rec)
            for case in dict.fromkeys(r.case_id for r in case_rows):
                store.add_case(run, [r for r in case_rows if r.case_id == case])
            store.finish_run(run)
            ids.append(run)
    return ids


@pytest.fixture
def two_runs(tmp_path):
    """An unchanged rerun of a small sweep, as recorded."""
    out = tmp_path / "cmp"
    out.mkdir()
    replay(out / "results.sqlite", RECORDED["rerun"])
    return out


def test_unchanged_rerun_passes(two_runs):
    proc = mskbench("compare", "--out", str(two_runs))  # the default settings
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "no regression" in proc.stdout and "judged 6 of 6 cases" in proc.stdout, proc.stdout


def _inject(out, edit):
    """A third run: the latest run's rows copied with ``edit(row)`` applied."""
    with ResultsStore(os.path.join(out, "results.sqlite")) as store:
        latest = store.latest_run()
        info = store.run_info(latest)
        df = store.results(latest)
        run = store.begin_run(info["suite"], git_commit=info["git_commit"], machine=info["machine"],
                              versions=info["versions"])
        rows = []
        for r in df.itertuples(index=False):
            row = ResultRow(case_id=r.case_id, problem=r.problem, form=r.form, method=r.method,
                            params=json.loads(r.params), metric=r.metric,
                            value=None if r.value != r.value else r.value, unit=r.unit, status=r.status,
                            message=r.message, version=r.version, kind=r.kind if isinstance(r.kind, str) else "",
                            samples=json.loads(r.samples) if isinstance(r.samples, str) else None)
            rows.append(edit(row) or row)
        store.add_case(run, rows)
        store.finish_run(run)
        return latest, run


@pytest.mark.parametrize("what", ["slower", "diverges", "objective"])
def test_injected_regression_is_caught(two_runs, tmp_path, what):
    import shutil

    out = tmp_path / "store"
    shutil.copytree(two_runs, out)

    def edit(row):
        if what == "slower" and row.metric == "cpu_s_per_step" and row.case_id.endswith("h=0.002"):
            row.value *= 2.0
            row.samples = [2.0 * v for v in row.samples]
        if what == "diverges" and row.case_id.endswith("h=0.005"):
            row.status = "unstable"
            if row.metric == "stable":
                row.value = 0.0
        if what == "objective" and row.metric == "rms_error_deg" and row.case_id.endswith("h=0.001"):
            row.value *= 1.5
        return row

    base, cand = _inject(str(out), edit)
    proc = mskbench("compare", "--out", str(out), "--baseline", base, "--candidate", cand)
    assert proc.returncode == 1, proc.stdout
    assert "REGRESSION" in proc.stdout
    with ResultsStore(out / "results.sqlite") as store:
        cmp = compare_runs(store, base, cand)
    reg = cmp.regressions
    expected = {"slower": "cpu_s_per_step", "diverges": "status", "objective": "rms_error_deg"}[what]
    assert expected in set(reg["metric"]), reg
    html = (out / "report.html").read_text()
    assert "Comparison with run" in html and "REGRESSION" in html


def test_real_slowdown_of_one_method_is_caught_and_a_rerun_is_not(tmp_path):
    """Recorded: RK4 twice as it is, then with every step done twice (the same results at
    twice the cost, the same code version)."""
    runs = replay(tmp_path / "results.sqlite", RECORDED["slowdown"])
    with ResultsStore(tmp_path / "results.sqlite", readonly=True) as store:
        same = compare_runs(store, runs[0], runs[1])
        slow = compare_runs(store, runs[1], runs[2])
    assert not same.has_regression, same.table[same.table["verdict"] == "regression"]
    reg = slow.regressions
    assert set(reg["metric"]) == {"cpu_s_per_step"} and len(reg) == 2, slow.table
    assert (reg["ratio"] > 1.5).all() and (reg["p_value"] <= 0.05).all()
    # accuracy is unchanged: the slow steps compute the same thing
    acc = slow.table[slow.table["metric"] == "rms_error_deg"]
    assert (acc["verdict"] == "same").all()


def test_single_timings_wait_for_a_noise_floor(tmp_path):
    """A timing measured once per run is judged against twice its time until history gives
    it a noise floor (issue 43: doubled NLP solves went unflagged for three runs); then a
    change beyond the floor is flagged, one within it is not."""
    path = tmp_path / "r.sqlite"
    with ResultsStore(path) as store:
        runs = []
        for wall in (1.0, 1.2, 0.9, 1.1, 1.3, 2.5):
            run = store.begin_run("s", git_commit=None, machine={"hostname": "h"}, versions={})
            store.add_case(run, [ResultRow("p/f3", "p", "collocation", "lgr3", {}, "wall_s", wall, "s", "ok",
                                           version="v1", kind="study:redundancy")])
            runs.append(run)
        first = compare_runs(store, runs[0], runs[1])  # no history: within twice the time
        assert first.table["verdict"].tolist() == ["same"], first.table
        within = compare_runs(store, runs[3], runs[4])  # 1.3 / 1.1 within the floor 1.2 / 0.9
        assert within.table["verdict"].tolist() == ["same"]
        beyond = compare_runs(store, runs[4], runs[5])  # 2.5 / 1.3 = 1.9 > floor 1.44
        assert beyond.has_regression and "noise floor" in beyond.regressions["note"].iloc[0]
        doubled = compare_runs(store, runs[0], runs[5], history=False)  # 2.5x with no history
        assert doubled.has_regression and "single measurement" in doubled.regressions["note"].iloc[0]


def test_a_doubled_study_solve_is_flagged_on_the_first_comparison(tmp_path, monkeypatch):
    """Issue 43: a study's timed solves measured once went unjudged (24 of 30 doubled NLP
    solves). The static-dynamic limit study, run for real twice: as it is, then with every
    IPOPT solve done three times (the same result at about three times the cost;
    measured, the solve done twice was 1.4-2x). Its timed solves carry
    repeated samples, and the slower run is a regression on the first comparison, with
    no history; the unchanged objective is the same."""
    from mskbench.bench.harness.engine import run
    from mskbench.bench.harness.options import RunOptions
    from mskbench.bench.studies import LimitStudy
    from mskbench.formulations.collocation import CollocationSolver

    study = LimitStudy("kick_redundancy", n_intervals=50, repeats=5)  # 5 a side: 0.1-0.2 s solves on a loaded CI
    options = RunOptions(workers=0, console="quiet")
    out = str(tmp_path)
    first = run([study], out, options)
    solve = CollocationSolver.solve

    def thrice(self, *args, **kwargs):  # a repeated solve costs less than the first: 3x, not 2x
        spent = solve(self, *args, **kwargs).cpu_s + solve(self, *args, **kwargs).cpu_s
        res = solve(self, *args, **kwargs)
        res.cpu_s += spent
        return res

    monkeypatch.setattr(CollocationSolver, "solve", thrice)
    doubled = run([study], out, options)
    # the solves are timed for real; the machine's speed beside them is set to the first
    # run's, so that another process loading the machine between the runs is not judged
    timings_as(tmp_path / "results.sqlite", doubled, like=first, only=CALIBRATIONS)
    with ResultsStore(tmp_path / "results.sqlite", readonly=True) as store:
        rows = store.results(first)
        cpu = rows[rows["metric"] == "cpu_s"]
        assert len(cpu) == 2 and all(len(json.loads(s)) == study.repeats for s in cpu["samples"]), cpu
        cmp = compare_runs(store, first, doubled, history=False)
    t = cmp.table
    timed = t[t["metric"] == "cpu_s"]
    assert (timed["verdict"] == "regression").all() and (timed["ratio"] > 1.5).all(), timed
    assert (t[t["metric"] == "objective"]["verdict"] == "same").all(), t


def test_a_run_that_stopped_early_is_too_short_to_judge(tmp_path):
    """Measured: an unstable case that diverges after 13 steps is timed once over 60-140 us,
    and unchanged code moved its step time by 1.68x (single_mtu, explicit Euler at 10 ms),
    a false regression. Its step time is too short to judge; the same step times over a
    total long enough are judged."""
    path = tmp_path / "r.sqlite"

    def case(per_step, total):
        common = dict(case_id="p/s/explicit/explicit_euler/h=0.01", problem="p", form="explicit",
                      method="explicit_euler", params={}, status="unstable", version="v", kind="case")
        return [ResultRow(metric="cpu_s_per_step", value=per_step, unit="s", **common),
                ResultRow(metric="cpu_s", value=total, unit="s", **common)]

    with ResultsStore(path) as store:
        runs = []
        for per_step, total in ((4.4e-6, 5.7e-5), (1.1e-5, 1.4e-4), (4.4e-6, 0.1), (1.1e-5, 0.25)):
            run = store.begin_run("s", git_commit=None, machine={"hostname": "h"}, versions={})
            store.add_case(run, case(per_step, total))
            runs.append(run)
        brief = compare_runs(store, runs[0], runs[1], history=False).table
        long = compare_runs(store, runs[2], runs[3], history=False).table
    step = brief[brief["metric"] == "cpu_s_per_step"]
    assert step["verdict"].tolist() == ["same"] and "too short to judge" in step["note"].iloc[0], brief
    step = long[long["metric"] == "cpu_s_per_step"]
    assert step["verdict"].tolist() == ["regression"], long  # 2.5x, measured once over 0.1-0.25 s


def test_timings_beside_a_judged_one_are_informational(tmp_path):
    """Measured between two quiet runs of unchanged code: a kernels case's per-call cost
    moved by 1.68x (measured once a run, while the other workers compile), and a solve's
    wall time moves with its cpu_s. Neither is judged on its own: the step times that call
    the kernels are, and the solve's repeated cpu_s is."""
    path = tmp_path / "r.sqlite"
    kernels = dict(case_id="p/explicit/kernels", problem="p", form="explicit", method="compiled_kernels",
                   params={}, status="ok", version="v", kind="kernels")
    solve = dict(case_id="p/f3/N=50/hot", problem="p", form="collocation", method="lgr3", params={},
                 status="ok", version="v", kind="study:redundancy")
    with ResultsStore(path) as store:
        runs = []
        for k, cpu, wall in ((1.0e-6, [0.30, 0.31, 0.29], 0.3), (1.7e-6, [0.31, 0.30, 0.32], 0.9)):
            run = store.begin_run("s", git_commit=None, machine={"hostname": "h"}, versions={})
            store.add_case(run, [ResultRow(metric="kernel_s_rhs", value=k, unit="s", **kernels)])
            store.add_case(run, [ResultRow(metric="cpu_s", value=sorted(cpu)[1], unit="s", samples=cpu, **solve),
                                 ResultRow(metric="wall_s", value=wall, unit="s", **solve)])
            runs.append(run)
        t = compare_runs(store, runs[0], runs[1], history=False).table
    v = dict(zip(t["metric"], t["verdict"]))
    assert v == {"kernel_s_rhs": "info", "cpu_s": "same", "wall_s": "info"}, t
    assert not (t["verdict"] == "regression").any()


def test_rank_test_needs_separated_samples(tmp_path):
    """Ratio beyond the factor but overlapping samples: not a regression (the p-value says
    why); separated samples: a regression with its p-value."""
    path = tmp_path / "r.sqlite"
    with ResultsStore(path) as store:
        runs = []
        for samples in ([1.0, 1.1, 1.2], [1.05, 3.0, 4.0], [2.9, 3.1, 3.3]):
            run = store.begin_run("s", git_commit=None, machine={"hostname": "h"}, versions={})
            store.add_case(run, [ResultRow("p/e/rk4/h=0.001", "p", "explicit", "rk4", {}, "cpu_s_per_step",
                                           sorted(samples)[1], "s", "ok", version="v", kind="case",
                                           samples=samples)])
            runs.append(run)
        overlap = compare_runs(store, runs[0], runs[1], history=False)
        assert not overlap.has_regression and "overlap" in overlap.table["note"].iloc[0]
        apart = compare_runs(store, runs[0], runs[2], history=False)
        assert apart.has_regression and apart.regressions["p_value"].iloc[0] == pytest.approx(0.05)


def test_changed_objective_and_edited_case(tmp_path):
    path = tmp_path / "r.sqlite"
    with ResultsStore(path) as store:
        runs = []
        for objective, version in ((0.3235, "v1"), (0.3300, "v1"), (0.3300, "v2")):
            run = store.begin_run("s", git_commit=None, machine={"hostname": "h"}, versions={})
            store.add_case(run, [ResultRow("p/f3", "p", "collocation", "lgr3", {}, "objective", objective,
                                           "1", "ok", version=version)])
            runs.append(run)
        cmp = compare_runs(store, runs[0], runs[1])
        assert cmp.has_regression and cmp.regressions["metric"].tolist() == ["objective"]
        cmp = compare_runs(store, runs[1], runs[2])  # redefined case: listed, never judged
        assert not cmp.has_regression and cmp.table["verdict"].tolist() == ["redefined"]
        assert cmp.settings["judged"] == 0 and cmp.settings["cases"] == 1
        from mskbench.bench.results.compare import format_comparison

        text = format_comparison(cmp)
        assert "judged 0 of 1 cases" in text and "nothing judged" in text and "no regression" not in text
        assert "redefined (listed, not judged): p/f3" in text


def test_objective_of_an_unconverged_solve_is_not_judged(tmp_path):
    """Where a solve stopped at its iteration or time limit moves with the machine: its
    objective is informational, its status judged (the quick suite's gait start from standing)."""
    with ResultsStore(tmp_path / "r.sqlite") as store:
        runs = []
        for objective, status in ((13.65, "not_converged"), (13.71, "not_converged"), (1.79, "ok"), (13.7, "timeout")):
            run = store.begin_run("s", git_commit=None, machine={"hostname": "h"}, versions={})
            store.add_case(run, [ResultRow("g/standing", "g", "implicit", "backward_euler", {}, "objective",
                                           objective, "1", status, version="v1")])
            runs.append(run)
        both = compare_runs(store, runs[0], runs[1]).table
        assert not compare_runs(store, runs[0], runs[1]).has_regression
        assert both.loc[both["metric"] == "objective", "verdict"].tolist() == ["info"]
        worse = compare_runs(store, runs[2], runs[3])
        assert worse.has_regression and worse.regressions["metric"].tolist() == ["status"]


def test_bad_baselines_are_clear_errors(tmp_path):
    path = tmp_path / "r.sqlite"
    with ResultsStore(path) as store:
        a = store.begin_run("quick", git_commit=None, machine={"hostname": "h1"}, versions={})
        b = store.begin_run("nightly", git_commit=None, machine={"hostname": "h1"}, versions={})
        c = store.begin_run("quick", git_commit=None, machine={"hostname": "h2"}, versions={})
        with pytest.raises(ValueError, match="no run 'nope'"):
            compare_runs(store, "nope", a)
        with pytest.raises(ValueError, match="ran different suites"):
            compare_runs(store, a, b)
        assert compare_runs(store, a, c).settings["same_machine"]  # a hostname is not a machine
        with pytest.raises(ValueError, match="no earlier run of suite 'quick'"):
            compare_runs(store, None, a)


HW = {"cpu": "AMD EPYC", "cores": 2, "memory_bytes": 24 << 30}


def _timed_case(store, machine, per_step, rms, worker=None):
    """A run of one fixed-step case: sampled cpu_s_per_step around ``per_step``, an error."""
    run = store.begin_run("s", git_commit=None, machine=machine, versions={})
    params = {"worker": worker or f"{machine.get('name') or ''}|{machine['cpu']}|{machine['cores']}"}
    common = dict(case_id="p/e/rk4/h=0.001", problem="p", form="explicit", method="rk4", params=params,
                  status="ok", version="v", kind="case")
    store.add_case(run, [ResultRow(metric="cpu_s_per_step", value=per_step, unit="s",
                                   samples=[per_step * f for f in (0.99, 1.0, 1.01)], **common),
                         ResultRow(metric="rms_error_deg", value=rms, unit="deg", **common)])
    store.finish_run(run)
    return run


def test_machines_match_by_name_or_hardware_and_only_timings_need_one(tmp_path):
    """Issue 43: a CI runner's new hostname is the same machine (its hardware); a name
    (--machine, MSKBENCH_MACHINE) decides where given. Across machines the accuracy and
    statuses are judged and the timings are not; the default baseline is then the
    previous run on any machine."""
    with ResultsStore(tmp_path / "r.sqlite") as store:
        a = _timed_case(store, dict(HW, hostname="runner-1"), 1e-5, 0.1, worker="runner-1|AMD EPYC|2")
        b = _timed_case(store, dict(HW, hostname="runner-2"), 2e-5, 0.1)  # an old and a new worker string
        slow = compare_runs(store, a, b, history=False)
        assert set(slow.regressions["metric"]) == {"cpu_s_per_step"}, slow.table
        c = _timed_case(store, dict(HW, hostname="x", name="laptop"), 4e-5, 0.2)
        other = compare_runs(store, None, c, history=False)  # no earlier run of 'laptop': any machine
        assert other.baseline == b and not other.settings["same_machine"]
        verdicts = dict(zip(other.table["metric"], other.table["verdict"]))
        assert verdicts == {"cpu_s_per_step": "incomparable", "rms_error_deg": "regression"}, other.table
        from mskbench.bench.results.compare import format_comparison

        assert "timings are not" in format_comparison(other)
        d = _timed_case(store, dict(HW, hostname="y", name="laptop"), 4e-5, 0.2)
        assert compare_runs(store, None, d, history=False).baseline == c  # the same name: the same machine


def test_noise_floors_are_learnt_from_clean_values_only():
    """Issue 43: regressed, fixed and regressed again: the regressed values teach no floor,
    so the same regression coming back is flagged; an accepted speed-up keeps its history."""
    from mskbench.bench.results.compare import clean_floor

    assert clean_floor([1.0, 1.05, 2.0, 1.0], 1.5) == pytest.approx(1.05)
    assert clean_floor([1.0, 2.0, 1.0, 2.0, 1.02], 1.5) == pytest.approx(1.02)
    assert clean_floor([1.0, 1.1], 1.5) is None
    assert clean_floor([1.0, 0.5, 0.5, 0.52], 1.5) == pytest.approx(2.0)  # faster values are clean


def test_a_regression_back_after_a_fix_is_flagged(tmp_path):
    """Single measurements of a study: 1 s four times, then 2 s, 1 s, 2 s: the last run is
    still a regression (before issue 43 the first 2 s raised the floor to 2x)."""
    with ResultsStore(tmp_path / "r.sqlite") as store:
        runs = []
        for wall in (1.0, 1.05, 0.98, 1.02, 2.0, 1.0, 2.0):
            run = store.begin_run("s", git_commit=None, machine={"hostname": "h"}, versions={})
            store.add_case(run, [ResultRow("p/f3", "p", "collocation", "lgr3", {}, "wall_s", wall, "s", "ok",
                                           version="v1", kind="study:redundancy")])
            runs.append(run)
        assert compare_runs(store, runs[3], runs[4]).has_regression
        assert compare_runs(store, runs[5], runs[6]).has_regression


def test_nothing_judged_and_disturbed_are_inconclusive(tmp_path):
    """Issue 43: a comparison that judged no case exits 3, not 0; so does one that left a
    timing that moved unjudged because the calibration says the machine was disturbed."""
    from mskbench.bench.results.verdict import comparison_verdict

    with ResultsStore(tmp_path / "r.sqlite") as store:
        runs = []
        for version in ("v1", "v2"):
            run = store.begin_run("s", git_commit=None, machine={"hostname": "h"}, versions={})
            store.add_case(run, [ResultRow("p/f3", "p", "collocation", "lgr3", {}, "objective", 1.0, "1", "ok",
                                           version=version)])
            runs.append(run)
        assert comparison_verdict(compare_runs(store, *runs)).exit_code == 3
        cal = {}
        for per_step, calib in ((1e-5, 5e-3), (1.4e-5, 3e-3), (5e-5, 3e-3)):
            run = store.begin_run("t", git_commit=None, machine={"hostname": "h"}, versions={})
            common = dict(case_id="p/e/rk4/h=0.001", problem="p", form="explicit", method="rk4", params={},
                          status="ok", version="v", kind="case")
            store.add_case(run, [
                ResultRow(metric="cpu_s_per_step", value=per_step, unit="s",
                          samples=[per_step * f for f in (0.99, 1.0, 1.01)], **common),
                ResultRow(metric="calibration_compiled_s", value=calib, unit="s",
                          samples=[calib * f for f in (1.01, 1.0, 0.99)], **common)])
            cal[per_step] = run
        base, loaded, slower = cal[1e-5], cal[1.4e-5], cal[5e-5]
        # 1.4x the time where the calibration ran 0.6x (the baseline's machine was the slow
        # one): 2.3x relative to it, but only 1.4x as measured: the disturbance explains it
        cmp = compare_runs(store, base, loaded, history=False)
        assert not cmp.has_regression and cmp.table["verdict"].tolist() == ["disturbed", "info"], cmp.table
        assert comparison_verdict(cmp).exit_code == 3 and "not judged" in cmp.table["note"].iloc[0]
        cmp = compare_runs(store, base, slower, history=False)  # 5x: more than any disturbance explains
        assert cmp.has_regression and comparison_verdict(cmp).exit_code == 1


def test_version_one_store_is_migrated(tmp_path):
    path = tmp_path / "old.sqlite"
    con = sqlite3.connect(path)
    con.executescript("""
        CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT);
        INSERT INTO meta VALUES ('schema_version', '1');
        CREATE TABLE runs (run_id TEXT PRIMARY KEY, suite TEXT, started_at TEXT, finished_at TEXT,
                           git_commit TEXT, machine TEXT, versions TEXT, schema_version INTEGER);
        CREATE TABLE results (run_id TEXT, case_id TEXT, problem TEXT, form TEXT, method TEXT,
                              params TEXT, metric TEXT, value REAL, unit TEXT, status TEXT, message TEXT);
        INSERT INTO runs VALUES ('r1', 'quick', '2026-01-01', '2026-01-01', NULL, '{}', '{}', 1);
        INSERT INTO results VALUES ('r1', 'c', 'p', 'f', 'm', '{}', 'cpu_s', 1.0, 's', 'ok', '');
    """)
    con.commit()
    con.close()
    with ResultsStore(path) as store:
        df = store.results("r1")
        assert "version" in df.columns and df["value"].tolist() == [1.0]
        run = store.begin_run("quick", git_commit=None, machine={}, versions={})
        store.add_case(run, [ResultRow("c", "p", "f", "m", {}, "cpu_s", 2.0, "s", "ok", version="x")],
                       {("c", "t"): [1, 2]})
        assert store.series(run) == {("c", "t"): [1, 2]}


def test_pytest_benchmark_json_is_ingested_and_compared(tmp_path):
    js = tmp_path / "micro.json"
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-n", "0", "bench/micro.py", "--benchmark-only",
                           "-k", "explicit_rhs and not compiled and (kick or single)",
                           f"--benchmark-json={js}", "-p", "no:cacheprovider"],
                          capture_output=True, text=True, timeout=600, env=own_session_env(),
                          cwd=os.path.dirname(os.path.dirname(__file__)))
    assert proc.returncode == 0, proc.stdout[-2000:]
    out = tmp_path / "store"
    for _ in range(2):
        p = mskbench("ingest", "--benchmark-json", str(js), "--out", str(out))
        assert p.returncode == 0, p.stderr
    with ResultsStore(out / "results.sqlite") as store:
        df = store.results(store.latest_run())
        cpu = df[df["metric"] == "cpu_s"]
        assert len(cpu) == 3 and (cpu["value"] > 0).all() and set(cpu["form"]) == {"micro"}
        assert compare_runs(store).table["verdict"].eq("same").all()  # the same file twice
    assert "Micro-benchmarks" in (out / "report.html").read_text()
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    p = mskbench("ingest", "--benchmark-json", str(bad), "--out", str(out))
    assert p.returncode == 2 and "no 'benchmarks' list" in p.stderr


#: The code-edit scenarios of issue 29, run in a copy of the checkout: (what, file, old, new).
EDITS = {
    "comment": ("bench/harness/engine.py", None, "\n# a comment appended: changes nothing measured\n"),
    # a comment and a docstring in the problem's module: its definition is unchanged (issue 43)
    "problem_comment": ("formulations/problems/kick_compliant.py", '"""', '# a comment\n"""An edited docstring. '),
    "slowdown": ("bench/methods/driver.c", "        msk_call(&P->kernels[KERNEL_RHS], in, 2, out, 2);\n",
                 "        msk_call(&P->kernels[KERNEL_RHS], in, 2, out, 2);\n"
                 "        msk_call(&P->kernels[KERNEL_RHS], in, 2, out, 2);\n"),
    "accuracy": ("bench/methods/explicit.py", "    B = (1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0)\n",
                 "    B = (1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0 + 1e-4)\n"),
}


def timings_as(store_path, run: str, like: str, factor: float = 1.0, only=None) -> None:
    """Give ``run``'s timings those recorded in ``like`` times ``factor`` (its calibration
    samples and CPU shares unscaled; ``only``: just these metrics): what a code edit costs
    is measured by the benchmarks, while this test judges what the comparison makes of a
    cost, naming the edit, on any machine, loaded or not."""
    con = sqlite3.connect(store_path)
    rows = con.execute("SELECT case_id, metric, value, samples FROM results WHERE run_id = ?", (like,)).fetchall()
    for case, metric, value, samples in rows:
        if (not is_timing(metric) and metric not in MACHINE) or (only is not None and metric not in only):
            continue
        f = 1.0 if metric in MACHINE else factor
        scaled = json.dumps([f * v for v in json.loads(samples)]) if samples else None
        con.execute("UPDATE results SET value = ?, samples = ? WHERE run_id = ? AND case_id = ? AND metric = ?",
                    (None if value is None else f * value, scaled, run, case, metric))
    con.commit()
    con.close()


def test_code_edits_are_judged_and_named(tmp_path):
    """Issue 29's rows, in a copy of the checkout: a comment appended to the harness
    compares clean; RK4's stage loop in driver.c calling the rhs kernel twice is a timing
    regression naming driver.c; an edit of RK4's weights is an accuracy regression naming
    explicit.py; a changed step grid is redefined, listed and not judged. The edits and the
    runs are real; the timings are set from the first run's (:func:`timings_as`): the same
    for the comment, twice for the doubled kernel calls."""
    import re

    copy = source_copy(tmp_path)
    command, path = source_tree_cli(copy)
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=path)

    def cli(*args):
        return subprocess.run([*command, *args], capture_output=True, text=True, env=env, cwd=copy, timeout=600)

    def simulate(steps="0.0005,0.001"):
        proc = cli("simulate", "--problem", "kick_compliant", "--method", "rk4", "--step", steps,
                   "--out", str(out))
        assert proc.returncode == 0, proc.stderr
        with ResultsStore(out / "results.sqlite", readonly=True) as store:
            return store.latest_run()

    def edit(what):
        name, old, new = EDITS[what]
        path = copy / name
        text = path.read_text()
        assert old is None or old in text, (name, old)
        path.write_text(text + new if old is None else text.replace(old, new, 1))

    def compare(base, cand):
        return cli("compare", "--out", str(out), "--baseline", base, "--candidate", cand)

    first = simulate()
    edit("comment")
    edit("problem_comment")
    commented = simulate()
    timings_as(out / "results.sqlite", commented, like=first)
    proc = compare(first, commented)
    assert proc.returncode == 0 and "no regression" in proc.stdout, proc.stdout
    assert re.search(r"judged (\d+) of \1 cases", proc.stdout), proc.stdout
    edit("slowdown")
    slow = simulate()
    timings_as(out / "results.sqlite", slow, like=commented, factor=2.0)
    proc = compare(commented, slow)
    assert proc.returncode == 1, proc.stdout
    lines = [line for line in proc.stdout.splitlines() if line.startswith("regression")]
    assert lines and all("cpu_s_per_step" in line for line in lines), proc.stdout
    assert all("bench/methods/driver.c changed" in line for line in lines), lines
    edit("accuracy")
    inaccurate = simulate()
    timings_as(out / "results.sqlite", inaccurate, like=slow)
    with ResultsStore(out / "results.sqlite", readonly=True) as store:
        cmp = compare_runs(store, slow, inaccurate)
    reg = cmp.regressions
    assert "rms_error_deg" in set(reg["metric"]), cmp.table
    assert reg[reg["metric"] == "rms_error_deg"]["note"].str.contains("bench/methods/explicit.py changed").all()
    regridded = simulate("0.0005,0.002")
    proc = compare(inaccurate, regridded)
    assert "redefined (listed, not judged)" in proc.stdout and "kick_compliant" in proc.stdout, proc.stdout


def test_a_loaded_machine_compares_clean_and_a_slowdown_there_is_not_judged(tmp_path):
    """Recorded (issue 29): an unchanged rerun beside two memory-bound processes on a 2-core
    machine compares clean; RK4 at twice the cost in the same loaded conditions against the
    quiet run is disturbed, not judged (issue 43: beside such processes unchanged loops ran
    up to 1.9x slower, so a 2x there cannot be told from the load), and the same slowdown
    between two runs loaded alike is a regression (as on a quiet machine, ``slowdown``)."""
    quiet, loaded, slow = replay(tmp_path / "results.sqlite", RECORDED["loaded"])
    with ResultsStore(tmp_path / "results.sqlite", readonly=True) as store:
        same = compare_runs(store, quiet, loaded, history=False)
        worse = compare_runs(store, quiet, slow, history=False)
        alike = compare_runs(store, loaded, slow, history=False)
    assert not same.has_regression, same.table[same.table["verdict"] == "regression"]
    timed = worse.table[worse.table["metric"] == "cpu_s_per_step"]
    assert not worse.has_regression and (timed["verdict"] == "disturbed").all(), timed
    reg = alike.regressions
    assert set(reg["metric"]) == {"cpu_s_per_step"} and len(reg) == 2, \
        alike.table[alike.table["metric"] == "cpu_s_per_step"][["case_id", "ratio", "p_value", "note"]].to_string()


def test_timings_taken_on_a_shared_core_are_disturbed_not_judged(tmp_path):
    """Issue 43: beside two memory-bound processes short compiled loops ran 1.6-1.9x slower
    while no calibration moved; what did move is the share of a CPU the case had (recorded
    here: about 1 quiet, 0.5 beside two spinning or memory-bound processes). A timing that
    moved while the two runs' shares differ is disturbed, not judged; two runs loaded alike
    compare like for like (a bisect measures two commits side by side)."""
    quiet, spin, mem = replay(tmp_path / "results.sqlite", RECORDED["hogs"])
    with ResultsStore(tmp_path / "results.sqlite") as store:
        for loaded in (spin, mem):
            shares = store.results(loaded)
            shares = shares[shares["metric"] == "timing_cpu_share"]["value"]
            assert len(shares) == 4 and shares.max() < 0.7, shares  # the hogs took half the core
            cmp = compare_runs(store, quiet, loaded, history=False)
            assert not cmp.has_regression, cmp.regressions
        # the same shares with a 1.8x slowdown of one case (as measured beside memory hogs)
        con = sqlite3.connect(tmp_path / "results.sqlite")
        case = "kick/kick_ramp/implicit/linearized_midpoint/h=0.01"
        (samples,) = con.execute("SELECT samples FROM results WHERE run_id = ? AND case_id = ? AND "
                                 "metric = 'cpu_s_per_step'", (mem, case)).fetchone()
        slow = [1.8 * v for v in json.loads(samples)]
        con.execute("UPDATE results SET samples = ?, value = ? WHERE run_id = ? AND case_id = ? AND "
                    "metric = 'cpu_s_per_step'", (json.dumps(slow), sorted(slow)[len(slow) // 2], mem, case))
        con.commit()
        con.close()
        cmp = compare_runs(store, quiet, mem, history=False)
        row = cmp.table[(cmp.table["case_id"] == case) & (cmp.table["metric"] == "cpu_s_per_step")].iloc[0]
        assert row["verdict"] == "disturbed" and "of a CPU" in row["note"], row.to_dict()
        alike = compare_runs(store, spin, mem, history=False)  # both loaded: judged
        row = alike.table[(alike.table["case_id"] == case) & (alike.table["metric"] == "cpu_s_per_step")].iloc[0]
        assert row["verdict"] == "regression", row.to_dict()
