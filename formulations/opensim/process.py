"""Running an OpenSim worker script in its own process (opensim and casadi cannot share one).

A worker reads a JSON request on stdin, marks an input error by a ``MSKBENCH-ERROR: ``
line on stderr with exit code 2, and exits 0 on success. :func:`run_worker` runs it and
turns the outcomes into exceptions that say what to do.
"""

from __future__ import annotations

import json
import subprocess
import sys


def run_worker(worker, request: dict, what: str, python: str | None = None,
               timeout: float = 900.0) -> subprocess.CompletedProcess:
    """Run ``worker`` (a path) on ``request``; the finished process (its stdout the reply).

    Raises ``ValueError`` with the worker's own message for bad input, ``RuntimeError`` on a
    timeout or a crash (with the install hint when the opensim package is missing). ``what``
    names the worker in the messages."""
    exe = python or sys.executable
    try:
        proc = subprocess.run([exe, str(worker)], input=json.dumps(request), capture_output=True,
                              text=True, timeout=timeout)
    except subprocess.TimeoutExpired as exc:
        raise RuntimeError(f"{what} timed out after {timeout:g} s") from exc
    marked = [line.split("MSKBENCH-ERROR: ", 1)[1] for line in proc.stderr.splitlines()
              if "MSKBENCH-ERROR: " in line]
    if proc.returncode == 2 and marked:
        raise ValueError(marked[-1])
    if proc.returncode != 0:
        hint = ""
        if "No module named 'opensim'" in proc.stderr:
            hint = (f" The 'opensim' package is not installed for {exe}: install it with "
                    f"`pip install 'mskbench[opensim]'` (opensim 4.6, CPython 3.11 only).")
        raise RuntimeError(f"{what} failed (exit {proc.returncode}).{hint} stderr:\n{proc.stderr[-2000:]}")
    return proc
