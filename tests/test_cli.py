"""The mskbench command line: the quick suite end to end, list, report, and bad input
rejected before any work starts."""

import os
import re
import sqlite3
import subprocess
import sys
import time

import pytest

from mskbench.bench.cli import main


def mskbench(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "mskbench.bench.cli", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=900)


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("quick")
    start = time.perf_counter()
    proc = mskbench("run", "--suite", "quick", "--out", str(out))
    wall = time.perf_counter() - start
    assert proc.returncode == 0, proc.stderr
    print(f"quick suite wall time: {wall:.1f} s")
    return out, proc.stdout


def test_quick_suite_writes_store_and_report(quick_run):
    out, stdout = quick_run
    con = sqlite3.connect(out / "results.sqlite")
    runs = con.execute("SELECT suite, finished_at, machine, versions FROM runs").fetchall()
    assert len(runs) == 1 and runs[0][0] == "quick" and runs[0][1] is not None
    rows = con.execute("SELECT problem, form, method, metric, value, status FROM results").fetchall()
    summary_ids = {r[0] for r in con.execute(
        "SELECT case_id FROM results WHERE metric = 'max_stable_step_s'")}
    con.close()
    # Every sweep problem in both forms has fixed-step simulations against the reference,
    # and every (problem, form, method) a summary with its max stable step.
    for problem, form in (("kick", "explicit"), ("kick", "implicit"), ("kick_compliant", "explicit"),
                          ("kick_compliant", "implicit"), ("stiff_arm", "implicit")):
        errs = [r for r in rows if r[0] == problem and r[1] == form and r[3] == "rms_error_deg"
                and r[4] is not None]
        assert errs, (problem, form)
    # stiff_arm is too stiff for the quick sweep's explicit steps: recorded as unstable.
    explicit_arm = [r for r in rows if r[0] == "stiff_arm" and r[1] == "explicit" and r[3] == "stable"]
    assert explicit_arm and all(r[4] == 0.0 and r[5] == "unstable" for r in explicit_arm)
    from mskbench.bench.harness.suites import get_suite
    sweeps = [s for s in get_suite("quick") if hasattr(s, "steps")]
    assert len(summary_ids) == len(sweeps)  # one summary per sweep
    assert {r[1] for r in rows} >= {"explicit", "implicit", "mujoco"}
    assert any(r[3] == "ref_agreement_deg" and r[4] is not None for r in rows)
    statuses = {r[5] for r in rows}
    assert statuses <= {"ok", "unstable", "failed", "timeout", "not_converged", "skipped"}, statuses
    # The only skips a built-in quick run may record: an NLP solver the CasADi build lacks,
    # or a generic-mode solver on an NLP over its size limit.
    from mskbench.formulations.collocation.solvers import available_solvers
    con = sqlite3.connect(out / "results.sqlite")
    skipped = con.execute("SELECT method, message FROM results WHERE status = 'skipped'").fetchall()
    con.close()
    assert all(m not in available_solvers() or "generic_max_variables" in msg for m, msg in skipped), skipped
    html = (out / "report.html").read_text()
    assert "<img" in html and "data:image/png;base64," in html and "<table>" in html
    assert "work-precision" in html and "Max stable step" in html and "References" in html
    # The adaptive solvers: every one over the quick tolerances, on the report's diagram.
    con = sqlite3.connect(out / "results.sqlite")
    adaptive = con.execute("SELECT method, status FROM results WHERE kind = 'study:adaptive' "
                           "AND metric = 'rms_error_deg'").fetchall()
    con.close()
    from mskbench.bench.methods.adaptive import ADAPTIVE_METHODS
    assert {m for m, st in adaptive if st == "ok"} == set(ADAPTIVE_METHODS), adaptive
    assert "id='work-precision-adaptive'" in html and "cheapest in evaluations" in html
    assert "id='stiffness'" in html and "explicit Euler linear bound" in html
    assert "http://" not in html and "https://" not in html  # self-contained


