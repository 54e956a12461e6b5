"""``mskbench bisect`` (issue 29): the first commit that made a case worse, found in a
temporary repository holding a copy of this checkout, and bad revisions refused."""

from __future__ import annotations

import shutil
import subprocess
import sys

import pytest
from conftest import source_copy

CASE = "kick_compliant/kick_ramp/explicit/rk4/h=0.001"
RHS_CALL = "        msk_call(&P->kernels[KERNEL_RHS], in, 2, out, 2);\n"


def _git(repo, *args):
    subprocess.run(["git", "-C", str(repo), *args], check=True, capture_output=True, text=True)


def _commit(repo, message):
    _git(repo, "add", "-A")
    _git(repo, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q", "-m", message)
    return subprocess.run(["git", "-C", str(repo), "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()


@pytest.fixture(scope="module")
def repo(tmp_path_factory):
    """A, a comment (B), RK4's stage loop calling the rhs kernel twice (C), a comment (D)."""
    if shutil.which("git") is None:
        pytest.skip("needs git")
    repo = source_copy(tmp_path_factory.mktemp("repo"))
    _git(repo, "init", "-q")
    commits = {"A": _commit(repo, "A: as it should be")}
    engine = repo / "bench" / "harness" / "engine.py"
    engine.write_text(engine.read_text() + "\n# B: a comment\n")
    commits["B"] = _commit(repo, "B: a comment")
    driver = repo / "bench" / "methods" / "driver.c"
    text = driver.read_text()
    assert RHS_CALL in text
    driver.write_text(text.replace(RHS_CALL, RHS_CALL + RHS_CALL, 1))
    commits["C"] = _commit(repo, "C: the rhs kernel twice per stage")
    (repo / "NOTES").write_text("D\n")
    commits["D"] = _commit(repo, "D: notes")
    return repo, commits


def _bisect(*args, tmp_path=None):
    return subprocess.run([sys.executable, "-m", "mskbench.bench.cli", "bisect", *args], capture_output=True, text=True,
                          timeout=1800, cwd=tmp_path)


@pytest.mark.nightly  # about 25 s (four commits built and run): the nightly test job's
def test_bisect_finds_the_commit_that_made_a_case_slower(repo, tmp_path):
    root, c = repo
    proc = _bisect("--repo", str(root), "--case", CASE, "--good", c["A"], "--bad", c["D"], "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    last = proc.stdout.strip().splitlines()[-1]
    assert last.startswith(f"first bad commit: {c['C'][:12]} C: the rhs kernel twice per stage"), proc.stdout
    assert "cpu_s_per_step" in last and "bench/methods/driver.c changed" in last, last


@pytest.mark.parametrize("args, message", [
    (("--good", "{A}+dirty", "--bad", "{D}"), "uncommitted changes"),
    (("--good", "0123456789abcdef", "--bad", "{D}"), "is not a commit of"),
    (("--good", "{D}", "--bad", "{A}"), "must be an earlier commit"),
])
def test_bad_revisions_are_refused_before_any_run(repo, tmp_path, args, message):
    root, c = repo
    proc = _bisect("--repo", str(root), "--case", CASE, *[a.format(**c) for a in args], "--out", str(tmp_path))
    assert proc.returncode == 2 and message in proc.stderr, proc.stderr
    assert not (tmp_path / "store").exists()


def test_a_case_id_that_is_not_a_fixed_step_case_is_refused(tmp_path):
    proc = _bisect("--case", "kick/ramp/rk4", "--good", "HEAD~1", "--bad", "HEAD")
    assert proc.returncode == 2 and "PROBLEM/SCENARIO/FORM/METHOD/h=STEP" in proc.stderr, proc.stderr
