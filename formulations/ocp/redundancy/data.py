"""Inputs of a muscle redundancy problem: inverse-dynamics torques, muscle-tendon kinematics,
moment arms and muscle parameters over time, with a file format to hand them over.

A :class:`RedundancyData` is what paper 001 (Fig. 3) takes from OpenSim's standard
workflow: for coordinates k and muscles m over samples t_j,

- ``joint_torque`` (K, n_t), N m — inverse-dynamics joint torques T_ID,k;
- ``mtu_length`` (M, n_t), m and ``mtu_velocity`` (M, n_t), m/s — l_MT, v_MT;
- ``moment_arm`` (M, K, n_t), m — d_mk;
- per muscle: F_max (N), l_opt (m), l_s (m), alpha_opt (rad), v_max (l_opt/s).

Files: one ``.npz`` with these arrays and a JSON header (names, cycle, provenance).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field

import numpy as np

MUSCLE_PARAMETERS = ("max_isometric_force", "optimal_fiber_length", "tendon_slack_length",
                     "pennation_angle_at_optimal", "max_contraction_velocity")


@dataclass(frozen=True, eq=False)
class RedundancyData:
    """Everything a muscle redundancy problem needs (shapes in the module docstring).

    Attributes
    ----------
    name : str
    time : array (n_t,), s
    coordinates, muscles : tuple of str
    joint_torque, mtu_length, mtu_velocity, moment_arm : arrays
    parameters : dict of name -> array (M,)
        The keys of :data:`MUSCLE_PARAMETERS`.
    cycle : (float, float)
        The motion cycle results are reported over, s (the solve window may be longer).
    window : (float, float)
        The time window the problem is solved over, s.
    source : dict
        Provenance (files, filter, tool versions).
    """

    name: str
    time: np.ndarray
    coordinates: tuple
    muscles: tuple
    joint_torque: np.ndarray
    mtu_length: np.ndarray
    mtu_velocity: np.ndarray
    moment_arm: np.ndarray
    parameters: dict
    cycle: tuple
    window: tuple
    source: dict = field(default_factory=dict)

    def __post_init__(self):
        t = np.asarray(self.time, float)
        K, M, n = len(self.coordinates), len(self.muscles), t.size
        where = f"RedundancyData {self.name!r}"
        if t.ndim != 1 or n < 4 or np.any(np.diff(t) <= 0) or not np.all(np.isfinite(t)):
            raise ValueError(f"{where}: 'time' must be at least 4 increasing finite samples")
        for key, shape in (("joint_torque", (K, n)), ("mtu_length", (M, n)),
                           ("mtu_velocity", (M, n)), ("moment_arm", (M, K, n))):
            arr = np.asarray(getattr(self, key), float)
            if arr.shape != shape:
                raise ValueError(f"{where}: {key!r} has shape {arr.shape}, expected {shape} "
                                 f"(coordinates {K}, muscles {M}, samples {n})")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"{where}: {key!r} contains non-finite values")
        for key in MUSCLE_PARAMETERS:
            if key not in self.parameters:
                raise ValueError(f"{where}: muscle parameter {key!r} missing")
            arr = np.asarray(self.parameters[key], float)
            if arr.shape != (M,) or not np.all(np.isfinite(arr)):
                raise ValueError(f"{where}: muscle parameter {key!r} must be {M} finite numbers")
            if key != "pennation_angle_at_optimal" and np.any(arr <= 0):
                bad = [self.muscles[i] for i in np.flatnonzero(arr <= 0)]
                raise ValueError(f"{where}: muscle parameter {key!r} must be > 0 (muscles {bad})")
        spans = np.max(np.abs(np.asarray(self.moment_arm)), axis=2)  # (M, K)
        idle = [self.muscles[i] for i in np.flatnonzero(spans.max(axis=1) < 1e-6)]
        if idle:
            raise ValueError(f"{where}: muscles {idle} span none of the coordinates "
                             f"{list(self.coordinates)} (moment arm below 1e-6 m throughout); "
                             f"drop them or add the coordinate they cross")
        for key in ("cycle", "window"):
            lo, hi = getattr(self, key)
            if not (t[0] - 1e-9 <= lo < hi <= t[-1] + 1e-9):
                raise ValueError(f"{where}: {key} ({lo:g}, {hi:g}) s lies outside the data "
                                 f"({t[0]:g}-{t[-1]:g} s)")

    @property
    def n_coordinates(self) -> int:
        return len(self.coordinates)

    @property
    def n_muscles(self) -> int:
        return len(self.muscles)

    def param(self, key: str) -> np.ndarray:
        return np.asarray(self.parameters[key], float)

    def stacked(self) -> np.ndarray:
        """The time-varying inputs stacked per sample: [T_ID; l_MT; v_MT; vec(d)] (n_p, n_t).

        ``vec(d)`` is column-major over (muscle, coordinate): muscle index fastest."""
        d = np.asarray(self.moment_arm, float)
        flat = d.transpose(1, 0, 2).reshape(self.n_muscles * self.n_coordinates, -1)
        return np.vstack([self.joint_torque, self.mtu_length, self.mtu_velocity, flat])

    def interpolant(self):
        """Callable t -> stacked inputs at t (cubic spline through the samples)."""
        from scipy.interpolate import CubicSpline  # deferred: 0.4 s of every start-up

        spline = CubicSpline(np.asarray(self.time, float), self.stacked(), axis=1)
        return lambda t: spline(np.asarray(t, float))

    def save(self, path: str | os.PathLike) -> str:
        """Write ``path`` (.npz) atomically; returns the path."""
        path = os.fspath(path)
        header = {"name": self.name, "coordinates": list(self.coordinates),
                  "muscles": list(self.muscles), "cycle": list(self.cycle),
                  "window": list(self.window), "source": self.source}
        tmp = path + ".tmp.npz"
        np.savez(tmp, header=json.dumps(header), time=self.time, joint_torque=self.joint_torque,
                 mtu_length=self.mtu_length, mtu_velocity=self.mtu_velocity,
                 moment_arm=self.moment_arm,
                 **{f"param_{k}": np.asarray(self.parameters[k]) for k in MUSCLE_PARAMETERS})
        os.replace(tmp, path)
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> "RedundancyData":
        path = os.fspath(path)
        if not os.path.isfile(path):
            raise FileNotFoundError(f"redundancy data file {path!r} does not exist")
        try:
            z = np.load(path, allow_pickle=False)
            header = json.loads(str(z["header"]))
            return cls(name=header["name"], time=z["time"], coordinates=tuple(header["coordinates"]),
                       muscles=tuple(header["muscles"]), joint_torque=z["joint_torque"],
                       mtu_length=z["mtu_length"], mtu_velocity=z["mtu_velocity"],
                       moment_arm=z["moment_arm"],
                       parameters={k: z[f"param_{k}"] for k in MUSCLE_PARAMETERS},
                       cycle=tuple(header["cycle"]), window=tuple(header["window"]),
                       source=header.get("source", {}))
        except (KeyError, ValueError, OSError) as exc:
            if isinstance(exc, ValueError) and str(exc).startswith("RedundancyData"):
                raise
            raise ValueError(f"redundancy data file {path!r} is not a valid mskbench data file "
                             f"({type(exc).__name__}: {exc}); regenerate it") from exc


def read_opensim_table(path: str | os.PathLike) -> tuple[list[str], np.ndarray, dict]:
    """Read an OpenSim ``.mot``/``.sto`` text table: (column labels, data (n, c), header dict).

    The header ends at the ``endheader`` line; the next line holds the labels. Raises a
    ValueError naming the file when it is not such a table.
    """
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise FileNotFoundError(f"OpenSim table {path!r} does not exist")
    with open(path) as fh:
        lines = fh.read().splitlines()
    header = {}
    try:
        end = next(i for i, line in enumerate(lines) if line.strip().lower() == "endheader")
    except StopIteration:
        raise ValueError(f"{path!r}: no 'endheader' line; not an OpenSim .mot/.sto table") from None
    for line in lines[:end]:
        if "=" in line:
            k, v = line.split("=", 1)
            header[k.strip()] = v.strip()
    labels = lines[end + 1].split("\t") if "\t" in lines[end + 1] else lines[end + 1].split()
    labels = [s.strip() for s in labels]
    rows = [np.array(line.split(), dtype=float) for line in lines[end + 2:] if line.strip()]
    if not rows or any(r.size != len(labels) for r in rows):
        raise ValueError(f"{path!r}: rows do not match the {len(labels)} column labels")
    return labels, np.vstack(rows), header


def heel_strikes(grf_path: str | os.PathLike, column: str, threshold: float = 20.0) -> np.ndarray:
    """Times (s) where the vertical force ``column`` of a GRF ``.mot`` rises through ``threshold`` N."""
    labels, data, _ = read_opensim_table(grf_path)
    if column not in labels:
        raise ValueError(f"{os.fspath(grf_path)!r}: no column {column!r}; columns: {labels[:12]}...")
    t, f = data[:, labels.index("time")], data[:, labels.index(column)]
    up = np.flatnonzero((f[:-1] < threshold) & (f[1:] >= threshold))
    # Linear interpolation of the crossing.
    return np.array([t[i] + (threshold - f[i]) / (f[i + 1] - f[i]) * (t[i + 1] - t[i]) for i in up])


def cycle_window(strikes: np.ndarray, sample_times, extra_samples: int = 5) -> tuple:
    """(cycle, window) on the sample grid: the cycle runs between the samples nearest the
    first two strikes; the window adds ``extra_samples`` samples at each end (paper 001)."""
    if len(strikes) < 2:
        raise ValueError(f"need two heel strikes for a gait cycle, found {len(strikes)}")
    t = np.asarray(sample_times, float)
    i0, i1 = (int(np.argmin(np.abs(t - s))) for s in strikes[:2])
    j0, j1 = i0 - extra_samples, i1 + extra_samples
    if j0 < 0 or j1 >= t.size:
        raise ValueError(f"the cycle {t[i0]:g}-{t[i1]:g} s plus {extra_samples} samples at each "
                         f"end does not fit in the trial ({t[0]:g}-{t[-1]:g} s)")
    return (float(t[i0]), float(t[i1])), (float(t[j0]), float(t[j1]))


def rms(a, b=0.0) -> float:
    d = np.asarray(a, float) - np.asarray(b, float)
    return math.sqrt(float(np.mean(d * d)))
