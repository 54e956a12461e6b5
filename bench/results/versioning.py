"""Per-case versions and components: what a case *is*, apart from the code that computes it.

asv versions a benchmark by its own definition and tracks the code it measures by commit;
so does mskbench. A fixed-step case's **version** is its definition only
(:func:`sweep_version`): the problem's identity and the scenario, form and variant, the
method's name, the step grid, the backend asked for, the reference settings and the
definitions of the metrics (:data:`DEFINITIONS`, bumped when what a metric measures
changes). Two runs with the same version are compared and judged: a slower method, a
less accurate kernel or a harness edit that costs time is a regression. A changed
definition is ``redefined`` (listed, not judged).

What a case ran is recorded beside it (:func:`sweep_components`): a hash per source file
of the code under test (the method's classes, the step contract, the compiled drivers and
kernel generation, the forms, the muscles, the harness, the problem's module or imported
model file and its compiled model), so a verdict can name what changed between the two
runs ("bench/methods/driver.c changed"). Run-level facts (commit, uncommitted diff,
dependency and compiler versions) are in the run's ``versions``.

A study's version is its parameters and its own code (:func:`study_version`: its class and
the functions of its module it uses): a study's definition is its code; the collocation,
solvers and forms it calls are code under test and judged.
A study class with a ``version`` attribute (a string) uses it instead of its own source,
as asv's ``version`` does.
"""

from __future__ import annotations

import ast
import hashlib
import inspect
import json
import re
import sys
import textwrap
from functools import lru_cache
from pathlib import Path

from mskbench.formulations.catalog import DATA_PROBLEMS, NIGHTLY_PROBLEMS, PROBLEMS, get_problem, is_imported
from mskbench.reference.certified import ReferenceSettings

from ..methods import METHODS

#: The bench package's directory (the C sources of the compiled backend are hashed from it).
BENCH = Path(__file__).resolve().parents[1]


def definition_text(source: str) -> str:
    """What a piece of Python source *defines*: its syntax tree with docstrings dropped, so
    that comments, docstrings, blank lines and line breaks are not part of a definition
    (a comment in a problem module redefines none of its cases). Source that does not
    parse (a fragment) is returned as it is."""
    try:
        tree = ast.parse(textwrap.dedent(source))
    except SyntaxError:
        return source
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if (isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))
                and body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant)
                and isinstance(body[0].value.value, str)):
            node.body = body[1:] or [ast.Pass()]
    return ast.dump(tree, annotate_fields=False, include_attributes=False)


@lru_cache(maxsize=None)
def module_source_hash(module_name: str) -> str:
    """SHA-256 of what a module defines (:func:`definition_text` of its source; empty for
    modules without source)."""
    mod = sys.modules.get(module_name)
    if mod is None:
        __import__(module_name)
        mod = sys.modules[module_name]
    try:
        src = inspect.getsource(mod)
    except (OSError, TypeError):
        src = ""
    return hashlib.sha256(definition_text(src).encode()).hexdigest()


#: Modules every case depends on (the store is not one: it records, it computes nothing).
COMMON = ("mskbench.bench.sweeps.case", "mskbench.bench.sweeps.execute", "mskbench.bench.sweeps.references", "mskbench.bench.sweeps.summary",
          "mskbench.formulations.forms.builders", "mskbench.formulations.skeletons.planar", "mskbench.formulations.muscles.degroote2016",
          "mskbench.formulations.muscles.spagele", "mskbench.formulations.model.problem", "mskbench.formulations.model.scenario", "mskbench.reference.certified")
IMPORT = ("mskbench.formulations.mjcf_import.importer", "mskbench.formulations.muscles.mujoco_muscle", "mskbench.formulations.skeletons.tree",
          "mskbench.formulations.skeletons.coupled",
          "mskbench.formulations.forms.default_scenarios", "mskbench.formulations.forms.equilibrium", "mskbench.formulations.problems.chain",
          "mskbench.formulations.catalog")


def code_hash(obj) -> str:
    """SHA-256 of what ``obj``'s source defines (a class or function; :func:`definition_text`)
    and, transitively, of the module-level functions and classes of its module that it
    names; ``obj.version`` instead, where set (asv's override)."""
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
        h.update(definition_text(src).encode())
        for name in sorted(set(re.findall(r"[A-Za-z_][A-Za-z0-9_]*", src))):
            ref = getattr(mod, name, None)
            if (inspect.isfunction(ref) or inspect.isclass(ref)) and getattr(ref, "__module__", None) == obj.__module__:
                todo.append(ref)
    return h.hexdigest()


#: The definitions of the fixed-step metrics (what ``rms_error_deg``, ``stable`` and the
#: step targets measure); bump to redefine every fixed-step case. 2: rotations and
#: translations apart (deg, mm), every variant judged on its own integration error (issue 28).
DEFINITIONS = 2


def _problem_module(name: str) -> str:
    return (PROBLEMS.get(name) or NIGHTLY_PROBLEMS.get(name) or DATA_PROBLEMS[name]).__module__


def sweep_version(sweep) -> str:
    """Version of every case of a step-size sweep: its definition only (module docstring).
    A built-in problem's identity is its name and what its module defines (its parameters
    and equations are written there; comments and docstrings are not part of it:
    :func:`definition_text`); an imported model's is its name (its file, when edited, is code under
    test: :func:`sweep_components` names it)."""
    identity = (sweep.problem,) if is_imported(sweep.problem) else (
        sweep.problem, module_source_hash(_problem_module(sweep.problem)))
    definition = (identity, sweep.scenario, sweep.form, sweep.variant, sweep.method, tuple(sweep.steps),
                  sweep.backend, sweep.repeats, repr(ReferenceSettings()), f"definitions {DEFINITIONS}")
    return hashlib.sha256(json.dumps(repr(definition)).encode()).hexdigest()[:16]


