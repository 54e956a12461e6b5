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
import subprocess
import sys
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

    def __init__(self, path, skeleton, *, python: str | None = None, step: float = 1e-6, batch: int = 500):
        path = check_osim_file(path)
        self.names = list(skeleton.tree.joint_names)
        self.batch = int(batch)
        self.proc = subprocess.Popen([python or sys.executable, str(WORKER)], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        reply = self._ask({"model": path, "coordinates": self.names, "step": step})
        if "error" in reply:
            self.close()
            raise ValueError(reply["error"])
        self.muscles = reply["muscles"]
        self.opensim_version = reply.get("opensim_version")

    def _ask(self, request: dict) -> dict:
        try:
            self.proc.stdin.write(json.dumps(request) + "\n")
            self.proc.stdin.flush()
            line = self.proc.stdout.readline()
        except (BrokenPipeError, OSError):
            line = ""
        if not line:
            err = self.proc.stderr.read() if self.proc.stderr else ""
            hint = (" The 'opensim' package is not installed for this Python: `pip install "
                    "'mskbench[opensim]'` (opensim 4.6, CPython 3.11 only)." if "No module named 'opensim'" in err else "")
            raise RuntimeError(f"OpenSim path worker ended without a reply.{hint} stderr:\n{err[-2000:]}")
        return json.loads(line)

    def many(self, Q) -> list:
        Q = np.asarray(Q, float).reshape(-1, len(self.names))
        out = []
        for k in range(0, len(Q), self.batch):
            r = self._ask({"postures": Q[k:k + self.batch].tolist()})
            out += [(np.asarray(L, float), np.asarray(R, float).reshape(len(L), len(self.names)))
                    for L, R in zip(r["lengths"], r["moment_arms"])]
        return out

    def __call__(self, q):
        return self.many([q])[0]

    def opensim_moment_arms(self, Q) -> np.ndarray:
        """OpenSim's own dL/dq (``-Muscle.computeMomentArm``, its MomentArmSolver) at the
        postures ``Q``: (postures, muscles, coordinates), the independent check of the
        differences ``many`` returns."""
        Q = np.asarray(Q, float).reshape(-1, len(self.names))
        return np.asarray(self._ask({"postures": Q.tolist(), "opensim_moment_arms": True})["opensim_moment_arms"])

    def close(self):
        if self.proc.poll() is None:
            try:
                self.proc.stdin.close()
                self.proc.wait(timeout=30)
            except (OSError, subprocess.TimeoutExpired):
                self.proc.kill()
        for f in (self.proc.stdout, self.proc.stderr):
            if f:
                f.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def fit_opensim_paths(path, skeleton, options: ImportOptions | None = None, *, python: str | None = None) -> tuple:
    """A :class:`~formulations.mjcf_import.fitting.PathFit` per muscle of the OpenSim model
    ``path`` (its order), fitted to OpenSim's own paths over the skeleton's coordinate
    ranges."""
    options = options or ImportOptions()
    with OpenSimPathSampler(path, skeleton, python=python) as sampler:
        return fit_paths(None, skeleton.tree, range(len(sampler.muscles)), sampler.muscles, options,
                         sampler=sampler)
