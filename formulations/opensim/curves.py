"""OpenSim's own DeGrooteFregly2016Muscle curves, evaluated by OpenSim in a subprocess
(``curves_worker.py``): the independent values the De Groote curves are checked against."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path


def opensim_curve_values(request: dict, python: str | None = None, timeout: float = 120.0) -> dict:
    """Evaluate OpenSim's own curves in a subprocess (see ``curves_worker.py``).

    Parameters
    ----------
    request : dict
        The worker's request (muscle properties and the points to evaluate at).
    python : str, optional
        Interpreter with the ``opensim`` package (default: this one).

    Raises
    ------
    RuntimeError
        If opensim is not importable there or the worker fails; the message carries
        the worker's stderr.
    """
    worker = Path(__file__).with_name("curves_worker.py")
    proc = subprocess.run([python or sys.executable, str(worker)], input=json.dumps(request),
                          capture_output=True, text=True, timeout=timeout)
    if proc.returncode != 0:
        raise RuntimeError(f"opensim worker failed (exit {proc.returncode}); is the 'opensim' "
                           f"package installed for {python or sys.executable}? stderr:\n"
                           f"{proc.stderr[-2000:]}")
    return json.loads(proc.stdout)
