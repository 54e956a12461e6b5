"""OpenSim Moco side by side (driver of ``moco_worker.py``, which runs in its own process).

- :func:`activation_cross_check` — OpenSim's DeGrooteFregly2016Muscle activation
  derivative for muscles with different time constants, evaluated in one process,
  against eqs. 1-2 (:meth:`DeGrooteCurves.activation_derivative`). OpenSim 4.6 keeps the
  time constants in function-local statics, so every muscle gets the first one's: the
  check detects it; the Moco runs refuse models whose muscles differ (the workaround:
  one pair of time constants for all muscles, which paper 001's problems have).
- :func:`run_moco_inverse` — one MocoInverse solve; returns its reply and controls.
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from ...muscles.degroote2016 import DEGROOTE2016_CURVES
from .data import read_opensim_table

WORKER = Path(__file__).parents[2] / "opensim" / "moco_worker.py"


class OpenSimUnavailable(RuntimeError):
    """The opensim package is not importable by the worker's interpreter."""


def run_worker(request: dict, python: str | None = None, timeout: float = 1800.0,
               cwd: str | None = None) -> dict:
    """Run ``moco_worker.py`` on ``request`` in ``cwd`` (Moco drops a
    ``delete_this_to_stop_optimization_*.txt`` file in its working directory)."""
    exe = python or sys.executable
    try:
        proc = subprocess.run([exe, str(WORKER)], input=json.dumps(request), capture_output=True,
                              text=True, timeout=timeout, cwd=cwd)
    except subprocess.TimeoutExpired as exc:
        raise RuntimeError(f"Moco worker timed out after {timeout:g} s") from exc
    if "No module named 'opensim'" in proc.stderr:
        raise OpenSimUnavailable(f"the 'opensim' package is not installed for {exe}: install it with "
                                 f"`pip install 'mskbench[opensim]'` (opensim 4.6, CPython 3.11 only)")
    marked = [ln.split("MSKBENCH-ERROR: ", 1)[1] for ln in proc.stderr.splitlines() if "MSKBENCH-ERROR: " in ln]
    if proc.returncode == 2 and marked:
        raise ValueError(marked[-1])
    if proc.returncode != 0:
        raise RuntimeError(f"Moco worker failed (exit {proc.returncode}); stderr:\n{proc.stderr[-2000:]}")
    # Moco prints its log on stdout before the JSON reply: the reply is the last line.
    return json.loads(proc.stdout.strip().splitlines()[-1])


def activation_cross_check(time_constants=((0.015, 0.060), (0.100, 0.060)), activation: float = 0.2,
                           excitation: float = 1.0, python: str | None = None) -> dict:
    """OpenSim's activation derivatives (one process) against eqs. 1-2, per muscle.

    Returns ``{"muscles": [{"tau_activation", "tau_deactivation", "opensim", "expected",
    "rel_diff"}], "defect_detected": bool}``.
    """
    with tempfile.TemporaryDirectory(prefix="mskbench-osim-") as tmp:
        reply = run_worker({"mode": "activation_check", "time_constants": [list(t) for t in time_constants],
                            "activation": activation, "excitation": excitation}, python, timeout=300, cwd=tmp)
    rows = []
    for m in reply["muscles"]:
        curves = dataclasses.replace(DEGROOTE2016_CURVES, tau_activation=m["tau_activation"],
                                     tau_deactivation=m["tau_deactivation"])
        expected = float(curves.activation_derivative(excitation, activation))
        rows.append({"tau_activation": m["tau_activation"], "tau_deactivation": m["tau_deactivation"],
                     "opensim": m["activation_derivative"], "expected": expected,
                     "rel_diff": abs(m["activation_derivative"] - expected) / abs(expected)})
    return {"muscles": rows, "defect_detected": any(r["rel_diff"] > 1e-9 for r in rows),
            "activation": activation, "excitation": excitation}


def absolute_external_loads(xml_path: str, out_dir: str) -> str:
    """A copy of an ExternalLoads .xml whose <datafile> is absolute (Moco resolves it
    against the working directory otherwise)."""
    tree = ET.parse(xml_path)
    node = tree.getroot().find(".//datafile")
    if node is None or not (node.text or "").strip():
        raise ValueError(f"{xml_path}: no <datafile> in the external loads")
    name = node.text.strip()
    if not os.path.isabs(name):
        name = os.path.join(os.path.dirname(os.path.abspath(xml_path)), name)
    if not os.path.isfile(name):
        raise FileNotFoundError(f"{xml_path}: its data file {name} does not exist")
    node.text = name
    out = os.path.join(out_dir, "external_loads.xml")
    tree.write(out)
    return out


def run_moco_inverse(request: dict, python: str | None = None, timeout: float = 1800.0) -> dict:
    """Run MocoInverse (see ``moco_worker.py`` for the request); adds ``time`` and
    ``controls`` ({name: array}) read from the solution file."""
    with tempfile.TemporaryDirectory(prefix="mskbench-moco-") as tmp:
        req = dict(request, out_dir=tmp, model=os.path.abspath(request["model"]),
                   coordinates=os.path.abspath(request["coordinates"]),
                   external_loads=absolute_external_loads(request["external_loads"], tmp))
        reply = run_worker(dict(req, mode="inverse"), python, timeout, cwd=tmp)
        labels, table, header = read_opensim_table(reply["solution"])
    reply["time"] = table[:, labels.index("time")]
    reply["columns"] = {lab: table[:, i] for i, lab in enumerate(labels) if lab != "time"}
    reply["header"] = header
    return reply


def solution_controls(path: str) -> tuple[np.ndarray, dict]:
    """(time, {control name: values}) of a stored Moco solution (.sto)."""
    labels, table, _ = read_opensim_table(path)
    t = table[:, labels.index("time")]
    return t, {lab: table[:, i] for i, lab in enumerate(labels) if lab != "time"}
