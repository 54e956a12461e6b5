"""The path fits of imported models on disk (the ``imports`` cache), keyed by the compiled
model itself (MuJoCo's binary model, which holds every included file and mesh) and the
options: a second import fits nothing, and a record that is not this model's finite fits is
fitted again."""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import asdict
from pathlib import Path

import numpy as np

from ..support.cache import cache_directory, check_cache_root
from ..support.notices import notice
from .fitting import PathFit
from .options import IMPORT_FORMAT, ImportOptions


def model_key(model, options: ImportOptions) -> str:
    import mujoco

    size = mujoco.mj_sizeModel(model)
    buf = np.zeros(size, dtype=np.uint8)
    mujoco.mj_saveModel(model, None, buf)
    h = hashlib.sha256(buf.tobytes())
    h.update(json.dumps(asdict(options), sort_keys=True).encode())
    h.update(f"format {IMPORT_FORMAT} mujoco {mujoco.__version__}".encode())
    return h.hexdigest()


def _fits_cache_path(key: str) -> Path:
    return cache_directory("imports") / f"{key[:24]}.json"


def load_fits(key: str):
    """The cached path fits of ``key``; None (refit) when absent, and also when the file is
    not such a record (then one line says so)."""
    p = _fits_cache_path(key)
    try:
        doc = json.loads(p.read_text())
    except (FileNotFoundError, NotADirectoryError):
        return None
    except (OSError, ValueError, RecursionError) as exc:
        notice(f"path-fit cache {p}: unreadable ({type(exc).__name__}); fitting again")
        return None
    try:
        if not isinstance(doc, dict) or doc.get("key") != key or not isinstance(doc.get("fits"), list):
            raise TypeError("not a record of this model's fits")
        fits = tuple(PathFit(**{k: tuple(map(tuple, v)) if k == "exponents" else
                                (tuple(v) if isinstance(v, list) else v) for k, v in f.items()})
                     for f in doc["fits"])
        if not fits or not all(np.all(np.isfinite(np.asarray(f.coefficients, float))) for f in fits):
            raise TypeError("no fits, or fits with coefficients that are not finite")
    except (TypeError, ValueError, AttributeError) as exc:
        notice(f"path-fit cache {p}: {exc}; fitting again")
        return None
    return fits


def store_fits(key: str, fits) -> None:
    check_cache_root()
    p = _fits_cache_path(key)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_suffix(f".tmp{os.getpid()}")
    tmp.write_text(json.dumps({"key": key, "fits": [asdict(f) for f in fits]}))
    os.replace(tmp, p)
