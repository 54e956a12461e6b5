"""The catalog: every problem by name, and its forms built once per process.

It sits above the definitions (:mod:`formulations.problems`) and the builders
(:mod:`formulations.forms.builders`, :mod:`formulations.mujoco.builtin`,
:mod:`formulations.mujoco.imported`, :mod:`formulations.mjcf_import.importer`), which never import it.
Names it resolves (:func:`get_problem`), in this order:

- the built-in problems, :data:`PROBLEMS` (name -> ``build()``; the quick and nightly
  suites run every one of them) and :data:`NIGHTLY_PROBLEMS` (the nightly suite's only);
- the chain family, ``chain_n<N>_m<M>[_rigid]`` of any size (:mod:`~formulations.problems.chain`);
- MyoSuite's models (:data:`~formulations.problems.myosuite.MYOSUITE`; they need ``--data``
  and raise :class:`~formulations.support.external.DataUnavailable` without it);
- the user's imported MJCF models, registered by ``mskbench import PATH``
  (:func:`register_mjcf`, kept in :mod:`formulations.mjcf_import.registry`).

Forms by name (:data:`FORMS`): ``explicit``, ``implicit`` and ``mujoco`` (variants
``matched`` and ``native``); :func:`cached_form` builds each (problem, form, variant)
once per process, the MuJoCo form of a built-in problem mirroring its cached explicit form.
"""

from __future__ import annotations

import os
import re
import time
from dataclasses import asdict, replace
from functools import lru_cache
from pathlib import Path

from .support.external import DATA_ENV, DataUnavailable
from .forms.builders import build_explicit, build_implicit
from .mjcf_import.registry import problem_summary, read_registry, registry_path, write_registry
from .mjcf_import.options import ImportOptions, MJCFImportError
from .mjcf_import.naming import identifier, name_problem
from .mjcf_import.importer import import_mjcf
from .osim_import.importer import OsimImportedProblem, OsimImportError, OsimImportOptions, import_osim
from .mujoco.base import VARIANTS
from .mujoco.builtin import build_mujoco
from .mujoco.imported import build_mjcf_mujoco
from .model.problem import Problem
from .problems import chain, das3, gait2d, kick, kick_compliant, single_mtu, stiff_arm
from .problems.myosuite import MYOSUITE, myosuite_model
from .model.scenario import split_constant
from .forms.default_scenarios import DURATIONS, with_default_scenarios

class FormUnavailable(ValueError):
    """A form that is not built for a problem (named, with why): a recorded result, not a crash."""


#: Built-in problems by name (a new problem: its module in formulations/problems/ and one
#: line here).
PROBLEMS = {
    "kick": kick.build,
    "kick_compliant": kick_compliant.build,
    "single_mtu": single_mtu.build,
    "stiff_arm": stiff_arm.build,
    "chain_n4_m2": lambda: chain.chain_model(4, 2),
}

#: Built-in problems the quick suite leaves to the nightly one: their certified references
#: take minutes (gait2d's landing: scipy's Radau 172 s, CVODES 3.3 s, measured). Resolved
#: like :data:`PROBLEMS`.
NIGHTLY_PROBLEMS = {
    "gait2d": gait2d.build,
}

#: Built-in problems read from ``--data`` (``$MSKBENCH_DATA``): name -> build(data_dir);
#: without the data they raise :class:`DataUnavailable` (recorded as skipped).
DATA_PROBLEMS = {"das3": das3.build, "das3_2019": das3.build_2019, "das3_osim": das3.build_osim}

_CHAIN = re.compile(r"chain_n(\d+)_m(\d+)(_rigid)?$")


def is_problem(name: str) -> bool:
    """A built-in problem, a member of the ``chain`` family, a MyoSuite model or a registered import."""
    return (name in PROBLEMS or name in NIGHTLY_PROBLEMS or name in DATA_PROBLEMS or bool(_CHAIN.match(name))
            or name in MYOSUITE or name in registry())


def is_imported(name: str) -> bool:
    """A problem imported from MJCF (chain family, MyoSuite, registry): its scenarios are the
    defaults of :mod:`formulations.forms.default_scenarios`, known without loading it."""
    return bool(_CHAIN.match(name)) or name in MYOSUITE or (
        name not in PROBLEMS and name not in NIGHTLY_PROBLEMS and name in registry())


