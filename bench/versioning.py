"""Per-case version hashes (as asv does): a case's definition plus the source of the code
that computes it. Comparisons only pair results with the same version, so an edited case,
integrator, problem or solver never compares with stale history.
"""

from __future__ import annotations

import hashlib
import inspect
import json
import sys
from functools import lru_cache


@lru_cache(maxsize=None)
def module_source_hash(module_name: str) -> str:
    """SHA-256 of a module's source (empty for modules without source)."""
    mod = sys.modules.get(module_name)
    if mod is None:
        __import__(module_name)
        mod = sys.modules[module_name]
    try:
        src = inspect.getsource(mod)
    except (OSError, TypeError):
        src = ""
    return hashlib.sha256(src.encode()).hexdigest()


#: Modules every case depends on.
COMMON = ("bench.runner", "bench.store", "formulations.forms", "formulations.skeleton",
          "formulations.muscles.degroote2016", "formulations.muscles.spagele", "formulations.problems.base",
          "formulations.scenario", "reference.certified")
IMPORT = ("formulations.mjcf_import", "formulations.skeleton3d", "formulations.coupled",
          "formulations.scenarios", "formulations.equilibrium", "formulations.problems.chain",
          "formulations.problems.imported")
COLLOCATION = ("formulations.collocation.problem", "formulations.collocation.schemes",
               "formulations.collocation.transcribe", "formulations.collocation.costate",
               "formulations.redundancy.problem", "formulations.redundancy.data")


def version_hash(definition, modules=()) -> str:
    """16 hex digits identifying a case: ``definition`` (a repr-able object) and the source
    of ``modules`` (module names) and of :data:`COMMON`."""
    h = hashlib.sha256(json.dumps(repr(definition)).encode())
    for name in sorted(set(COMMON) | set(modules)):
        h.update(name.encode())
        h.update(module_source_hash(name).encode())
    return h.hexdigest()[:16]


def method_source_hash(cls, backend: str | None) -> str:
    """SHA-256 of what a method's results depend on: its own class and its family's
    classes (the MRO within bench.methods, not the whole module, so adding a method leaves
    the others' versions alone), the step contract and simulation driver, and on the
    compiled backend the C step loops and kernel code generation."""
    h = hashlib.sha256()
    for klass in cls.__mro__:
        if klass.__module__.startswith("bench.methods"):
            try:
                h.update(inspect.getsource(klass).encode())
            except (OSError, TypeError):
                pass
    for name in ("bench.methods.base", "bench.methods.simulate", "bench.methods.newton"):
        h.update(module_source_hash(name).encode())
    if backend == "compiled":
        from pathlib import Path

        here = Path(__file__).resolve().parent
        for path in (here / "methods" / "driver.c", here / "methods" / "mujoco_loop.c",
                     here.parent / "formulations" / "msk_kernel.h",
                     here.parent / "formulations" / "mujoco_callbacks.c"):
            h.update(path.read_bytes())
        for name in ("bench.methods.compiled", "formulations.kernels", "formulations.ccompile"):
            h.update(module_source_hash(name).encode())
    return h.hexdigest()


def sweep_version(sweep) -> str:
    """Version of every case of a step-size sweep: the sweep (backend included), its
    problem's module, its method's own source (:func:`method_source_hash`) and the form
    builders."""
    from formulations.problems import PROBLEMS, get_problem, is_imported

    from .methods import METHODS

    cls = METHODS[sweep.method]
    definition = (sweep, method_source_hash(cls, getattr(sweep, "backend", None)))
    if is_imported(sweep.problem):
        # An imported model: the import code and the compiled model itself (its key hashes
        # MuJoCo's binary model with every included file, and the import options).
        extra = list(IMPORT)
        definition += (get_problem(sweep.problem).model_key,)
        if sweep.form == "mujoco":
            extra += ["formulations.mujoco_mjcf"]
    else:
        extra = [PROBLEMS[sweep.problem].__module__]
        if sweep.form == "mujoco":
            extra += ["formulations.mujoco_form", "formulations.mjcf"]
    return version_hash(definition, extra)


def study_version(study) -> str:
    """Version of a study's cases: its definition, its own module and the collocation code."""
    return version_hash(study, (type(study).__module__,) + COLLOCATION)
