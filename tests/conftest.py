"""Shared test helpers: the test session's own caches (nothing is read from or written to
the user's ``~/.cache`` or data directory), random consistent states of a problem, and the
one way to the external data (:func:`needs_data`, :func:`data_marks`: tests that need
``../shared/data`` are marked ``data`` and skip with the reason without it)."""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import threading
from pathlib import Path

import numpy as np
import pytest

#: Set it to a folder to keep the test sessions' caches there (compiled kernels, path fits,
#: written models), so that a second session compiles nothing; unset, each session has its
#: own, removed at its end.
SHARED_CACHE = "MSKBENCH_TEST_CACHE"
#: What the session points at its own folders, before anything is collected or imported:
#: mskbench's cache, the caches and configuration of the libraries under it (matplotlib's font
#: cache, Dask's configuration), and the data directory (the import registry; each test gets
#: its own, :func:`own_data_directory`).
ISOLATED = ("MSKBENCH_CACHE", "XDG_CACHE_HOME", "XDG_CONFIG_HOME", "XDG_DATA_HOME", "MPLCONFIGDIR", "DASK_CONFIG")
_SESSION: dict = {}


def pytest_configure(config):
    if hasattr(config, "workerinput"):
        return  # a worker of a parallel session (pytest-xdist): the folders its controller made
    root = Path(tempfile.mkdtemp(prefix="mskbench-tests-"))
    _SESSION.update(root=root, saved={k: os.environ.get(k) for k in ISOLATED})
    for name in ISOLATED:
        os.environ[name] = str(root / name.lower())
    if os.environ.get(SHARED_CACHE):
        os.environ["MSKBENCH_CACHE"] = os.path.abspath(os.environ[SHARED_CACHE])


def pytest_unconfigure(config):
    for name, value in _SESSION.get("saved", {}).items():
        if value is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = value
    if "root" in _SESSION:
        shutil.rmtree(_SESSION["root"], ignore_errors=True)


@pytest.fixture(autouse=True)
def own_data_directory(tmp_path_factory, monkeypatch):
    """Every test its own data directory: an import one test registers is not seen by another."""
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path_factory.mktemp("data")))


from mskbench.formulations.muscles.degroote2016 import DeGrooteMuscle  # noqa: E402
from mskbench.formulations.muscles.spagele import SpageleMuscle  # noqa: E402

#: ../shared next to the repository (tests may read it; the product never does), or
#: ``$MSKBENCH_SHARED``. ``tests/test_data_skips.py`` points it at an empty folder once more
#: and runs the tests marked ``data`` with ``--data-must-skip``: every one of them must skip.
SHARED = Path(os.environ.get("MSKBENCH_SHARED", Path(__file__).resolve().parents[2] / "shared"))
DATA = SHARED / "data"


def data_marks(*parts) -> list:
    """The marks of a test that needs ``DATA/<parts>``: ``data``, and a skip with the reason
    where it is absent (``pytestmark = data_marks(...)``, ``pytest.param(..., marks=...)``)."""
    path = DATA.joinpath(*parts)
    return [pytest.mark.data, pytest.mark.skipif(not path.exists(), reason=(
        f"needs {path} (../shared/data beside the checkout, or MSKBENCH_SHARED)"))]


def needs_data(*parts):
    """Decorator form of :func:`data_marks`."""
    def mark(test):
        for m in data_marks(*parts):
            test = m(test)
        return test
    return mark


def pytest_addoption(parser):
    parser.addoption("--data-must-skip", action="store_true",
                     help="fail every test that runs: with MSKBENCH_SHARED pointing at an empty folder, "
                          "the tests marked 'data' must all skip")


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_call(item):
    if item.config.getoption("--data-must-skip"):
        pytest.fail(f"{item.nodeid} ran without its data: a test that needs ../shared/data must be marked "
                    f"with conftest.needs_data or data_marks and skip without it")


#: The checkout this test session runs.
ROOT = Path(__file__).resolve().parents[1]


