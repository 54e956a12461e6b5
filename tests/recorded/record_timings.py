"""Record the timing runs the comparison tests judge (``tests/recorded/timings.json``).

The tests of :mod:`bench.results.compare` judge *recorded* timings, so that no test depends
on the speed of the machine it runs on; this script records them, on a quiet machine:

    python tests/recorded/record_timings.py

- ``rerun``: ``mskbench simulate --problem kick_compliant --method backward_euler --step
  0.001,0.002,0.005`` twice (an unchanged rerun);
- ``slowdown``: RK4 on ``kick`` at 1 and 2 ms on the VM backend, twice as it is and once
  with every step done twice (the same results at twice the cost);
- ``loaded``: the same RK4 sweep with 6 timing samples a case on the quiet machine, beside two
  memory-bound processes (NumPy sweeping 160 MB arrays), and slowed twice beside them;
- ``hogs`` (issue 43): compiled cases of ``kick`` (RK4 at 1 and 10 ms, the linearized
  midpoint and Rosenbrock-1 at 10 ms: the last two short loops that memory-bound
  processes slowed 1.6-1.9x) on the quiet machine, beside two spinning processes, and
  beside two memory-bound ones.

Each run is stored with its rows exactly as the store holds them, so a test replays it into
a store of its own (``tests/test_compare.py``).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from mskbench.bench.harness.engine import run
from mskbench.bench.harness.options import RunOptions
from mskbench.bench.methods.explicit import RK4
from mskbench.bench.results.store import ResultsStore
from mskbench.bench.sweeps import Sweep

HERE = Path(__file__).resolve().parent
HOG = "import numpy as np\na = np.ones(20_000_000)\nwhile True: b = a * 1.0001"


def dump(store_path, run_ids) -> list:
    """Each run's record and rows, as JSON-able data."""
    out = []
    with ResultsStore(store_path, readonly=True) as store:
        for r in run_ids:
            info = store.run_info(r)
            rows = store.results(r).to_dict("records")
            for row in rows:
                for k, v in list(row.items()):
                    if isinstance(v, float) and v != v:
                        row[k] = None
            out.append({"suite": info["suite"], "machine": info["machine"], "versions": info["versions"],
                        "rows": rows})
    return out


def sweep_run(out, slow=False, repeats=1) -> str:
    original = RK4._step_impl

    def twice(self, *args):
        original(self, *args)
        return original(self, *args)

    RK4._step_impl = twice if slow else original
    try:
        return run([Sweep("kick", "explicit", "rk4", (1e-3, 2e-3), repeats=repeats)], str(out),
                   RunOptions(suite="slowdown", report=False, console="quiet", workers=0, backend="vm"))
    finally:
        RK4._step_impl = original


SPIN = "while True: pass"


def hogs_run(out, code=None) -> str:
    """The ``hogs`` sweeps on the compiled backend, beside two processes running ``code``."""
    hogs = [subprocess.Popen([sys.executable, "-c", code]) for _ in range(2)] if code else []
    try:
        return run([Sweep("kick", "explicit", "rk4", (1e-3, 1e-2)),
                    Sweep("kick", "implicit", "linearized_midpoint", (1e-2,)),
                    Sweep("kick", "implicit", "rosenbrock1", (1e-2,))], str(out),
                   RunOptions(suite="hogs", report=False, console="quiet", workers=0))
    finally:
        for h in hogs:
            h.kill()
            h.wait()


def main() -> None:
    recorded = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        out = tmp / "rerun"
        for _ in range(2):
            subprocess.run([sys.executable, "-m", "mskbench.bench.cli", "simulate", "--problem", "kick_compliant",
                            "--method", "backward_euler", "--step", "0.001,0.002,0.005", "--out", str(out)],
                           check=True, capture_output=True)
        with ResultsStore(out / "results.sqlite", readonly=True) as store:
            recorded["rerun"] = dump(out / "results.sqlite", list(store.runs()["run_id"]))
        out = tmp / "slowdown"
        out.mkdir()
        runs = [sweep_run(out), sweep_run(out), sweep_run(out, slow=True)]
        recorded["slowdown"] = dump(out / "results.sqlite", runs)
        out = tmp / "loaded"
        out.mkdir()
        quiet = sweep_run(out, repeats=6)
        hogs = [subprocess.Popen([sys.executable, "-c", HOG]) for _ in range(2)]
        try:
            loaded, slow = sweep_run(out, repeats=6), sweep_run(out, slow=True, repeats=6)
        finally:
            for h in hogs:
                h.kill()
                h.wait()
        recorded["loaded"] = dump(out / "results.sqlite", [quiet, loaded, slow])
        out = tmp / "hogs"
        out.mkdir()
        hogs_run(out)  # a warm-up: the kernels compiled
        runs = [hogs_run(out), hogs_run(out, SPIN), hogs_run(out, HOG)]
        recorded["hogs"] = dump(out / "results.sqlite", runs)
    (HERE / "timings.json").write_text(json.dumps(recorded, indent=0, sort_keys=True))
    print(f"recorded {sum(len(v) for v in recorded.values())} runs into {HERE / 'timings.json'}")


if __name__ == "__main__":
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    main()
