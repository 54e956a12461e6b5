"""The registry of imported MJCF models: ``mskbench import PATH`` records name -> file.

The registry is one JSON file, ``imports/registry.json`` beside the kernel cache
(``MSKBENCH_CACHE``), shared by every process: ``{"format": 1, "models": {name: {"source",
"options", "summary", "imported"}}}``. :mod:`formulations.catalog` reads it to resolve a
registered name like a built-in problem's and writes it when a model is registered.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from .ccompile import cache_directory, check_cache_root


def registry_path() -> Path:
    """Where the registry file is (it may not exist yet)."""
    return cache_directory().parent / "imports" / "registry.json"


def read_registry() -> dict:
    """name -> {"source", "options", "summary", "imported"} of every registered import;
    ValueError naming the file, what is wrong and the fix when it is not such a record."""
    p = registry_path()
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
    return None


def write_registry(models: dict) -> None:
    """Replace the registry's models (atomically: a reader sees the old file or the new)."""
    check_cache_root()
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
            "tendon": problem.options.tendon, "muscle": problem.options.muscle,
            "preparation": list(problem.preparation), "warnings": list(getattr(problem, "warnings", ())),
            "scenarios": list(problem.scenarios),
            "moment_arm_rms_mm_median": float(sorted(f.rms_moment_arm_mm for f in fits)[len(fits) // 2]),
            "moment_arm_rms_mm_worst": float(worst.rms_moment_arm_mm), "worst_muscle": worst.muscle,
            "discontinuous_paths": [f.muscle for f in fits if f.discontinuous],
            "fits_over_thresholds": [f.muscle for f in fits if f.over_thresholds]}