def definition_version(*parts) -> str:
    """16 hex digits of a definition given as ``parts`` (repr-able) and :data:`DEFINITIONS`:
    no source code in it (rows that record facts, such as an import's path-fit errors or
    a sweep that could not run)."""
    return hashlib.sha256(json.dumps(repr((parts, f"definitions {DEFINITIONS}"))).encode()).hexdigest()[:16]


def _file_of(module_name: str) -> Path | None:
    mod = sys.modules.get(module_name)
    if mod is None:
        __import__(module_name)
        mod = sys.modules[module_name]
    f = getattr(mod, "__file__", None)
    return Path(f) if f else None


def _relative(path: Path) -> str:
    try:
        return str(path.resolve().relative_to(BENCH.parent))
    except ValueError:
        return str(path)


@lru_cache(maxsize=None)
def _file_hash(path: str) -> str:
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:12]
    except OSError:
        return "missing"


#: The harness every case runs through (code under test: its cost is in every timing).
HARNESS = ("mskbench.bench.harness.engine", "mskbench.bench.harness.executor", "mskbench.bench.sweeps.execute", "mskbench.bench.sweeps.references",
           "mskbench.bench.sweeps.summary", "mskbench.bench.sweeps.case", "mskbench.bench.sweeps.calibration")
#: C sources of the compiled backend.
C_SOURCES = ("bench/methods/driver.c", "bench/methods/mujoco_loop.c", "bench/sweeps/calibration.c",
             "formulations/kernels/msk_kernel.h",
             "formulations/mujoco/mujoco_callbacks.c", "formulations/mujoco/mujoco_tendon_callbacks.c")


def sweep_components(sweep) -> dict:
    """{file (relative to the checkout) or ``model:<name>``: short SHA-256} of the code a
    sweep's cases ran (module docstring); the compare names the entries that differ."""
    cls = METHODS[sweep.method]
    modules = {k.__module__ for k in cls.__mro__ if k.__module__.startswith("mskbench.bench.methods")}
    modules |= {"mskbench.bench.methods.base", "mskbench.bench.methods.simulate", "mskbench.bench.methods.lu", "mskbench.bench.methods.newton",
                "mskbench.bench.methods.linear_solver", *COMMON, *HARNESS}
    files = []
    if sweep.backend != "vm":
        modules |= {"mskbench.bench.methods.compiled", "mskbench.formulations.kernels.library", "mskbench.formulations.kernels.compiler"}
        files += [BENCH.parent / f for f in C_SOURCES]
    out = {}
    if is_imported(sweep.problem):
        modules |= set(IMPORT)
        problem = get_problem(sweep.problem)
        out[f"model:{sweep.problem}"] = problem.model_key[:12]
        files.append(Path(problem.source))
        if sweep.form == "mujoco":
            modules.add("mskbench.formulations.mujoco.imported")
    else:
        modules.add(_problem_module(sweep.problem))
        if sweep.problem in DATA_PROBLEMS:  # its own readers and its data files are under test
            mod = sys.modules[_problem_module(sweep.problem)]
            modules |= set(mod.COMPONENTS)
            files += [Path(f) for f in mod.data_files()]
        if sweep.form == "mujoco":
            modules |= {"mskbench.formulations.mujoco.builtin", "mskbench.formulations.mujoco.mjcf"}
    files += [f for f in (_file_of(m) for m in sorted(modules)) if f is not None]
    for f in files:
        out[_relative(f)] = _file_hash(str(f))
    return dict(sorted(out.items()))


def study_version(study) -> str:
    """Version of a study's cases: its definition (its parameters) and its own code, the
    class and the functions and classes of its module it uses (:func:`code_hash`): a
    study's definition is its code. The solvers it calls (collocation, IPOPT, the
    forms) are code under test: their changes are judged, not redefinitions."""
    return definition_version(repr(study), code_hash(type(study)))


#: The packages whose modules a study's components follow (the code under test a study
#: runs: collocation, the OCPs, forms, muscles, kernels, references, the methods).
STUDY_CODE = ("mskbench.formulations", "mskbench.reference", "mskbench.bench.methods", "mskbench.bench.studies",
              "mskbench.bench.sweeps")


def _imported_modules(module_name: str) -> set:
    """``module_name`` and, transitively, the modules of :data:`STUDY_CODE` its globals
    come from (modules imported, or functions and classes imported from them)."""
    seen, todo = set(), [module_name]
    while todo:
        name = todo.pop()
        if name in seen or name not in sys.modules:
            continue
        seen.add(name)
        for value in vars(sys.modules[name]).values():
            ref = value.__name__ if inspect.ismodule(value) else getattr(value, "__module__", None)
            if isinstance(ref, str) and ref.startswith(STUDY_CODE) and ref not in seen:
                todo.append(ref)
    return seen


def study_components(study) -> dict:
    """{file (relative to the checkout): short SHA-256} of the code a study runs (its module
    and the project's modules it uses, transitively, and the C sources of the compiled
    backend), so that a study's regression names the file that changed, as a sweep's
    does (:func:`sweep_components`)."""
    files = [f for f in (_file_of(m) for m in sorted(_imported_modules(type(study).__module__))) if f is not None]
    files += [BENCH.parent / f for f in C_SOURCES]
    return dict(sorted((_relative(f), _file_hash(str(f))) for f in files))
