"""OpenSim's own muscle paths as the ground truth of the path surrogates.

`OpenSimPathSampler` keeps ``formulations/opensim/path_worker.py`` running in its own
process (opensim and casadi cannot share one) and asks it for every muscle's length and its
derivatives at postures of a skeleton's independent coordinates, in batches.
:func:`fit_opensim_paths` fits the MJCF import's polynomial surrogates to them
(:func:`~formulations.mjcf_import.fitting.fit_paths`: the same degree choice, held-out,
edge and corner errors and jump search), so an OpenSim model's paths, wrapping and
conditional and moving points included, enter the forms as smooth functions with their
errors recorded.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from ..mjcf_import.fitting import fit_paths
from ..mjcf_import.options import ImportOptions
from ..opensim.files import check_osim_file

WORKER = Path(__file__).parent.parent / "opensim" / "path_worker.py"


class OpenSimPathSampler:
    """``sampler(q) -> (lengths (muscles,), dL/dq (muscles, coordinates))`` from OpenSim at
    the independent coordinates ``skeleton.tree.joint_names``; ``many(Q)`` for a batch.

    A context manager: the worker process ends on ``close``. Raises ``ValueError`` naming the
    file when OpenSim cannot load it, ``RuntimeError`` when the worker dies (with its stderr)."""

    def __init__(self, path, skeleton, *, python: str | None = None, step: float = 1e-6, batch: int = 500,
                 workers: int = 1):
        path = check_osim_file(path)
        self.names = list(skeleton.tree.joint_names)
        self.batch = int(batch)
        #: the coordinates differenced (None: all); the others' derivatives are 0
        self.differentiate = None
        self.procs = [subprocess.Popen([python or sys.executable, str(WORKER)], stdin=subprocess.PIPE,
                                       stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
                      for _ in range(max(1, int(workers)))]
        replies = [self._ask(p, {"model": path, "coordinates": self.names, "step": step}) for p in self.procs]
        bad = [r["error"] for r in replies if "error" in r]
        if bad:
            self.close()
            raise ValueError(bad[0])
        self.muscles = replies[0]["muscles"]
        self.opensim_version = replies[0].get("opensim_version")

    @staticmethod
    def _ask(proc, request: dict) -> dict:
        try:
            proc.stdin.write(json.dumps(request) + "\n")
            proc.stdin.flush()
            line = proc.stdout.readline()
        except (BrokenPipeError, OSError):
            line = ""
        if not line:
            err = proc.stderr.read() if proc.stderr else ""
            hint = (" The 'opensim' package is not installed for this Python: `pip install "
                    "'mskbench[opensim]'` (opensim 4.6, CPython 3.11 only)." if "No module named 'opensim'" in err else "")
            raise RuntimeError(f"OpenSim path worker ended without a reply.{hint} stderr:\n{err[-2000:]}")
        return json.loads(line)

    def _chunk(self, proc, Q) -> list:
        out = []
        for k in range(0, len(Q), self.batch):
            r = self._ask(proc, {"postures": Q[k:k + self.batch].tolist(), "differentiate": self.differentiate})
            out += [(np.asarray(L, float), np.asarray(R, float).reshape(len(L), len(self.names)))
                    for L, R in zip(r["lengths"], r["moment_arms"])]
        return out

    def many(self, Q) -> list:
        Q = np.asarray(Q, float).reshape(-1, len(self.names))
        if len(self.procs) == 1 or len(Q) < 2 * len(self.procs):
            return self._chunk(self.procs[0], Q)
        parts = np.array_split(Q, len(self.procs))
        with ThreadPoolExecutor(len(self.procs)) as pool:  # each worker process answers its part
            done = list(pool.map(self._chunk, self.procs, parts))
        return [r for part in done for r in part]

    def __call__(self, q):
        return self.many([q])[0]

    def opensim_moment_arms(self, Q) -> np.ndarray:
        """OpenSim's own dL/dq (``-Muscle.computeMomentArm``, its MomentArmSolver) at the
        postures ``Q``: (postures, muscles, coordinates), the independent check of the
        differences ``many`` returns."""
        Q = np.asarray(Q, float).reshape(-1, len(self.names))
        return np.asarray(self._ask(self.procs[0], {"postures": Q.tolist(), "opensim_moment_arms": True}
                                    )["opensim_moment_arms"])

    def close(self):
        for proc in self.procs:
            if proc.poll() is None:
                try:
                    proc.stdin.close()
                    proc.wait(timeout=30)
                except (OSError, subprocess.TimeoutExpired):
                    proc.kill()
            for f in (proc.stdout, proc.stderr):
                if f:
                    f.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


#: Random postures at which every coordinate is differenced before a fit; a coordinate no
#: path moves with at any of them (a floating base's, with both ends of every muscle on
#: bodies beyond it) is not differenced in the fit (its derivatives 0).
SPAN_PROBES = 50


def fit_opensim_paths(path, skeleton, options: ImportOptions | None = None, *, python: str | None = None,
                      workers: int | None = None) -> tuple:
    """A :class:`~formulations.mjcf_import.fitting.PathFit` per muscle of the OpenSim model
    ``path`` (its order), fitted to OpenSim's own paths over the skeleton's coordinate
    ranges, by ``workers`` OpenSim processes (default: one per core, at most 4)."""
    options = options or ImportOptions()
    workers = workers or min(4, os.cpu_count() or 1)
    bounds = np.array([j.range if j.range is not None else (-np.pi, np.pi) for j in skeleton.tree.independent_joints])
    probe = bounds[:, 0] + np.random.default_rng(options.seed).uniform(0, 1, (SPAN_PROBES, len(bounds))) * np.ptp(bounds, axis=1)
    with OpenSimPathSampler(path, skeleton, python=python, workers=workers) as sampler:
        R = np.array([r for _, r in sampler.many(probe)])
        sampler.differentiate = [int(k) for k in np.flatnonzero(np.abs(R).max(axis=(0, 1)) > 1e-7)]
        return fit_paths(None, skeleton.tree, range(len(sampler.muscles)), sampler.muscles, options,
                         sampler=sampler)
