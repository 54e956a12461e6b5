"""Bad input is refused before any work in one line naming the option or file, what was
expected and the fix (exit 2, nothing written); inputs that are fine but unusual (a CSV
with a byte-order mark, a model file named with spaces) work."""

import os
import socket
import threading
import time

import pytest

from mskbench.bench.cli import main
from mskbench.bench.harness.executor import check_scheduler
from mskbench.bench.results.store import ResultsStore
from mskbench.formulations.mjcf_import.registry import registry_path
from conftest import returns_within
from test_mjcf_import import _arm
from test_validate_mjcf import TWO_JOINTS

KICK = ["run", "--problem", "kick", "--method", "rk4", "--workers", "0"]


def _one_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


@pytest.mark.parametrize("extra,said", [
    (["--timeout", "3e6"], "a week"),
    (["--timeout", "1e400"], "--timeout"),
    (["--timeout", ""], "--timeout: an empty value"),
    (["--timeout", "  "], "--timeout: an empty value"),
    (["--quiet", "--verbose"], "--quiet and --verbose"),
    (["--compare-to", ""], "--compare-to: an empty value"),
    (["--backend", ""], "--backend: an empty value"),
])
def test_run_options_refused_in_one_line_before_anything_is_written(extra, said, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(KICK + extra + ["--out", str(out)]) == 2
    assert said in _one_line(capsys)
    assert not out.exists()


@pytest.mark.parametrize("name,said", [("", "--name: an empty value"), ("ñandú", "ASCII letters"),
                                       ("x" * 300, "characters long"), ("my model", "ASCII letters"),
                                       ("a__b", "single underscores")])
def test_import_names_that_would_break_later_are_refused(name, said, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("MSKBENCH_CACHE", str(tmp_path / "cache"))
    model = tmp_path / "arm.xml"
    model.write_text(_arm())
    assert main(["import", str(model), "--name", name]) == 2
    line = _one_line(capsys)
    assert said in line and "--name" in line
    assert not registry_path().exists()


def test_awkward_file_names_become_working_problem_names(tmp_path, monkeypatch, capsys):
    """The audit's `my model (v2).xml` and a 300-character name passed the check and then
    broke CasADi ("Function name is not valid") or the file system ("File name too long")."""
    monkeypatch.setenv("MSKBENCH_CACHE", str(tmp_path / "cache"))
    for stem, expected in (("my model (v2)", "my_model_v2"), ("ñandú arm", "nandu_arm"),
                           ("9" + "long" * 60, None)):
        model = tmp_path / f"{stem}.xml"
        model.write_text(_arm())
        assert main(["import", str(model)]) == 0, capsys.readouterr().err
        name = capsys.readouterr().out.split("registered as '")[1].split("'")[0]
        assert name == expected if expected else (len(name) <= 64 and name[0].isalpha())
    assert main(["simulate", "--problem", name, "--method", "rosenbrock1", "--step", "0.01",
                 "--scenario", "ramp_short", "--out", str(tmp_path / "out")]) == 0
    assert ": ok," in capsys.readouterr().out


NAN_MODELS = {
    "body_pos": _arm().replace("<body name='b' pos='0 0 -0.3'>", "<body name='b' pos='nan 0 0'>"),
    "site_pos": _arm().replace("<site name='i' pos='0.02 0 -0.1'/>", "<site name='i' pos='0.02 inf -0.1'/>"),
    "mass": _arm().replace("mass='1'", "mass='nan'", 1),
}


@pytest.mark.parametrize("kind", sorted(NAN_MODELS))
@pytest.mark.parametrize("command", ["import", "validate"])
def test_non_finite_numbers_in_an_mjcf_are_named(kind, command, tmp_path, monkeypatch, capsys):
    """The audit's pos="nan 0 0": a StopIteration traceback, or MuJoCo's length-range search
    on a NaN body never ending."""
    monkeypatch.setenv("MSKBENCH_CACHE", str(tmp_path / "cache"))
    model = tmp_path / "nan.xml"
    model.write_text(NAN_MODELS[kind])
    args = ["import", str(model)] if command == "import" else ["validate", "--mjcf", str(model),
                                                                "--out", str(tmp_path / "v")]
    assert returns_within(lambda: main(args), 60) == 2
    line = _one_line(capsys)
    assert str(model) in line and "not finite" in line and "give finite values" in line
    assert not (tmp_path / "v").exists()


COMPILE_ERRORS = {
    "massless": (TWO_JOINTS.format(keys="").replace("mass='1'", "mass='0'"), "mass and inertia"),
    "unknown_joint": (TWO_JOINTS.format(keys="").replace("joint='a'", "joint='nope'"), "nope"),
    "not_closed": (TWO_JOINTS.format(keys="").replace("</mujoco>", ""), "XML parse error"),
}


@pytest.mark.parametrize("kind", sorted(COMPILE_ERRORS))
@pytest.mark.parametrize("command", ["import", "validate"])
def test_mujocos_errors_are_one_line_naming_the_file(kind, command, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("MSKBENCH_CACHE", str(tmp_path / "cache"))
    text, said = COMPILE_ERRORS[kind]
    assert text != TWO_JOINTS.format(keys="")
    model = tmp_path / "bad.xml"
    model.write_text(text)
    args = ["import", str(model)] if command == "import" else ["validate", "--mjcf", str(model),
                                                                "--out", str(tmp_path / "v")]
    assert main(args) == 2
    line = _one_line(capsys) if command == "validate" else capsys.readouterr().err.strip()
    assert "\n" not in line and str(model) in line and said in line, line


@pytest.mark.parametrize("command", ["import", "validate", "scenario"])
def test_a_fifo_as_a_model_or_scenario_file_is_refused_at_once(command, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("MSKBENCH_CACHE", str(tmp_path / "cache"))
    fifo = tmp_path / "model.xml"
    os.mkfifo(fifo)
    model = tmp_path / "two.xml"
    model.write_text(TWO_JOINTS.format(keys=""))
    args = {"import": ["import", str(fifo)], "validate": ["validate", "--mjcf", str(fifo)],
            "scenario": ["validate", "--mjcf", str(model), "--scenario", str(fifo)]}[command]
    assert returns_within(lambda: main(args + ([] if command == "import" else ["--out", str(tmp_path / "v")])),
                           30) == 2
    assert str(fifo) in capsys.readouterr().err


SCENARIOS = {
    "duplicate_columns": ("time,ma,ma,mb\n0,0,0,0\n1,1,1,1\n", "more than once"),
    "a_billion_seconds": ("time,ma,mb\n0,0,0\n1e9,0,0\n", "at most 60 s"),
    "infinite_time": ("time,ma,mb\n0,0,0\ninf,0,0\n", "finite"),
    "binary": (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\xff\xfe", "not a text file"),
    "empty": ("", "expected a header"),
}


@pytest.mark.parametrize("kind", sorted(SCENARIOS))
def test_bad_scenario_files_are_named(kind, tmp_path, capsys):
    model = tmp_path / "two.xml"
    model.write_text(TWO_JOINTS.format(keys=""))
    text, said = SCENARIOS[kind]
    sc = tmp_path / "motion.csv"
    sc.write_bytes(text if isinstance(text, bytes) else text.encode())
    assert main(["validate", "--mjcf", str(model), "--scenario", str(sc), "--out", str(tmp_path / "v")]) == 2
    line = _one_line(capsys)
    assert "--scenario" in line and str(sc) in line and said in line, line
    assert not (tmp_path / "v").exists()


def test_a_csv_with_a_byte_order_mark_is_read(tmp_path):
    from mskbench.bench.validate.mjcf import load_scenario_file, load_user_mjcf

    model = tmp_path / "two.xml"
    model.write_text(TWO_JOINTS.format(keys=""))
    sc = tmp_path / "excel.csv"
    sc.write_bytes("\ufefftime,ma,mb\r\n0,0,0\r\n0.2,1,0.5\r\n".encode("utf-8"))
    s = load_scenario_file(str(sc), load_user_mjcf(str(model)))
    assert s.duration == pytest.approx(0.2) and list(s.excitation(0.1)) == pytest.approx([0.5, 0.25])


@pytest.mark.parametrize("options", [["--ik", "x.mot"], ["--coordinates", "knee"], ["--window", "0", "1"],
                                     ["--intervals", "10", "--checks", "curves"]])
def test_validate_mjcf_refuses_the_osim_only_options(options, tmp_path, capsys):
    model = tmp_path / "two.xml"
    model.write_text(TWO_JOINTS.format(keys=""))
    assert main(["validate", "--mjcf", str(model), *options, "--out", str(tmp_path / "v")]) == 2
    line = _one_line(capsys)
    assert options[0] in line and "--osim" in line
    assert not (tmp_path / "v").exists()


def test_compare_to_latest_on_a_new_store_says_so_and_keeps_the_runs_exit(tmp_path, capsys):
    """The audit's first run ran everything, then exited 2."""
    out = tmp_path / "out"
    assert main(KICK + ["--compare-to", "latest", "--out", str(out)]) == 0
    assert "nothing compared" in capsys.readouterr().out
    with ResultsStore(out / "results.sqlite", readonly=True) as st:
        assert len(st.runs()) == 1 and st.runs()["finished_at"].notna().all()


def test_studies_keep_the_time_limit_in_this_process(tmp_path, capsys):
    """The audit's studies ran 61.5 s under --timeout 3 with --workers 0."""
    out = tmp_path / "out"
    assert main(["run", "--problem", "kick_redundancy", "--workers", "0", "--timeout", "1", "--out", str(out)]) == 0
    with ResultsStore(out / "results.sqlite", readonly=True) as st:
        rows = st.results(st.latest_run())
    redundancy = rows[rows["kind"] == "study:redundancy"]  # about a minute unlimited
    assert len(redundancy) and set(redundancy["status"]) == {"timeout"}
    assert redundancy["message"].str.contains("time limit").all()
    assert set(rows["status"]) <= {"ok", "timeout"}


def test_a_silent_listener_is_not_a_scheduler():
    """A listener that accepts and never speaks Dask's protocol held the run > 90 s."""
    pytest.importorskip("distributed")
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()
    held = []
    threading.Thread(target=lambda: held.append(server.accept()), daemon=True).start()
    start = time.monotonic()
    try:
        with pytest.raises(ValueError, match="no Dask scheduler answered"):
            check_scheduler(f"tcp://127.0.0.1:{server.getsockname()[1]}", timeout=1.0)
        assert time.monotonic() - start < 30  # a bound on the hang, not a speed measurement
    finally:
        server.close()


@pytest.mark.parametrize("value", ["garbage", "COMPILED ", "vm,compiled"])
def test_a_bad_backend_variable_is_one_line(value, monkeypatch, capsys):
    monkeypatch.setenv("MSKBENCH_BACKEND", value)
    assert main(["list"]) == 2
    line = _one_line(capsys)
    assert "MSKBENCH_BACKEND" in line and repr(value) in line
