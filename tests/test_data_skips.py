"""Tests that need ``../shared/data`` skip without it, as on a user's clone: the tests
marked ``data`` are run once more with the data location pointed at an empty folder, and
every one of them must skip (``--data-must-skip`` fails any that runs)."""

import re
import subprocess
import sys
from pathlib import Path

from conftest import own_session_env

ROOT = Path(__file__).resolve().parents[1]


def test_data_tests_skip_without_their_data(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-n", "0", "-m", "data", "--data-must-skip",
                           "-p", "no:cacheprovider", str(ROOT / "tests")],
                          env={**own_session_env(), "MSKBENCH_SHARED": str(tmp_path)}, cwd=ROOT,
                          capture_output=True, text=True, timeout=600)
    last = proc.stdout.strip().splitlines()[-1]
    assert proc.returncode == 0, proc.stdout[-3000:]
    skipped = re.search(r"(\d+) skipped", last)
    assert skipped and int(skipped.group(1)) >= 30 and "passed" not in last and "failed" not in last, last
