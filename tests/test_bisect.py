"""``mskbench bisect`` (issue 29): the first commit that made a case worse, found in a
temporary repository holding a copy of this checkout, and bad revisions refused."""

from __future__ import annotations

import shutil
import subprocess
import sys

import pytest
from conftest import source_copy

CASE = "kick_compliant/kick_ramp/explicit/rk4/h=0.001"
#: RK4's weights, and the edit that makes it less accurate (an error judged on any machine:
#: a slowdown would make the test depend on the machine's speed).
WEIGHTS = "    B = (1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0)\n"
WORSE = "    B = (1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0 + 1e-4)\n"


def _git(repo, *args):
    subprocess.run(["git", "-C", str(repo), *args], check=True, capture_output=True, text=True)


def _commit(repo, message):
    _git(repo, "add", "-A")
    _git(repo, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q", "-m", message)
    return subprocess.run(["git", "-C", str(repo), "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()


@pytest.fixture(scope="module")
def repo(tmp_path_factory):
    """A, a comment (B), RK4's weights edited (C), notes (D)."""
    if shutil.which("git") is None:
        pytest.skip("needs git")
    repo = source_copy(tmp_path_factory.mktemp("repo"))
    _git(repo, "init", "-q")
    commits = {"A": _commit(repo, "A: as it should be")}
    engine = repo / "bench" / "harness" / "engine.py"
    engine.write_text(engine.read_text() + "\n# B: a comment\n")
    commits["B"] = _commit(repo, "B: a comment")
    explicit = repo / "bench" / "methods" / "explicit.py"
    text = explicit.read_text()
    assert WEIGHTS in text
    explicit.write_text(text.replace(WEIGHTS, WORSE, 1))
    commits["C"] = _commit(repo, "C: RK4's last weight off by 1e-4")
    (repo / "NOTES").write_text("D\n")
    commits["D"] = _commit(repo, "D: notes")
    return repo, commits


def _bisect(*args, tmp_path=None):
    return subprocess.run([sys.executable, "-m", "mskbench.bench.cli", "bisect", *args], capture_output=True, text=True,
                          timeout=1800, cwd=tmp_path)


@pytest.mark.nightly  # about 25 s (four commits built and run)
def test_bisect_finds_the_commit_that_made_a_case_worse(repo, tmp_path):
    root, c = repo
    proc = _bisect("--repo", str(root), "--case", CASE, "--good", c["A"], "--bad", c["D"], "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    last = proc.stdout.strip().splitlines()[-1]
    assert last.startswith(f"first bad commit: {c['C'][:12]} C: RK4's last weight off by 1e-4"), proc.stdout
    assert "rms_error_deg" in last and "bench/methods/explicit.py changed" in last, last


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


def test_a_timing_verdict_is_the_majority_of_trials_and_an_accuracy_one_needs_one(monkeypatch):
    """Issue 43: a verdict resting on timings is the majority of two trials, three when two
    disagree (each a fresh measurement of the good commit beside the commit's); a
    regression of accuracy or a status is deterministic: one trial."""
    from mskbench.bench.commands.bisect import _Judge

    def judge_with(outcomes, timed=True):
        j = _Judge(None, None, "good", {}, None, "case")
        j.timed = timed
        seq = iter(outcomes)
        monkeypatch.setattr(j, "trial", lambda commit: next(seq))
        return j("c")

    slow, same, wrong = (True, "cpu_s_per_step 1.8x", True), (False, "x1.05", False), (True, "rms_error_deg", False)
    assert judge_with([slow, slow]) == (True, "cpu_s_per_step 1.8x", 2)
    assert judge_with([slow, same, same]) == (False, "x1.05", 3)
    assert judge_with([same, slow, slow]) == (True, "cpu_s_per_step 1.8x", 3)
    assert judge_with([same, same]) == (False, "x1.05", 2)
    assert judge_with([wrong]) == (True, "rms_error_deg", 1)
    assert judge_with([same], timed=False) == (False, "x1.05", 1)
