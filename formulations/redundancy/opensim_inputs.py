"""Redundancy-problem inputs from an OpenSim model and trial (driver of ``opensim_id_worker.py``).

:func:`opensim_redundancy_data` checks the files and the request, runs the worker in
its own process (opensim cannot be imported next to casadi), reads its files back and
returns a :class:`~.data.RedundancyData`, cached as ``.npz`` under a key made of the
input files' SHA-256 and the request, so repeated runs do not call OpenSim again.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from .data import RedundancyData, read_opensim_table

WORKER = Path(__file__).with_name("opensim_id_worker.py")
PIPELINE_VERSION = 1


def _sha(path: str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _check_file(arg: str, path, suffixes) -> str:
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise FileNotFoundError(f"{arg}: file {path!r} does not exist")
    if not path.lower().endswith(tuple(suffixes)):
        raise ValueError(f"{arg}: {path!r} should be a {' or '.join(suffixes)} file")
    return os.path.abspath(path)


def run_opensim_worker(request: dict, python: str | None = None, timeout: float = 900.0) -> dict:
    """Run the worker on ``request``; returns its reply. Raises with the worker's message."""
    exe = python or sys.executable
    try:
        proc = subprocess.run([exe, str(WORKER)], input=json.dumps(request), capture_output=True,
                              text=True, timeout=timeout)
    except subprocess.TimeoutExpired as exc:
        raise RuntimeError(f"OpenSim inverse-dynamics worker timed out after {timeout:g} s") from exc
    marked = [line.split("MSKBENCH-ERROR: ", 1)[1] for line in proc.stderr.splitlines()
              if "MSKBENCH-ERROR: " in line]
    if proc.returncode == 2 and marked:
        raise ValueError(marked[-1])
    if proc.returncode != 0:
        hint = ""
        if "No module named 'opensim'" in proc.stderr:
            hint = (f" The 'opensim' package is not installed for {exe}: install it with "
                    f"`pip install 'mskbench[opensim]'` (opensim 4.6, CPython 3.11 only).")
        raise RuntimeError(f"OpenSim inverse-dynamics worker failed (exit {proc.returncode}).{hint} "
                           f"stderr:\n{proc.stderr[-2000:]}")
    with open(os.path.join(request["out_dir"], "inputs.json")) as fh:
        return json.load(fh)


def opensim_redundancy_data(name: str, model, ik, grf_xml, coordinates, muscles, window, cycle,
                            lowpass_hz: float = 6.0, cache_dir=None, python: str | None = None,
                            ) -> RedundancyData:
    """Inputs of a muscle redundancy problem from an OpenSim model and walking trial.

    Parameters
    ----------
    name : str
    model, ik, grf_xml : path
        ``.osim`` model, IK ``.mot`` (coordinates), GRF ``.xml`` external loads (its
        ``<datafile>`` may be relative to the .xml).
    coordinates, muscles : sequence of str
    window : (t0, t1)
        Solve window, s (must lie inside the IK trial).
    cycle : (t0, t1)
        The cycle results are reported over, inside ``window``.
    lowpass_hz : float
        Low-pass cutoff for the coordinates (paper 001: 6 Hz).
    cache_dir : path, optional
        Where the ``.npz`` of the result is kept between runs.
    """
    model = _check_file("model", model, (".osim",))
    ik = _check_file("ik", ik, (".mot", ".sto"))
    grf_xml = _check_file("grf_xml", grf_xml, (".xml",))
    coordinates, muscles = list(coordinates), list(muscles)
    if not coordinates or not muscles:
        raise ValueError("coordinates and muscles must both name at least one item")
    labels, table, _ = read_opensim_table(ik)
    if "time" not in labels:
        raise ValueError(f"ik: {ik!r} has no 'time' column")
    t_ik = table[:, labels.index("time")]
    missing = [c for c in coordinates if c not in labels]
    if missing:
        raise ValueError(f"ik: coordinates {missing} are not columns of {ik!r}")
    t0, t1 = map(float, window)
    if not (t_ik[0] - 1e-9 <= t0 < t1 <= t_ik[-1] + 1e-9):
        raise ValueError(f"window ({t0:g}, {t1:g}) s lies outside the trial {ik!r} "
                         f"({t_ik[0]:g}-{t_ik[-1]:g} s); choose a window inside it")
    request = {"model": model, "ik": ik, "grf_xml": grf_xml, "coordinates": coordinates,
               "muscles": muscles, "t0": t0, "t1": t1, "lowpass_hz": float(lowpass_hz)}
    key_src = json.dumps({"version": PIPELINE_VERSION, "request": {k: v for k, v in request.items()
                                                                   if k not in ("model", "ik", "grf_xml")},
                          "files": [_sha(model), _sha(ik), _sha(grf_xml)], "name": name,
                          "cycle": list(cycle)}, sort_keys=True)
    key = hashlib.sha256(key_src.encode()).hexdigest()[:20]
    cached = Path(cache_dir) / f"{name}-{key}.npz" if cache_dir else None
    if cached is not None and cached.is_file():
        return RedundancyData.load(cached)
    with tempfile.TemporaryDirectory(prefix="mskbench-osim-") as tmp:
        request["out_dir"] = tmp
        reply = run_opensim_worker(request, python=python)
        id_labels, id_table, _ = read_opensim_table(reply["id_file"])
    t = np.asarray(reply["time"], float)
    t_id = id_table[:, id_labels.index("time")]
    torque = []
    for c in coordinates:
        col = f"{c}_moment" if f"{c}_moment" in id_labels else f"{c}_force"
        if col not in id_labels:
            raise ValueError(f"inverse dynamics output has no column for coordinate {c!r}")
        torque.append(np.interp(t, t_id, id_table[:, id_labels.index(col)]))
    params = {k: np.asarray(v, float) for k, v in reply["parameters"].items() if k != "muscle_class"}
    data = RedundancyData(
        name=name, time=t, coordinates=tuple(coordinates), muscles=tuple(muscles),
        joint_torque=np.array(torque), mtu_length=np.asarray(reply["mtu_length"]).T,
        mtu_velocity=np.asarray(reply["mtu_velocity"]).T,
        moment_arm=np.asarray(reply["moment_arm"]).transpose(1, 2, 0), parameters=params,
        cycle=tuple(map(float, cycle)), window=(t0, t1),
        source={"model": os.path.basename(model), "ik": os.path.basename(ik),
                "grf": os.path.basename(grf_xml), "lowpass_hz": lowpass_hz,
                "opensim_version": reply.get("opensim_version", ""),
                "muscle_class": reply["parameters"].get("muscle_class", []),
                "tool": "InverseDynamicsTool + muscle getLength/getLengtheningSpeed/computeMomentArm"})
    if cached is not None:
        cached.parent.mkdir(parents=True, exist_ok=True)
        data.save(cached)
    return data
