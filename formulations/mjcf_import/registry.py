"""The registry of imported MJCF models: ``mskbench import PATH`` records name -> file.

The registry is one JSON file, ``registry.json`` in mskbench's data directory
(:func:`formulations.support.cache.data_home`: ``$XDG_DATA_HOME/mskbench``, default
``~/.local/share/mskbench``), shared by every process: ``{"format": 1, "models": {name:
{"source", "options", "summary", "imported"}}}``. It records what the user did, so it is
not kept among the caches, which may be deleted. A registry in the old place
(``imports/registry.json`` under the cache root) is moved to the data directory the first
time the registry is read, with one line saying so. :mod:`formulations.catalog` reads it to
resolve a registered name like a built-in problem's and writes it when a model is
registered.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
from pathlib import Path

from ..support.cache import cache_root, check_data_home, data_home


def registry_path() -> Path:
    """Where the registry file is (it may not exist yet)."""
    return data_home() / "registry.json"


def legacy_registry_path() -> Path:
    """Where mskbench kept the registry before it moved to the data directory."""
    return cache_root() / "imports" / "registry.json"


def _migrate() -> None:
    """Move a registry from the cache (the old place) to the data directory, once."""
    old, new = legacy_registry_path(), registry_path()
    if new.exists() or not old.is_file():
        return
    try:
        check_data_home()
        tmp = new.with_suffix(f".tmp{os.getpid()}")
        shutil.copyfile(old, tmp)
        os.replace(tmp, new)
        old.unlink()
    except (OSError, ValueError) as exc:  # a read-only data directory: keep reading the old place
        print(f"mskbench: import registry: {old} could not be moved to {new} ({exc}); it is read where it is",
              file=sys.stderr)
        return
    print(f"mskbench: import registry: moved {old} to {new} (the registry is a record, not a cache)",
          file=sys.stderr)


def read_registry() -> dict:
    """name -> {"source", "options", "summary", "imported"} of every registered import;
    ValueError naming the file, what is wrong and the fix when it is not such a record."""
    _migrate()
    p = registry_path()
    if not p.exists() and legacy_registry_path().is_file():  # the move failed: read it where it is
        p = legacy_registry_path()
    try:
        doc = json.loads(p.read_text())
    except (FileNotFoundError, NotADirectoryError):
        return {}
    except (OSError, ValueError, RecursionError) as exc:
        raise ValueError(f"import registry {p} is damaged ({type(exc).__name__}: {str(exc)[:120]}); "
                         f"delete it and import the models again (`mskbench import PATH`)") from None
    fix = f"delete {p} (or that entry) and import the models again (`mskbench import PATH`)"
    if not isinstance(doc, dict) or not isinstance(doc.get("models", {}), dict):
        raise ValueError(f"import registry {p} is not a registry ({{\"models\": {{name: record}}}}); {fix}")
    models = doc.get("models", {})
    for name, entry in models.items():
        why = _bad_entry(name, entry)
        if why:
            raise ValueError(f"import registry {p}: entry {name!r} {why}; {fix}")
    return models


def _bad_entry(name, entry) -> str | None:
    """Why a registry entry is not a model record (None: it is one)."""
    if not isinstance(entry, dict):
        return f"is {type(entry).__name__} {str(entry)[:40]!r}, not a model record"
    if not isinstance(entry.get("source"), str) or not entry["source"]:
        return "has no source file"
    if not isinstance(entry.get("options"), dict):
        return "has no import options"
    if not isinstance(entry.get("summary", {}), dict):
        return "has a summary that is not a record"
    if not isinstance(name, str) or not name.isidentifier():
        return "is not a problem name"
    if entry.get("format", "mjcf") not in ("mjcf", "osim"):
        return f"has format {entry.get('format')!r}, not mjcf or osim"
    return None


def write_registry(models: dict) -> None:
    """Replace the registry's models (atomically: a reader sees the old file or the new)."""
    _migrate()
    check_data_home()
    p = registry_path()
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_suffix(f".tmp{os.getpid()}")
    tmp.write_text(json.dumps({"format": 1, "models": models}, indent=1, sort_keys=True))
    os.replace(tmp, p)


def problem_summary(problem) -> dict:
    """What ``mskbench list`` shows of an imported model (recorded when it is registered)."""
    fits = problem.path_fits
    worst = max(fits, key=lambda f: f.rms_moment_arm_mm)
    return {"n_dof": problem.n_dof, "n_muscles": problem.n_muscles, "n_states": problem.n_states,
            "tendon": getattr(problem.options, "tendon", None), "muscle": getattr(problem.options, "muscle", None),
            "preparation": list(problem.preparation), "warnings": list(getattr(problem, "warnings", ())),
            "scenarios": list(problem.scenarios),
            "moment_arm_rms_mm_median": float(sorted(f.rms_moment_arm_mm for f in fits)[len(fits) // 2]),
            "moment_arm_rms_mm_worst": float(worst.rms_moment_arm_mm), "worst_muscle": worst.muscle,
            "discontinuous_paths": [f.muscle for f in fits if f.discontinuous],
            "fits_over_thresholds": [f.muscle for f in fits if f.over_thresholds]}
