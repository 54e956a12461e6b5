"""A run stopped by SIGTERM or Ctrl-C: one line saying which run to ``--resume``, exit
130, and no process of it left behind (the audit found the reference pool and the
resource tracker orphaned for minutes); and the footprint of commands: git without its
index lock, nothing written by ``list``."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mskbench.bench.cli import main
from mskbench.bench.results import environment
from mskbench.bench.results.store import ResultsStore

ROOT = Path(__file__).resolve().parents[1]


def _group_alive(pgid: int) -> list[str]:
    """The processes still in process group ``pgid`` (their command lines)."""
    got = subprocess.run(["ps", "-o", "pid=,args=", "-g", str(pgid)], capture_output=True, text=True)
    return [line.strip() for line in got.stdout.splitlines() if line.strip()]


def _wait_for(predicate, timeout, step=0.2):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(step)
    return False


@pytest.mark.parametrize("sig,phase", [(signal.SIGTERM, "references"), (signal.SIGINT, "cases")])
def test_a_stopped_run_names_its_resume_and_leaves_no_process(sig, phase, tmp_path):
    out = tmp_path / "out"
    # cases: some 60 on the VM backend, about 20 s: many still to run when the first is stored
    problems = ["--problem", "stiff_arm", "--problem", "kick_compliant"] if phase == "references" else \
        ["--problem", "kick_compliant", "--backend", "vm"]
    # Ctrl-C's default disposition for the run: a test session started in the background by a
    # non-interactive shell (as CI may start it) ignores SIGINT, and its children inherit that.
    proc = subprocess.Popen([sys.executable, "-m", "mskbench.bench.cli", "run", *problems, "--workers", "2",
                             "--out", str(out)], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    pgid = proc.pid
    try:
        if phase == "references":  # the two reference processes and the resource tracker are up
            assert _wait_for(lambda: len(_group_alive(pgid)) >= 4, 120), _group_alive(pgid)
        else:  # a case has finished: the run is in its cases
            assert _wait_for(lambda: (out / "results.sqlite").exists() and _cases(out) > 0, 180)
        os.killpg(pgid, sig) if sig == signal.SIGINT else proc.send_signal(sig)  # Ctrl-C reaches the group
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(pgid, signal.SIGKILL)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr, stderr
    with ResultsStore(out / "results.sqlite", readonly=True) as st:
        run = st.latest_run()
    assert f"--resume {run}" in stderr and "interrupted" in stderr
    left = _wait_for(lambda: not _group_alive(pgid), 15)
    assert left, f"left behind: {_group_alive(pgid)}"


def _cases(out) -> int:
    try:
        with ResultsStore(out / "results.sqlite", readonly=True) as st:
            run = st.latest_run()
            return 0 if run is None else int((st.results(run)["kind"] == "case").sum())
    except Exception:  # noqa: BLE001 - the store may be half-made while the run starts
        return 0


def _git_spy(tmp_path, monkeypatch) -> Path:
    """A ``git`` first on PATH that logs its arguments and runs the real one."""
    real = subprocess.run(["which", "git"], capture_output=True, text=True).stdout.strip()
    if not real:
        pytest.skip("no git here")
    spy = tmp_path / "bin"
    spy.mkdir()
    log = tmp_path / "git.log"
    (spy / "git").write_text(f'#!/bin/sh\necho "$*" >> {log}\nexec {real} "$@"\n')
    (spy / "git").chmod(0o755)
    monkeypatch.setenv("PATH", f"{spy}{os.pathsep}{os.environ['PATH']}")
    return log


def test_git_is_asked_without_optional_locks(tmp_path, monkeypatch):
    log = _git_spy(tmp_path, monkeypatch)
    if not (environment.CHECKOUT / ".git").exists():
        pytest.skip("not a git checkout")
    environment.git_commit()
    calls = log.read_text().splitlines()
    assert calls and all(c.startswith("--no-optional-locks ") for c in calls), calls


def test_no_git_outside_a_checkout(tmp_path, monkeypatch):
    log = _git_spy(tmp_path, monkeypatch)
    assert environment.git_commit(tmp_path / "installed") is None
    assert not log.exists()


def test_list_writes_nothing(tmp_path, monkeypatch, capsys):
    cache = tmp_path / "cache"
    monkeypatch.setenv("MSKBENCH_CACHE", str(cache))
    monkeypatch.chdir(tmp_path)
    assert main(["list"]) == 0
    listed = capsys.readouterr().out
    assert "cvodes_bdf" in listed and "scipy_radau" in listed and "idas" in listed
    assert not cache.exists() and os.listdir(tmp_path) == []
