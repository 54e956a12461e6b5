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

from .ccompile import cache_directory


def registry_path() -> Path:
    """Where the registry file is (it may not exist yet)."""
    return cache_directory().parent / "imports" / "registry.json"


def read_registry() -> dict:
    """name -> {"source", "options", "summary", "imported"} of every registered import."""
    p = registry_path()
    try:
        doc = json.loads(p.read_text())
    except FileNotFoundError:
        return {}
    except (OSError, ValueError) as exc:
        raise ValueError(f"import registry {p} is damaged ({exc}); delete it and import the models "
                         f"again (`mskbench import PATH`)") from None
    return doc.get("models", {}) if isinstance(doc, dict) else {}


def write_registry(models: dict) -> None:
    """Replace the registry's models (atomically: a reader sees the old file or the new)."""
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
            "tendon": problem.options.tendon, "preparation": list(problem.preparation),
            "scenarios": list(problem.scenarios),
            "moment_arm_rms_mm_median": float(sorted(f.rms_moment_arm_mm for f in fits)[len(fits) // 2]),
            "moment_arm_rms_mm_worst": float(worst.rms_moment_arm_mm), "worst_muscle": worst.muscle,
            "discontinuous_paths": [f.muscle for f in fits if f.discontinuous]}
