"""On-disk cache of certified references.

A reference is stored as ``DIR/<name>-<scenario>-<key16>.npz`` (grid, states,
derivatives, metadata as JSON). The key is a SHA-256 of

- the model: CasADi's serialisation of the forms' Functions (``rhs`` and/or
  ``residual``), which contains every equation and every parameter value, so an edited
  model never reuses a stale reference;
- the scenario: duration, initial state, excitation breakpoints and values;
- the settings: tolerances, grid step, certification threshold;
- the package versions that compute it (casadi, scipy, numpy) and the cache format.

Files are written to a temporary name and renamed, so a killed run never leaves a
half-written reference behind.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import asdict
from importlib import metadata
from pathlib import Path

import numpy as np

from .certified import CertifiedReference, ReferenceSettings

#: Raised whenever the way a reference is computed changes (2: implicit-only references
#: solved by Radau on the Newton xdot first, IDAS second; the polished Newton xdot).
CACHE_FORMAT = 2


def _versions() -> dict:
    out = {}
    for name in ("casadi", "scipy", "numpy"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


class ReferenceCache:
    """A directory of cached references."""

    def __init__(self, directory: str | os.PathLike):
        self.directory = Path(directory)

    def key(self, scenario, settings: ReferenceSettings, *, explicit=None, implicit=None) -> str:
        h = hashlib.sha256()
        h.update(f"format {CACHE_FORMAT}\n".encode())
        for label, form, attr in (("explicit", explicit, "rhs"), ("implicit", implicit, "residual")):
            if form is not None:
                h.update(label.encode())
                h.update(getattr(form, attr).serialize().encode())
                h.update(json.dumps(list(form.angle_indices)).encode())
        h.update(json.dumps({"duration": scenario.duration,
                             "x0": [float(v) for v in scenario.initial_state],
                             "times": list(scenario.excitation.times),
                             "values": [list(v) for v in scenario.excitation.values]},
                            sort_keys=True).encode())
        h.update(json.dumps(asdict(settings), sort_keys=True).encode())
        h.update(json.dumps(_versions(), sort_keys=True).encode())
        return h.hexdigest()

    def _path(self, key: str, name: str = "*", scenario: str = "*") -> Path:
        return self.directory / f"{name}-{scenario}-{key[:16]}.npz"

    def load(self, key: str) -> CertifiedReference | None:
        matches = sorted(self.directory.glob(f"*-{key[:16]}.npz")) if self.directory.exists() else []
        for path in matches:
            try:
                with np.load(path, allow_pickle=False) as data:
                    meta = json.loads(str(data["metadata"]))
                    if meta.get("key") != key:
                        continue
                    return CertifiedReference(
                        name=meta["name"], scenario=meta["scenario"], t=data["t"], x=data["x"],
                        xdot=data["xdot"], angle_indices=tuple(meta["angle_indices"]),
                        certified=meta["certified"], agreement_rad=meta["agreement_rad"],
                        primary=meta["primary"], secondary=meta["secondary"], cpu_s=meta["cpu_s"],
                        settings=ReferenceSettings(**meta["settings"]), message=meta["message"],
                        key=key, from_cache=True, success=meta.get("success", True))
            except (OSError, ValueError, KeyError):
                continue  # unreadable or foreign file: recompute
        return None

    def store(self, ref: CertifiedReference) -> Path:
        self.directory.mkdir(parents=True, exist_ok=True)
        path = self._path(ref.key, ref.name, ref.scenario)
        tmp = path.with_suffix(".tmp.npz")
        np.savez_compressed(tmp, t=ref.t, x=ref.x, xdot=ref.xdot,
                            metadata=np.array(json.dumps(ref.metadata())))
        os.replace(tmp, path)
        return path