def default_scenario(name: str) -> str:
    """The scenario a problem runs when none is named."""
    if name in DATA_PROBLEMS:
        return next(iter(_data_module(name).SCENARIOS))
    return "ramp" if is_imported(name) else next(iter(get_problem(name).scenarios))


def _data_module(name: str):
    import sys

    return sys.modules[DATA_PROBLEMS[name].__module__]


def scenario_duration(name: str, scenario: str | None) -> float:
    """Duration (s) of ``scenario`` of problem ``name``; imported models are not loaded."""
    if is_imported(name):
        sc, _ = split_constant(scenario or "ramp")
        if sc not in DURATIONS:
            raise ValueError(f"problem {name!r} has scenarios {', '.join(DURATIONS)}, not {scenario!r}")
        return DURATIONS[sc]
    if name in DATA_PROBLEMS:  # known without reading the data (a run without them records skips)
        table = _data_module(name).SCENARIOS
        sc, _ = split_constant(scenario or default_scenario(name))
        if sc not in table:
            raise ValueError(f"problem {name!r} has scenarios {', '.join(table)}, not {scenario!r}")
        return table[sc]
    return get_problem(name).scenario(scenario).duration


def describe(name: str) -> dict:
    """A built-in problem's sizes, scenarios and description (``n_dof``, ``n_muscles``,
    ``n_states``, ``scenarios``, ``description``) without writing anything: a member of the
    chain family is described, not built."""
    m = _CHAIN.match(name)
    if m and (name in PROBLEMS or name not in registry()):
        return chain.chain_summary(int(m.group(1)), int(m.group(2)), "rigid" if m.group(3) else "compliant")
    p = get_problem(name)
    return {"n_dof": p.n_dof, "n_muscles": p.n_muscles, "n_states": p.n_states,
            "scenarios": tuple(p.scenarios), "description": p.description}


def problem_names() -> list:
    """Every name :func:`get_problem` accepts, but the chain family's (listed as a pattern)."""
    return [*PROBLEMS, *NIGHTLY_PROBLEMS, *DATA_PROBLEMS, *MYOSUITE, *registry()]


def get_problem(name: str) -> Problem:
    """A problem by name; unknown names are rejected with the valid ones (see module docstring)."""
    if name in PROBLEMS or name in NIGHTLY_PROBLEMS:
        return _builtin(name)
    m = _CHAIN.match(name)
    if m:
        return chain.chain_model(int(m.group(1)), int(m.group(2)), "rigid" if m.group(3) else "compliant")
    if name in MYOSUITE:
        return myosuite_model(name, os.environ.get(DATA_ENV))
    if name in DATA_PROBLEMS:
        return _data_problem(name, os.environ.get(DATA_ENV))
    if name in registry():
        return _registered(name)
    raise ValueError(f"unknown problem {name!r}; valid problems: {', '.join(problem_names())} "
                     f"(and chain_n<N>_m<M> of any size; import an MJCF model with `mskbench import PATH`)")


@lru_cache(maxsize=None)
def _builtin(name: str) -> Problem:
    return {**PROBLEMS, **NIGHTLY_PROBLEMS}[name]()


@lru_cache(maxsize=None)
def _data_problem(name: str, data_dir: str | None) -> Problem:
    return DATA_PROBLEMS[name](data_dir)


# -- the user's imported models --------------------------------------------------------------
def registry() -> dict:
    """name -> {"source", "options", "summary", "imported"} of every registered import."""
    return read_registry()


#: The importers a registry entry can name (its ``format``; MJCF when it names none):
#: (options class, import function, error class).
IMPORTERS = {"mjcf": (ImportOptions, import_mjcf, MJCFImportError),
             "osim": (OsimImportOptions, import_osim, OsimImportError)}


def _register(fmt: str, path: str, name: str | None, options, **kw):
    """Import ``path`` with the ``fmt`` importer (fits cached), give it the default scenarios and
    register it as ``name``. A name that is a built-in problem's is refused; registering a
    name again replaces its entry."""
    cls, build, error = IMPORTERS[fmt]
    options = options or cls()
    name = name or identifier(Path(path).stem)
    why = name_problem(name)
    if why:
        raise error(f"name {name!r} {why} (--name)")
    if name in PROBLEMS or name in NIGHTLY_PROBLEMS or name in DATA_PROBLEMS or _CHAIN.match(name) or name in MYOSUITE:
        raise error(f"name {name!r} is taken by a built-in problem; choose another (--name)")
    problem = with_default_scenarios(build(path, options, name=name, **kw))
    models = registry()
    models[name] = {"source": problem.source, "options": asdict(options), "summary": problem_summary(problem),
                    "imported": time.strftime("%Y-%m-%d %H:%M:%S"), **({"format": fmt} if fmt != "mjcf" else {})}
    write_registry(models)
    _registered.cache_clear()
    return problem


