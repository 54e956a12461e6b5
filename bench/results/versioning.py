"""Per-case version hashes (as asv does): a case's definition plus the source of the code
that computes it. Comparisons only pair results with the same version, so an edited case,
integrator, problem or solver never compares with stale history, while adding a method,
problem or study leaves every other case's version (and so its history) alone:

- a fixed-step sweep hashes its method's own classes (:func:`method_source_hash`), its
  problem's module (one per built-in problem) and the shared code every sweep runs
  (:data:`COMMON`, the step contract, the compiled drivers);
- a study hashes its class and the functions and classes of its module that the class
  refers to, transitively (:func:`code_hash`), plus the collocation code;
- a method or study class with a ``version`` attribute (a string) uses it instead of its
  own source, as asv's ``version`` does: set it to keep history across an edit that does
  not change results (a comment, a rename), or to start it afresh.
"""

from __future__ import annotations

import hashlib
import inspect
import json
import re
import sys
from functools import lru_cache
from pathlib import Path

from formulations.catalog import PROBLEMS, get_problem, is_imported

from ..methods import METHODS

#: The bench package's directory (the C sources of the compiled backend are hashed from it).
BENCH = Path(__file__).resolve().parents[1]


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


#: Modules every case depends on (the store is not one: it records, it computes nothing).
COMMON = ("bench.sweeps.case", "bench.sweeps.execute", "bench.sweeps.references", "bench.sweeps.summary",
          "formulations.forms", "formulations.skeleton", "formulations.muscles.degroote2016",
          "formulations.muscles.spagele", "formulations.problem", "formulations.scenario", "reference.certified")
IMPORT = ("formulations.mjcf_import", "formulations.skeleton3d", "formulations.coupled",
          "formulations.scenarios", "formulations.equilibrium", "formulations.problems.chain",
          "formulations.catalog")
COLLOCATION = ("formulations.collocation.problem", "formulations.collocation.schemes",
               "formulations.collocation.transcribe", "formulations.collocation.costate",
               "formulations.redundancy.problem", "formulations.redundancy.data")


def code_hash(obj) -> str:
    """SHA-256 of ``obj``'s source (a class or function) and, transitively, of the
    module-level functions and classes of its module that it names; ``obj.version``
    instead, where set (asv's override)."""
    override = getattr(obj, "version", None)
    if isinstance(override, str):
        return hashlib.sha256(f"version={override}".encode()).hexdigest()
    mod = sys.modules.get(obj.__module__)
    h = hashlib.sha256()
    seen, todo = set(), [obj]
    while todo:
        item = todo.pop()
        if id(item) in seen:
            continue
        seen.add(id(item))
        try:
            src = inspect.getsource(item)
        except (OSError, TypeError):
            continue
        h.update(src.encode())
        for name in sorted(set(re.findall(r"[A-Za-z_][A-Za-z0-9_]*", src))):
            ref = getattr(mod, name, None)
            if (inspect.isfunction(ref) or inspect.isclass(ref)) and getattr(ref, "__module__", None) == obj.__module__:
                todo.append(ref)
    return h.hexdigest()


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
    if isinstance(getattr(cls, "version", None), str):  # asv's override
        h.update(f"version={cls.version}".encode())
    for klass in () if isinstance(getattr(cls, "version", None), str) else cls.__mro__:
        if klass is cls or klass.__module__.startswith("bench.methods"):
            try:
                h.update(inspect.getsource(klass).encode())
            except (OSError, TypeError):
                pass
    for name in ("bench.methods.base", "bench.methods.simulate", "bench.methods.lu", "bench.methods.newton",
                 "bench.methods.linear_solver"):
        h.update(module_source_hash(name).encode())
    if backend == "compiled":
        for path in (BENCH / "methods" / "driver.c", BENCH / "methods" / "mujoco_loop.c",
                     BENCH.parent / "formulations" / "msk_kernel.h",
                     BENCH.parent / "formulations" / "mujoco_callbacks.c"):
            h.update(path.read_bytes())
        for name in ("bench.methods.compiled", "formulations.kernels", "formulations.ccompile"):
            h.update(module_source_hash(name).encode())
    return h.hexdigest()


def sweep_version(sweep) -> str:
    """Version of every case of a step-size sweep: the sweep (backend included), its
    problem's module, its method's own source (:func:`method_source_hash`) and the form
    builders."""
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
    """Version of a study's cases: its definition, its class and the code of its module it
    uses (:func:`code_hash`), and the collocation code."""
    return version_hash((study, code_hash(type(study))), COLLOCATION)
