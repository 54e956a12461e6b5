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
half-written reference behind. A file is checked before it is used — it reads as a whole,
its key is the one asked for, its grid is finite and increasing, its states and derivatives
have one finite row per grid point — and one that is not (truncated, all NaN, another
model's) is computed again, with one line saying so.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import asdict
from importlib import metadata
from pathlib import Path

import numpy as np

from mskbench.formulations.support.notices import notice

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
        """The cached reference of ``key``; None when there is none, and when the file there
        is not a whole, finite reference of that key (it is then computed again: one line
        says so)."""
        try:
            matches = sorted(self.directory.glob(f"*-{key[:16]}.npz")) if self.directory.is_dir() else []
        except OSError:
            return None
        for path in matches:
            try:
                ref = _read(path, key)
            except Exception as exc:  # noqa: BLE001 - a truncated zip raises zipfile.BadZipFile, ...
                notice(f"reference cache: {path} is damaged ({type(exc).__name__}: {str(exc)[:100]}); "
                       f"computing the reference again")
                continue
            if ref is not None:
                return ref
        return None

    def store(self, ref: CertifiedReference) -> Path | None:
        """Write ``ref`` (atomically); None, with one line saying so, when the directory
        cannot take it (read-only, full): the reference is used all the same."""
        path = self._path(ref.key, ref.name, ref.scenario)
        tmp = path.with_name(f"{path.stem}.{os.getpid()}.tmp.npz")
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
            np.savez_compressed(tmp, t=ref.t, x=ref.x, xdot=ref.xdot,
                                metadata=np.array(json.dumps(ref.metadata())))
            os.replace(tmp, path)
        except OSError as exc:
            try:
                tmp.unlink(missing_ok=True)
            except OSError:
                pass
            notice(f"reference cache: cannot write {path} ({exc.strerror or exc}); the reference is "
                   f"used but not cached")
            return None
        return path


def _read(path: Path, key: str) -> CertifiedReference | None:
    """The reference stored at ``path`` if it is ``key``'s (None: another key's); ValueError
    saying what is wrong when it is not a whole, finite reference."""
    with np.load(path, allow_pickle=False) as data:
        meta = json.loads(str(data["metadata"]))
        if not isinstance(meta, dict) or meta.get("key") != key:
            return None
        t, x, xdot = (np.array(data[k]) for k in ("t", "x", "xdot"))
    if t.ndim != 1 or t.size < 2 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise ValueError("its time grid is not finite and increasing")
    for name, a in (("states", x), ("state derivatives", xdot)):
        if a.ndim != 2 or a.shape[0] != t.size or a.shape[1] < 1:
            raise ValueError(f"its {name} have shape {a.shape}, not one row per grid point ({t.size})")
        if meta.get("success", True) and not np.all(np.isfinite(a)):
            raise ValueError(f"its {name} are not all finite")
    return CertifiedReference(
        name=meta["name"], scenario=meta["scenario"], t=t, x=x, xdot=xdot,
        angle_indices=tuple(meta["angle_indices"]), certified=meta["certified"],
        agreement_rad=meta["agreement_rad"], primary=meta["primary"], secondary=meta["secondary"],
        cpu_s=meta["cpu_s"], settings=ReferenceSettings(**meta["settings"]), message=meta["message"],
        key=key, from_cache=True, success=meta.get("success", True),
        agreement_by_kind=meta.get("agreement_by_kind") if isinstance(meta.get("agreement_by_kind"), dict) else {},
        coupling_give=meta.get("coupling_give") if isinstance(meta.get("coupling_give"), dict) else {})