def test_quick_suite_solves_kick_redundancy(quick_run):
    out, stdout = quick_run
    con = sqlite3.connect(out / "results.sqlite")
    rows = con.execute("SELECT case_id, metric, value, status FROM results WHERE problem = "
                       "'kick_redundancy'").fetchall()
    n_series = con.execute("SELECT COUNT(*) FROM series").fetchone()[0]
    con.close()
    conv = {c: v for c, m, v, s in rows if m == "converged"}
    # Formulations 3 and 4 converge from both starts, on both meshes, both bounds.
    for f in ("f3", "f4"):
        for amin in ("0.01", "0"):
            for start in ("hot", "arbitrary"):
                for n in (25, 50):
                    assert conv[f"kick_redundancy/{f}/amin={amin}/lgr3/N={n}/{start}"] == 1.0
    objectives = [v for c, m, v, s in rows if m == "objective" and "amin=0.01/lgr3/N=25/hot" in c
                  and conv.get(c) == 1.0]
    assert len(objectives) == 4 and max(objectives) - min(objectives) < 1e-3 * max(objectives)
    assert any(m == "mesh_accuracy" and v is not None for c, m, v, s in rows)
    assert n_series > 0
    html = (out / "report.html").read_text()
    assert "Muscle redundancy problem (paper 001)" in html and "optimal excitations" in html


def test_quick_suite_repeats_every_timed_solve(quick_run):
    """Every study's timed solve that succeeded in under REPEAT_BELOW_S carries three
    samples, so compare can tell a doubled solve from noise on the first comparison
    (issue 43: measured once, 24 of 30 doubled NLP solves went unflagged)."""
    import json

    from mskbench.bench.studies.base import REPEAT_BELOW_S

    out, _ = quick_run
    con = sqlite3.connect(out / "results.sqlite")
    rows = con.execute("SELECT case_id, metric, value, samples FROM results WHERE status = 'ok' AND kind LIKE "
                       "'study:%' AND value IS NOT NULL AND metric IN ('cpu_s', 'cpu_s_per_sim_s')").fetchall()
    beside = dict(con.execute("SELECT case_id, samples FROM results WHERE metric = 'calibration_s' AND kind LIKE "
                              "'study:%'").fetchall())
    con.close()
    # the kick's 20 NLPs, the redundancy study's 36, Table 5, the limit, the adaptive solvers' 81 ...
    assert len(rows) >= 120, len(rows)
    # solves under 2 s (the solver and adaptive studies' limit; the others' REPEAT_BELOW_S is
    # larger): for the adaptive ones at most 0.4 s a simulated s
    quick = {"cpu_s": min(2.0, REPEAT_BELOW_S), "cpu_s_per_sim_s": 0.4}
    once = [(c, v) for c, m, v, s in rows if v < quick[m] and len(json.loads(s or "[]")) < 3]
    assert not once, once
    # each timed solve beside a calibration sample, for the compare to divide it by
    apart = [c for c, m, v, s in rows if len(json.loads(beside.get(c) or "[]")) != len(json.loads(s or "[]"))]
    assert not apart, apart


def test_quick_suite_computes_its_references_side_by_side(quick_run):
    """A fresh --out has no references: those the sweeps need are computed a worker each,
    then read from the disk cache like any other (each recorded once)."""
    out, stdout = quick_run
    if (os.cpu_count() or 1) < 2:
        pytest.skip("one core: references are computed in order")
    assert re.search(r"references: \d+ computed 2 at a time", stdout), stdout[:2000]
    con = sqlite3.connect(out / "results.sqlite")
    refs = con.execute("SELECT case_id, value FROM results WHERE method = 'certified_reference' "
                       "AND metric = 'certified'").fetchall()
    con.close()
    assert len(refs) == len({c for c, _ in refs}) >= 5 and all(v is not None for _, v in refs)


