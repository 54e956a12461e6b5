"""How fast the machine is while a case is timed: a fixed calibration workload.

A nightly machine is shared: another job on a 2-core machine makes every timing of a run
slower together, and not by one factor: two processes spinning beside a run slowed short
compiled step loops 2.5x while an interpreted workload slowed 1.8x (issue 43). So each
timing sample of a fixed-step case is taken beside one sample of **fixed** workloads
(:func:`calibration_samples`):

- every case: an interpreted loop and small-array NumPy operations, about 3-6 ms;
- a compiled case also :file:`calibration.c`, a small implicit-ODE step loop (exp, tanh,
  divisions, a dense 16x16 LU per step) and a pointer chase through a 2 MB buffer (held
  in the caches unless another process evicts it: what memory-bound jobs beside a run do
  to step loops), about 3 ms.

Measured on this 2-core VM (docs/results/2026-12-24-verdicts-under-load.md), the
machine's own speed swings by up to 1.6x between minutes with nothing else running; the
interpreted workload followed the step loops through those swings to within about 10 %,
the compiled one less closely (it moved 1.2-1.3x where they moved 1.4-1.6x). So the
compare divides each timing sample by the interpreted sample beside it, and does not judge
a timing at all where **either** workload says the machine was disturbed beyond what such a
correction can be trusted for (:mod:`bench.results.compare`). The calibration samples are
stored with each case (metrics ``calibration_s`` and ``calibration_compiled_s``, with
their samples).
"""

from __future__ import annotations

import ctypes
import time
from functools import lru_cache
from pathlib import Path

import numpy as np

from mskbench.formulations.kernels.compiler import CompilerUnavailable, build_library, load_library
from mskbench.formulations.support.cache import CacheUnavailable

#: Iterations of the interpreted workload (its size, not a target time).
WORK = 2000
#: Steps of the compiled workload; its pointer chase: hops, and the cache lines of its
#: buffer (64 B each: 2 MB. Measured here: 17-20 ns a hop on a quiet machine, 8-10x that
#: beside two memory-bound processes; 512 KB and 8 MB buffers moved by 1.2x at most).
C_STEPS, C_HOPS, C_LINES = 600, 25000, 1 << 15
SOURCE = Path(__file__).with_name("calibration.c")


def _workload(n: int = WORK) -> float:
    a = np.linspace(0.0, 1.0, 64)
    acc = 0.0
    for i in range(n):
        acc += (i * 0.5) ** 0.5
        a = np.sin(a) * 0.999 + 0.001
    return acc + float(a.sum())


@lru_cache(maxsize=1)
def _compiled():
    """(the C function, its buffer), or None where no C compiler can build it."""
    try:
        built = build_library("calibration", {"calibration.c": SOURCE.read_text()})
        lib = load_library(built, {"msk_calibration": (
            ctypes.c_double, [ctypes.c_int, ctypes.c_void_p, ctypes.c_int])})
    except (CompilerUnavailable, CacheUnavailable, OSError):
        return None
    # one random cycle through every cache line of the buffer (a fixed seed: a fixed workload)
    order = np.random.default_rng(0).permutation(C_LINES)
    chase = np.zeros(8 * C_LINES, dtype=np.int64)
    chase[8 * order] = 8 * np.roll(order, -1)
    return lib.msk_calibration, chase


def calibration_sample(kind: str = "interpreted") -> float:
    """Process time of one run of the ``interpreted`` or ``compiled`` workload, s."""
    if kind == "compiled":
        fn, buf = _compiled()
        start = time.process_time()
        fn(C_STEPS, buf.ctypes.data, C_HOPS)
        return time.process_time() - start
    start = time.process_time()
    _workload()
    return time.process_time() - start


def calibration_samples(backend: str | None = None) -> dict:
    """{metric: s} of one sample of each workload a case on ``backend`` is timed beside:
    ``calibration_s`` (interpreted) always, and ``calibration_compiled_s`` for a compiled
    case where a C compiler builds it."""
    out = {"calibration_s": calibration_sample("interpreted")}
    if backend not in (None, "vm") and _compiled() is not None:
        out["calibration_compiled_s"] = calibration_sample("compiled")
    return out