def source_copy(parent: Path) -> Path:
    """A copy of this checkout's code as ``parent/mskbench`` (a folder of that name: the code
    imports itself as ``mskbench.*``); run its CLI with
    :func:`mskbench.bench.commands.bisect.source_tree_cli`."""
    copy = parent / "mskbench"
    for part in ("bench", "formulations", "reference", "reports"):
        shutil.copytree(ROOT / part, copy / part, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", copy / "pyproject.toml")
    return copy


def own_session_env(env=None) -> dict:
    """``env`` (default: this process's) for a test session of its own run by a test: without
    the variables pytest-xdist gives its workers, which would make the inner session's plugins
    think they run in a worker (pytest-benchmark then disables itself)."""
    return {k: v for k, v in (os.environ if env is None else env).items() if not k.startswith("PYTEST_XDIST")}


def returns_within(fn, timeout: float):
    """``fn()`` in a daemon thread: its value, or a test failure if it has not returned
    within ``timeout`` s (a bound on a hang, e.g. opening a FIFO; not a speed measurement)."""
    got = {}
    t = threading.Thread(target=lambda: got.setdefault("value", fn()), daemon=True)
    t.start()
    t.join(timeout)
    assert not t.is_alive(), f"did not return within {timeout} s"
    return got["value"]


class Tmpfs:
    """A small filesystem of its own (tmpfs), to be filled up or made read-only."""

    def __init__(self, path: Path, size: str):
        self.path = path
        path.mkdir()
        got = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
                             capture_output=True, text=True)
        if got.returncode != 0:
            pytest.skip(f"cannot mount a tmpfs here (needs root): {got.stderr.strip()}")

    def read_only(self) -> None:
        subprocess.run(["mount", "-o", "remount,ro", str(self.path)], check=True)

    def fill(self) -> None:
        """Leave no free byte."""
        fd = os.open(self.path / "filler", os.O_WRONLY | os.O_CREAT)
        try:
            for size in (1 << 16, 1):
                try:
                    while True:
                        os.write(fd, b"\0" * size)
                except OSError:
                    pass
        finally:
            os.close(fd)

    def unmount(self) -> None:
        subprocess.run(["umount", "-l", str(self.path)], capture_output=True)


@pytest.fixture
def tmpfs(tmp_path):
    """A 4 MiB tmpfs at ``tmp_path/fs`` (skips where mounting is not allowed)."""
    fs = Tmpfs(tmp_path / "fs", "4m")
    yield fs
    fs.unmount()


def random_state(problem, rng, *, velocity_scale=2.0, stretch=0.004):
    """A random state inside the problem's coordinate bounds.

    Compliant fibers start from their equilibrium at a random activation in [0.1, 1]
    and are moved by up to ``stretch`` (normalised), so fiber velocities are non-zero.
    """
    q = np.array([rng.uniform(lo + 0.05 * (hi - lo), hi - 0.05 * (hi - lo))
                  for lo, hi in problem.coordinate_bounds])
    qd = rng.uniform(-velocity_scale, velocity_scale, problem.n_dof)
    x = problem.initial_state(q, qd, activation=0.5)
    for a, sl in zip(problem.actuators, problem.muscle_state_slices()):
        m = a.muscle
        act = rng.uniform(0.1, 1.0)
        if isinstance(m, SpageleMuscle):
            x[sl] = [act]
        elif isinstance(m, DeGrooteMuscle) and not m.rigid_tendon:
            L = float(problem._length_function(q)[problem.actuators.index(a)])
            eq = m.equilibrium_states(act, L)
            x[sl] = [act, eq[1] + rng.uniform(-stretch, stretch)]
        else:
            x[sl] = [act]
    return x


@pytest.fixture
def rng():
    return np.random.default_rng(20261212)


def study_report(batches, kind: str, path) -> str:
    """The report of a store at ``path`` holding one run of a study's ``batches`` (its
    ``run`` output), each row of store kind ``kind``."""
    from mskbench.bench.results.store import ResultsStore
    from mskbench.reports import render_report

    with ResultsStore(path) as s:
        run = s.begin_run("adhoc", git_commit=None, machine={}, versions={})
        for b, _ in batches:
            for r in b:
                r.kind = kind
            s.add_case(run, b)
        return render_report(s, run)