def test_quick_suite_imports_and_scales_the_chain_family(quick_run):
    """The imported chains: an import case (sizes, surrogate errors), the scaling study's
    structure and kernel rows, the measured linear-solver choice, the native variant's
    integration error against its own converged solution, the steps at 1 and 0.1 deg, and
    the report's sections on them."""
    out, _ = quick_run
    con = sqlite3.connect(out / "results.sqlite")
    rows = con.execute("SELECT problem, form, method, metric, value, status, params FROM results "
                       "WHERE problem LIKE 'chain_%'").fetchall()
    con.close()
    by = {}
    for problem, form, method, metric, value, status, params in rows:
        by.setdefault((problem, method, metric), []).append((value, status, form, params))
    for chain, states in (("chain_n4_m2", 20), ("chain_n8_m4", 72)):
        assert by[chain, "mjcf_import", "n_states"][0][0] == states
        assert by[chain, "scaling", "n_states"][0][0] == states
        assert 0 < by[chain, "mjcf_import", "moment_arm_rms_mm_worst"][0][0] < 0.01
        for kind in ("factor_dense", "factor_sparse", "factor_schur", "solve_schur", "jacobians", "rhs"):
            assert by[chain, "scaling", f"kernel_s_{kind}"][0][0] > 0
        # the kernels' operations, rate and code beside the machine's peak, and MuJoCo's own
        # step split by its timers, in the same run
        for metric in ("flops_jacobians", "gflops_jacobians", "code_bytes_jacobians", "peak_scalar_gflops",
                       "mj_s_untimed", "mj_s_position", "mj_s_forward"):
            assert by[chain, "scaling", metric][0][0] > 0, metric
        assert by[chain, "scaling", "mj_s_forward"][0][0] <= by[chain, "scaling", "mj_s_step"][0][0]
        assert '"flags": "-O2' in by[chain, "scaling", "n_states"][0][3]
        timed = {k: by[chain, "compiled_kernels", f"linear_solver_{k}_s"][0] for k in ("dense", "sparse", "schur")}
        chosen = min(timed, key=lambda k: timed[k][0])
        assert f'"linear_solver": "{chosen}"' in timed["dense"][3]
        assert by[chain, "native_reference", "certified"][0][0] == 1.0
        assert any(v is not None and v >= 0 for v, *_ in by[chain, "mujoco_rk4", "rms_integration_error_deg"])
        # the model-form error (native solution against our reference: the chain's De Groote
        # muscles are not MuJoCo's) apart from the integration error, and stable judged on the latter
        assert all(v is not None and v > 0 for v, *_ in by[chain, "mujoco_rk4", "rms_model_form_error_deg"])
        judged = {p: v for v, _, f, p in by[chain, "mujoco_rk4", "max_integration_error_deg"]}
        for v, _, f, p in by[chain, "mujoco_rk4", "stable"]:
            if "native" in str(f) and v == 1:
                assert judged[p] <= 10.0
        assert any(v is not None and v > 0 for v, *_ in by[chain, "rosenbrock1", "cpu_per_sim_s_at_1deg"])
    html = (out / "report.html").read_text()
    assert "Scaling with model size" in html and "Imported models" in html and "Path surrogate errors" in html
    assert "Step cost beside MuJoCo's own step" in html and "GFLOP/s scalar without FMA" in html


