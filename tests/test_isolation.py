"""The tests keep to folders of their own: a test session with ``HOME`` pointed at an empty
folder (and none of the cache or data variables set) passes and leaves it empty. The
tests run here touch everything that writes a cache or a record: compiled kernels and the
linear-solver choice, references, an import (path fits, the import registry), a report
with figures (matplotlib's font cache), the command line, and OpenSim in a subprocess."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from conftest import own_session_env

ROOT = Path(__file__).resolve().parents[1]
TOUCHING = ["tests/test_cli.py::test_simulate_records_one_case", "tests/test_cli.py::test_list_names_every_registry",
            "tests/test_mjcf_import.py::test_import_cli_registers_lists_and_refuses",
            "tests/test_backends.py::test_auto_linear_solver_is_measured_once_and_kept",
            "tests/test_report.py::test_user_strings_are_escaped_and_failures_listed",
            "tests/test_opensim_dgf2016.py::test_opensim_constants_differ_from_published"]
#: Where a session would write if it honoured none of its own folders.
VARIABLES = ("MSKBENCH_CACHE", "MSKBENCH_TEST_CACHE", "XDG_CACHE_HOME", "XDG_CONFIG_HOME", "XDG_DATA_HOME",
             "MPLCONFIGDIR", "DASK_CONFIG")


def test_a_session_with_an_empty_home_leaves_it_empty(tmp_path):
    home = tmp_path / "home"
    home.mkdir()
    env = {k: v for k, v in own_session_env().items() if k not in VARIABLES}
    env["HOME"] = str(home)
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-n", "0", "-p", "no:cacheprovider", *TOUCHING],
                          capture_output=True, text=True, cwd=ROOT, env=env, timeout=900)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-2000:]
    assert " passed" in proc.stdout and "failed" not in proc.stdout, proc.stdout[-2000:]
    left = sorted(str(p.relative_to(home)) for p in home.rglob("*"))
    assert not left, f"the tests wrote into HOME: {left[:20]}"