def register_mjcf(path: str, name: str | None = None, options: ImportOptions | None = None):
    """Import the MJCF model ``path`` and register it as ``name`` (:func:`_register`). Returns
    the problem."""
    return _register("mjcf", path, name, options)


def register_osim(path: str, name: str | None = None, options: OsimImportOptions | None = None,
                  workers: int | None = None):
    """Import the OpenSim model ``path`` (:func:`~formulations.osim_import.importer.import_osim`)
    and register it as ``name``, as :func:`register_mjcf` does an MJCF model."""
    return _register("osim", path, name, options, workers=workers)


@lru_cache(maxsize=None)
def _registered(name: str):
    entry = registry()[name]
    if not os.path.isfile(entry["source"]):
        raise DataUnavailable(f"imported model {name!r}: its file {entry['source']} is gone; import "
                              f"it again from where it is now (`mskbench import PATH --name {name}`)")
    cls, build, _ = IMPORTERS[entry.get("format", "mjcf")]
    try:
        options = cls(**entry["options"])
    except (TypeError, ValueError) as exc:
        raise ValueError(f"import registry {registry_path()}: entry {name!r} has import options this "
                         f"mskbench does not take ({exc}); import the model again (`mskbench import "
                         f"{entry['source']} --name {name}`)") from None
    return with_default_scenarios(build(entry["source"], options, name=name))


# -- forms -----------------------------------------------------------------------------------
def form_unavailable(problem: Problem, form: str) -> str | None:
    """Why ``form`` of ``problem`` is not built (None: it is): the MuJoCo form of an OpenSim
    import with couplings or held coordinates (OpenSim's functions, splines among them, and
    the held coordinates' constants, which MuJoCo would hold only by soft joint equalities of
    quartic polynomials; not built)."""
    if form == "mujoco" and isinstance(problem, OsimImportedProblem) and problem.coupled.couplings:
        which = [c.dependent for c in problem.coupled.couplings]
        return (f"problem {problem.name!r} is an OpenSim model ({Path(problem.source).name}) with coordinates coupled "
                f"or held ({', '.join(which[:6])}{' ...' if len(which) > 6 else ''}): its MuJoCo form is not built "
                f"(MuJoCo would hold them only by soft joint equalities of quartic polynomials); its explicit and "
                f"implicit forms are")
    return None


def _mujoco(problem: Problem, variant: str = "matched", explicit=None):
    """The MuJoCo form: an imported MJCF problem's own model, or a built-in problem's MJCF."""
    why = form_unavailable(problem, "mujoco")
    if why:
        raise FormUnavailable(why)
    if getattr(problem, "tendon_ids", None):
        return build_mjcf_mujoco(problem, variant)
    if isinstance(problem, OsimImportedProblem):  # no couplings (above): its tree as it stands
        problem = replace(problem, skeleton=problem.coupled.tree)
    return build_mujoco(problem, variant, explicit=explicit)


#: Forms by name. ``mujoco`` has the variants of :data:`~formulations.mujoco.base.VARIANTS`.
FORMS = {
    "explicit": build_explicit,
    "implicit": build_implicit,
    "mujoco": _mujoco,
}


def build_form(problem: Problem, form: str, variant: str | None = None):
    """Build ``form`` ('explicit', 'implicit' or 'mujoco' [variant]) of ``problem``."""
    if form not in FORMS:
        raise ValueError(f"unknown form {form!r}; valid forms: {', '.join(FORMS)}")
    if variant is not None:
        if form != "mujoco":
            raise ValueError(f"form {form!r} has no variants (only 'mujoco' has: {', '.join(VARIANTS)})")
        return FORMS[form](problem, variant)
    return FORMS[form](problem)


@lru_cache(maxsize=None)
def cached_form(problem_name: str, form: str, variant: str | None = None):
    """The form of a problem by name, built once per process (the MuJoCo form mirrors the
    cached explicit form)."""
    problem = get_problem(problem_name)
    if form == "mujoco":
        return _mujoco(problem, variant or "matched", explicit=cached_form(problem_name, "explicit"))
    return build_form(problem, form, variant)