def test_run_problem_without_its_data_is_refused(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "MSKBENCH_DATA"}
    proc = subprocess.run([sys.executable, "-m", "mskbench.bench.cli", "run", "--suite", "quick", "--problem", "myoelbow",
                           "--out", str(tmp_path / "o")], capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 2 and "--problem myoelbow" in proc.stderr and "--data" in proc.stderr
    assert not (tmp_path / "o" / "results.sqlite").exists()


def test_unavailable_models_in_a_suite_are_skipped_not_run(tmp_path, monkeypatch):
    """A suite holding MyoSuite's models, run without --data: their sweeps are stored as
    skipped, with the reason and the fix; the others run."""
    from mskbench.bench.harness.engine import available_sweeps
    from mskbench.bench.harness.suites import _imported_sweeps
    from mskbench.bench.results.store import ResultsStore

    monkeypatch.delenv("MSKBENCH_DATA", raising=False)
    sweeps = _imported_sweeps("myoelbow")[:2] + _imported_sweeps("chain_n4_m2")[:1]
    store = ResultsStore(tmp_path / "results.sqlite")
    run_id = store.begin_run("test", git_commit=None, machine={}, versions={})
    kept = available_sweeps(sweeps, store, run_id, {}, lambda msg: None)
    assert [s.problem for s in kept] == ["chain_n4_m2"]
    df = store.results(run_id)
    skipped = df[df["problem"] == "myoelbow"]
    assert len(skipped) == sum(len(s.cases()) + 1 for s in sweeps[:2])
    assert set(skipped["status"]) == {"skipped"} and skipped["message"].str.contains("pass --data").all()
    assert (df["case_id"] == "chain_n4_m2/import").any()
    store.close()


def test_report_command_rewrites_report(quick_run):
    out, _ = quick_run
    os.remove(out / "report.html")
    proc = mskbench("report", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    assert (out / "report.html").exists()


def test_list_names_every_registry():
    proc = mskbench("list")
    assert proc.returncode == 0
    for word in ("kick_compliant", "single_mtu", "stiff_arm", "explicit", "implicit",
                 "backward_euler", "rk4", "implicit_midpoint", "rosenbrock1", "ros2",
                 "degroote2016", "opensim_dgf2016", "spagele", "quick", "nightly"):
        assert word in proc.stdout


@pytest.mark.parametrize("args,needle", [
    (["run", "--suite", "nightlyy"], "--suite 'nightlyy' is not known; valid: quick"),
    (["run", "--problem", "kik"], "--problem 'kik' is not known; valid: kick, kick_compliant"),
    (["run", "--problem", "kick", "--scenario", "ramp_short"], "kick has kick_ramp"),
    (["run", "--problem", "kick_redundancy", "--scenario", "ramp"], "--scenario applies to step-size sweeps"),
    (["simulate", "--problem", "kick", "--method", "rk4", "--step", "0"], "--step must be"),
    (["simulate", "--problem", "kick", "--method", "rk4", "--step", "-0.001"], "--step must be"),
    (["simulate", "--problem", "kick", "--method", "rk4", "--step", "nan"], "--step must be"),
    (["simulate", "--problem", "kick", "--method", "rk4", "--step", "1e-3", "--excitation", "1.5"],
     "--excitation must lie in [0, 1]"),
    (["simulate", "--problem", "kick", "--method", "rk4", "--step", "1e-3", "--form", "implicit"],
     "methods for the implicit form: backward_euler"),
    (["simulate", "--problem", "kick", "--method", "rk5", "--step", "1e-3"], "valid: explicit_euler"),
    (["simulate", "--problem", "kick", "--method", "rk4", "--step", "2.0"], "longer than scenario"),
    (["simulate", "--problem", "kick", "--method", "rk4", "--step", ","], "at least one step"),
    (["simulate", "--problem", "kick", "--method", "rosenbrock1", "--step", "1e-3", "--form",
      "explicit"], "methods for the explicit form: explicit_euler, rk4"),
    # conflicting or absurd input (issue 18, class 6)
    (["simulate", "--problem", "kick", "--method", "rk4", "--step", "1e-3", "--variant", "native"],
     "--variant 'native' applies to the mujoco form only"),
    (["simulate", "--problem", "kick", "--method", "rosenbrock1", "--step", "1e-3", "--variant", "matched"],
     "applies to the mujoco form only"),
    (["simulate", "--problem", "kick", "--method", "rk4", "--step", "1e-12"], "a run may take"),
    (["simulate", "--problem", "kick", "--method", "rk4", "--step", "1e-3,1e-3"], "lists 0.001 more than once"),
    (["simulate", "--problem", "kick", "--method", "rk4", "--step", "1e-3,2e-3,0.001"], "more than once"),
    (["validate", "--osim", "m.osim", "--budget", "2"], "--budget (the error budget of --mjcf"),
    (["validate", "--mjcf", "nope.xml"], "nope.xml"),
    (["validate", "--mjcf", "/"], "is a directory"),
    # rejected after the selection is built, still before --out exists (class 7)
    (["run", "--problem", "kick", "--compare-to", "20260101T000000-abcdef"], "no results store there"),
    (["run", "--problem", "kick", "--resume", "20260101T000000-abcdef"], "no results store there"),
    (["run", "--problem", "kick", "--timeout", "-1"], "--timeout must be"),
    (["run", "--problem", "kick", "--workers", "two"], "--workers must be a whole number"),
])
def test_bad_input_rejected_before_work(args, needle, tmp_path, capsys):
    out = tmp_path / "never"
    code = main([*args, "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and needle in err
    assert not out.exists()  # nothing was started


def test_unwritable_out_rejected(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    code = main(["run", "--out", str(blocker / "sub")])
    assert code == 2 and "--out" in capsys.readouterr().err


def test_simulate_records_one_case(tmp_path):
    proc = mskbench("simulate", "--problem", "single_mtu", "--method", "backward_euler",
                    "--step", "0.002,0.005", "--excitation", "0.2", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    con = sqlite3.connect(tmp_path / "results.sqlite")
    (suite,), = con.execute("SELECT suite FROM runs").fetchall()
    metrics = {r[0] for r in con.execute("SELECT metric FROM results WHERE method='backward_euler'")}
    con.close()
    assert suite == "adhoc" and {"rms_error_deg", "cpu_s", "newton_iterations",
                                 "max_stable_step_s"} <= metrics


@pytest.mark.parametrize("fmt,ext", [("csv", "csv"), ("latex", "tex"), ("json", "json")])
def test_export_writes_tables_and_figures(quick_run, tmp_path, fmt, ext, monkeypatch):
    """Every format's tables; the figures (the same for every format, and what an export's time
    goes to) drawn and checked once, through the command line, with json."""
    out, _ = quick_run
    dest = tmp_path / fmt
    if fmt == "json":
        proc = mskbench("export", "--out", str(out), "--format", fmt, "--dest", str(dest))
        assert proc.returncode == 0, proc.stderr
    else:
        from matplotlib.figure import Figure

        monkeypatch.setattr(Figure, "savefig", lambda self, path, **kw: open(path, "wb").write(b"not drawn"))
        assert main(["export", "--out", str(out), "--format", fmt, "--dest", str(dest)]) == 0
    for table in ("step_size_stability", "max_stable_step", "collocation", "table5", "kick_nlp"):
        path = dest / f"{table}.{ext}"
        assert path.exists() and path.stat().st_size > 100, table
    if fmt == "latex":
        tex = (dest / "collocation.tex").read_text()
        assert "\\toprule" in tex and "\\bottomrule" in tex and "kick\\_redundancy" in tex
        assert "CPU (s)" in tex
    if fmt == "json":
        import json
        rows = json.loads((dest / "kick_nlp.json").read_text())
        assert rows and {"tf_s", "n_constraints"} <= set(rows[0])
    pdfs, svgs = sorted(dest.glob("figure*.pdf")), sorted(dest.glob("figure*.svg"))
    assert len(pdfs) >= 4 and len(pdfs) == len(svgs)
    if fmt == "json":
        assert all(p.read_bytes().startswith(b"%PDF") for p in pdfs)
        assert all(b"<svg" in s.read_bytes()[:2000] for s in svgs)
    versions = (dest / "versions.txt").read_text()
    assert "git commit" in versions and "version.casadi" in versions and "machine.cpu" in versions


def test_export_rejects_unknown_format(quick_run):
    out, _ = quick_run
    proc = mskbench("export", "--out", str(out), "--format", "xls")
    assert proc.returncode == 2 and "valid: csv, latex, json" in proc.stderr


def _on_a_terminal(args, cols=120):
    """Run mskbench on a pseudo-terminal ``cols`` wide; what it printed there."""
    import fcntl
    import pty
    import struct
    import termios

    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 40, cols, 0, 0))
    proc = subprocess.Popen([sys.executable, "-m", "mskbench.bench.cli", *args], stdout=slave, stderr=slave,
                            stdin=subprocess.DEVNULL)
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 65536)
        except OSError:  # the child closed the terminal
            break
        if not data:
            break
        chunks.append(data)
    proc.wait(timeout=600)
    os.close(master)
    return proc.returncode, b"".join(chunks).decode(errors="replace")


def test_console_is_quiet_on_a_terminal_and_off_one(tmp_path):
    """A progress line on a terminal, a line per sweep off one; MuJoCo's divergence warnings
    (its matched MuJoCo Euler steps of 1 and 10 ms diverge) go to the run's log, never to the console."""
    args = ["run", "--suite", "quick", "--problem", "kick_compliant", "--method", "mujoco_euler", "--method", "rk4"]
    code, text = _on_a_terminal(args + ["--out", str(tmp_path / "tty")])
    assert code == 0, text
    lines = text.replace("\r\n", "\n").split("\n")
    assert len(lines) < 15, lines
    assert "MuJoCo warning" not in text and "Nan, Inf" not in text
    assert "\r[" in text  # the progress line, rewritten in place
    (log,) = (tmp_path / "tty" / "logs").iterdir()
    assert "Nan, Inf or huge value" in log.read_text()  # captured, under the case's name
    off = mskbench(*args, "--out", str(tmp_path / "pipe"))
    assert off.returncode == 0, off.stderr
    assert "MuJoCo warning" not in off.stdout + off.stderr and "Nan, Inf" not in off.stdout + off.stderr
    sweep_lines = [ln for ln in off.stdout.splitlines() if "max stable step" in ln or "no swept step" in ln]
    assert len(sweep_lines) == 3, off.stdout  # rk4, and mujoco_euler in both variants
    assert not any("/h=" in ln for ln in off.stdout.splitlines())  # no line per case


def test_run_exits_nonzero_when_a_case_fails_by_an_error(tmp_path, monkeypatch):
    """An exception inside a case is an error (exit 1, named); unstable steps are results."""
    from mskbench.bench.sweeps import execute

    def broken(*a, **k):
        raise RuntimeError("injected bug")

    monkeypatch.setattr(execute, "simulate", broken)
    code = main(["run", "--suite", "quick", "--problem", "single_mtu", "--method", "rk4", "--workers", "0",
                 "--quiet", "--out", str(tmp_path)])
    assert code == 1
    con = sqlite3.connect(tmp_path / "results.sqlite")
    msgs = {m for (m,) in con.execute("SELECT message FROM results WHERE status='failed' AND kind='case'")}
    con.close()
    assert msgs and all("injected bug" in m for m in msgs)


def test_empty_selection_is_a_usage_error(tmp_path, capsys):
    code = main(["run", "--suite", "quick", "--problem", "kick_redundancy", "--method", "rk4",
                 "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and "holds nothing to run" in err and "kick_compliant" in err and "rosenbrock1" in err
    assert not (tmp_path / "o").exists()
