"""How fast the machine is while a case is timed: a fixed calibration workload.

A nightly machine is shared: another job on a 2-core machine makes every timing of a run
slower together (an unchanged rerun of the quick suite beside two other jobs came out
1.57-1.81x slower per step). Each timing sample of a fixed-step case is taken beside one
sample of a **fixed** workload (:func:`calibration_sample`: the same interpreted loop and
small-array NumPy operations every time, about 3 ms of CPU on an idle machine here); the
compare divides each timing sample by its calibration sample, so a machine that is slower
for everything is not a method that got slower, while a method that got slower alone is
still one (:mod:`bench.results.compare`). The calibration samples are stored with each case
(metric ``calibration_s``, with its samples).
"""

from __future__ import annotations

import time

import numpy as np

#: Iterations of the fixed workload (its size, not a target time: the time is what is measured).
WORK = 2000


def _workload(n: int = WORK) -> float:
    a = np.linspace(0.0, 1.0, 64)
    acc = 0.0
    for i in range(n):
        acc += (i * 0.5) ** 0.5
        a = np.sin(a) * 0.999 + 0.001
    return acc + float(a.sum())


def calibration_sample() -> float:
    """Process time of one run of the fixed workload, s."""
    start = time.process_time()
    _workload()
    return time.process_time() - start
