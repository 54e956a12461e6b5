"""Redundancy-problem inputs from an OpenSim model and trial (driver of ``formulations/opensim/id_worker.py``).

:func:`opensim_redundancy_data` checks the files and the request, runs the worker in
its own process (opensim cannot be imported next to casadi), reads its files back and
returns a :class:`~.data.RedundancyData`, cached as ``.npz`` under a key made of the
input files' SHA-256 and the request, so repeated runs do not call OpenSim again.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from pathlib import Path

import numpy as np

from ...opensim.process import run_worker
from .data import RedundancyData, read_opensim_table

WORKER = Path(__file__).parents[2] / "opensim" / "id_worker.py"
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
    run_worker(WORKER, request, "OpenSim inverse-dynamics worker", python, timeout)
    with open(os.path.join(request["out_dir"], "inputs.json")) as fh:
        return json.load(fh)


def _data_from_reply(name, reply, coordinates, window, cycle, lowpass_hz, model, ik, grf_xml):
    """The :class:`RedundancyData` of a worker reply (read while its files still exist)."""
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
    return RedundancyData(
        name=name, time=t, coordinates=tuple(coordinates), muscles=tuple(reply["muscles"]),
        joint_torque=np.array(torque), mtu_length=np.asarray(reply["mtu_length"]).T,
        mtu_velocity=np.asarray(reply["mtu_velocity"]).T,
        moment_arm=np.asarray(reply["moment_arm"]).transpose(1, 2, 0), parameters=params,
        cycle=tuple(map(float, cycle)), window=tuple(map(float, window)),
        source={"model": os.path.basename(model), "ik": os.path.basename(ik),
                "grf": os.path.basename(grf_xml), "lowpass_hz": lowpass_hz,
                "opensim_version": reply.get("opensim_version", ""),
                "muscle_class": reply["parameters"].get("muscle_class", []),
                "tool": "InverseDynamicsTool + muscle getLength/getLengtheningSpeed/computeMomentArm"})


def check_request(model, ik, grf_xml, coordinates, muscles, window) -> dict:
    """The worker request for these inputs, after checking them (errors name the item)."""
    model = _check_file("model", model, (".osim",))
    ik = _check_file("ik", ik, (".mot", ".sto"))
    grf_xml = _check_file("grf_xml", grf_xml, (".xml",))
    coordinates = list(coordinates)
    muscles = None if muscles is None else list(muscles)
    if not coordinates or muscles == []:
        raise ValueError("coordinates (and muscles, when given) must name at least one item")
    try:
        labels, table, _ = read_opensim_table(ik)
    except Exception as exc:
        raise ValueError(f"ik: {ik!r} could not be read as an OpenSim table: {exc}") from None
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
    return {"model": model, "ik": ik, "grf_xml": grf_xml, "coordinates": coordinates,
            "muscles": muscles, "t0": t0, "t1": t1}


def opensim_validation_inputs(name, model, ik, grf_xml, coordinates, muscles, window, cycle,
                              lowpass_hz: float = 6.0, fd_samples: int = 11, fd_step: float = 1e-4,
                              python: str | None = None) -> tuple[RedundancyData, dict]:
    """Redundancy inputs plus the worker's model checks (moment arms by differences, curve
    checks); ``muscles=None`` takes every muscle spanning a chosen coordinate. Not cached."""
    request = check_request(model, ik, grf_xml, coordinates, muscles, window)
    request.update(lowpass_hz=float(lowpass_hz), checks={"fd_samples": int(fd_samples),
                                                         "fd_step": float(fd_step)})
    with tempfile.TemporaryDirectory(prefix="mskbench-osim-") as tmp:
        request["out_dir"] = tmp
        reply = run_opensim_worker(request, python=python)
        if len(reply["time"]) < 2:
            raise ValueError(f"window ({request['t0']:g}, {request['t1']:g}) s holds fewer than two "
                             f"samples of {request['ik']!r}; choose a longer window")
        samples = (reply["time"][0], reply["time"][-1])  # the window on the IK grid
        # Muscles without any moment arm about the coordinates cannot be in the problem
        # (RedundancyData refuses them); they are reported, and the rest go on.
        arm = np.abs(np.asarray(reply["moment_arm"], float))  # (n, M, K)
        idle = [j for j in range(arm.shape[1]) if arm[:, j].max() < 1e-6]
        idle_names = [reply["muscles"][j] for j in idle]
        if len(idle) == arm.shape[1]:
            raise ValueError(f"muscles {idle_names} span none of the coordinates "
                             f"{request['coordinates']}; choose muscles that cross them")
        if idle:
            keep = [j for j in range(arm.shape[1]) if j not in idle]
            for key in ("mtu_length", "mtu_velocity", "moment_arm"):
                reply[key] = [[row[j] for j in keep] for row in reply[key]]
            reply["parameters"] = {k: [v[j] for j in keep] for k, v in reply["parameters"].items()}
            reply["muscles"] = [reply["muscles"][j] for j in keep]
        data = _data_from_reply(name, reply, request["coordinates"], samples, cycle, lowpass_hz,
                                request["model"], request["ik"], request["grf_xml"])
    checks = {k: reply[k] for k in ("moment_arm_check", "curve_checks")}
    checks["idle_muscles"] = idle_names
    if idle:  # keep the moment-arm comparison aligned with the muscles of ``data``
        mc = checks["moment_arm_check"]
        for key in ("opensim", "finite_difference"):
            mc[key] = [[row[j] for j in keep] for row in mc[key]]
    checks["muscle_class"] = reply["parameters"].get("muscle_class", [])
    checks["opensim_version"] = reply.get("opensim_version", "")
    return data, checks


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
    if muscles is None or not list(muscles):
        raise ValueError("muscles must name at least one muscle")
    request = check_request(model, ik, grf_xml, coordinates, muscles, window)
    request["lowpass_hz"] = float(lowpass_hz)
    model, ik, grf_xml = request["model"], request["ik"], request["grf_xml"]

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
        data = _data_from_reply(name, reply, coordinates, window, cycle, lowpass_hz, model, ik, grf_xml)
    if cached is not None:
        cached.parent.mkdir(parents=True, exist_ok=True)
        data.save(cached)
    return data
