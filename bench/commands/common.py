"""What the commands share: checks of command-line values (each a one-line
:class:`~bench.harness.options.UsageError` naming the argument), the output directory,
opening a stored run, resolving ``--problem``."""

from __future__ import annotations

import math
import os
import tempfile
import time
from pathlib import Path

from mskbench.formulations.support.cache import CacheUnavailable, check_cache_root, check_data_home
from mskbench.formulations.catalog import get_problem, is_problem, problem_names, register_mjcf, register_osim, registry
from mskbench.formulations.support.external import DATA_ENV
from mskbench.formulations.mjcf_import.options import ImportOptions, MJCFImportError, MUSCLE_MODELS
from mskbench.formulations.mjcf_import.naming import identifier
from mskbench.formulations.osim_import.importer import OsimImportError, OsimImportOptions
from mskbench.formulations.forms.default_scenarios import ScenarioError

from ..harness.options import UsageError
from ..methods import BACKENDS, check_backend, default_backend
from ..results.store import ResultsStore, check_store

#: Where results go unless ``--out`` says otherwise.
DEFAULT_OUT = "mskbench-results"

__all__ = ["DEFAULT_OUT", "UsageError", "machine_option", "apply_machine", "choice", "positive", "positive_int", "unit_interval", "backend",
           "prepare_out", "check_cache", "check_out_store", "open_run", "problem_arg", "import_model", "import_options",
           "reuse_or_import", "log"]


def log(*args) -> None:
    print(*args, flush=True)  # progress must reach a redirected log as it happens


def machine_option(parser) -> None:
    """``--machine NAME``: the name this machine's runs are stored under (asv's
    ``--machine``)."""
    parser.add_argument("--machine", help="the name of this machine in the store (default: $MSKBENCH_MACHINE; "
                                          "without one, machines are matched by CPU, cores and memory)")


def apply_machine(args) -> None:
    """Give ``--machine`` to this process and its workers (as ``$MSKBENCH_MACHINE``)."""
    name = getattr(args, "machine", None)
    if name is None:
        return
    if not name.isprintable() or "|" in name or len(name) > 100:
        raise UsageError(f"--machine {name!r}: a machine name is up to 100 printable characters without '|'")
    os.environ["MSKBENCH_MACHINE"] = name


def choice(arg: str, value: str, valid) -> str:
    if value not in valid:
        raise UsageError(f"{arg} {value!r} is not known; valid: {', '.join(valid)}")
    return value


def positive(arg: str, text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise UsageError(f"{arg} must be a number, got {text!r}") from None
    if not math.isfinite(v) or v <= 0:
        raise UsageError(f"{arg} must be a finite number > 0, got {text!r}")
    return v


def positive_int(arg: str, text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise UsageError(f"{arg} must be a whole number, got {text!r}") from None
    if v <= 0:
        raise UsageError(f"{arg} must be > 0, got {text!r}")
    return v


def unit_interval(arg: str, text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise UsageError(f"{arg} must be a number in [0, 1], got {text!r}") from None
    if not (0.0 <= v <= 1.0):
        raise UsageError(f"{arg} must lie in [0, 1] (normalised neural drive), got {text!r}")
    return v


def backend(args) -> str:
    """--backend, checked (default: compiled where a C compiler runs, else vm)."""
    if getattr(args, "backend", None) is None:
        try:
            return default_backend()
        except ValueError as exc:
            raise UsageError(f"MSKBENCH_BACKEND: {exc}") from None
    choice("--backend", args.backend, BACKENDS)
    try:
        return check_backend(args.backend)
    except ValueError as exc:
        raise UsageError(f"--backend: {exc}") from None


def prepare_out(path: str, arg: str = "--out") -> str:
    """Create the output directory ``path`` (the option ``arg``) and check it is writable."""
    try:
        os.makedirs(path, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".mskbench-write-test-"):
            pass
    except OSError as exc:
        raise UsageError(f"{arg} {path!r}: cannot write there ({exc.strerror or exc}). "
                         f"Choose a directory you can write to.") from None
    return path


def check_cache() -> None:
    """The cache directory (compiled kernels, path fits, imports) usable, else a UsageError
    naming ``MSKBENCH_CACHE`` and the fix; before anything is run or written."""
    try:
        check_cache_root()
    except CacheUnavailable as exc:
        raise UsageError(str(exc)) from None


def check_out_store(out: str) -> None:
    """Refuse a bad results store in ``out`` (exit 2) before anything is created or written;
    nothing to check where ``out`` or its store does not exist yet."""
    check_store(os.path.join(out, "results.sqlite"), writable=True)


def open_run(args):
    """The store at ``--out`` (read-only) and the run ``--run`` (default: the latest), checked."""
    path = os.path.join(args.out, "results.sqlite")
    if not os.path.exists(path):
        raise UsageError(f"--out {args.out!r}: no results.sqlite there; run `mskbench run --out "
                         f"{args.out}` first")
    store = ResultsStore(path, readonly=True)
    run = args.run or store.latest_run()
    if run is None:
        store.close()
        raise UsageError(f"{path}: the store holds no runs yet")
    try:
        store.run_info(run)
    except ValueError as exc:
        store.close()
        raise UsageError(str(exc)) from None
    return store, run


def problem_arg(value: str, data: str | None = None) -> str:
    """--problem: a problem's name, or an MJCF file (imported and registered by its stem)."""
    check_cache()
    if value.endswith(".xml") or os.sep in value:
        return reuse_or_import(value)
    if data is not None:
        os.environ[DATA_ENV] = os.path.abspath(data)
    try:
        known = is_problem(value)
    except ValueError as exc:  # a damaged registry
        raise UsageError(str(exc)) from None
    if not known:
        raise UsageError(f"--problem {value!r} is not known; valid: {', '.join(problem_names())}, "
                         f"chain_n<N>_m<M>, or the path of an MJCF model")
    try:
        get_problem(value)
    except Exception as exc:  # data not available, or a registered model that no longer imports
        raise UsageError(f"--problem {value}: {exc}") from None
    return value


def import_options(muscle: str | None, tendon: str | None, weld: bool) -> ImportOptions:
    """ImportOptions from --muscle, --tendon and --no-weld; bad values are a UsageError."""
    muscle = choice("--muscle", muscle or "mujoco", MUSCLE_MODELS)
    if tendon is not None:
        choice("--tendon", tendon, ("compliant", "rigid"))
    if muscle == "mujoco" and tendon == "compliant":
        raise UsageError("--tendon compliant: MuJoCo's muscles have rigid tendons; for compliant "
                         "tendons give --muscle degroote2016 --tendon compliant")
    return ImportOptions(muscle=muscle, tendon=tendon, weld_free_joints=weld)


def is_osim(path: str) -> bool:
    """An OpenSim model file (by its suffix), imported by the OpenSim import."""
    return str(path).lower().endswith(".osim")


def import_model(path: str, name: str | None, tendon: str | None, weld: bool, log=log,
                 muscle: str | None = None, hold: tuple = ()):
    """Import ``path`` (MJCF, or an OpenSim .osim) as a registered problem; bad files and
    options are a UsageError."""
    if is_osim(path):
        if muscle is not None or tendon is not None:
            raise UsageError(f"--muscle and --tendon apply to MJCF models; an OpenSim model's muscles are imported "
                             f"as {path} declares them")
        options = OsimImportOptions(weld_floating_base=weld, hold=tuple(hold))
    else:
        if hold:
            raise UsageError("--hold applies to OpenSim models; an MJCF model's joints are held by their own "
                             "equality constraints or locked in the file")
        options = import_options(muscle, tendon, weld)
    check_cache()
    try:
        check_data_home()  # the registry is written there
    except CacheUnavailable as exc:
        raise UsageError(str(exc)) from None
    start = time.perf_counter()
    log(f"importing {path} (path surrogates fitted once, then cached) ...")
    try:
        problem = register_osim(path, name, options) if is_osim(path) else register_mjcf(path, name, options)
    except (MJCFImportError, OsimImportError, ScenarioError) as exc:
        raise UsageError(str(exc)) from None
    except FileNotFoundError as exc:
        raise UsageError(f"{path}: no such file ({exc.strerror or exc})") from None
    except (ValueError, RuntimeError) as exc:
        if not is_osim(path):
            raise
        # OpenSim's load error in one line, a file refused unread, opensim missing (its install hint)
        raise UsageError(str(exc)) from None
    log(f"imported {problem.name!r} in {time.perf_counter() - start:.1f} s: {problem.description}")
    for note in problem.warnings:
        log(f"  warning: {note}")
    return problem


def reuse_or_import(path: str) -> str:
    """--problem FILE.xml: the problem registered from that file under its stem, as it was
    imported (its options kept: `mskbench import FILE --tendon rigid` then `--problem FILE`
    runs the rigid import); a file not registered yet is imported with the defaults."""
    name = identifier(Path(path).stem)
    try:
        entry = registry().get(name)
    except ValueError as exc:  # a damaged registry
        raise UsageError(str(exc)) from None
    if entry is not None:
        if os.path.abspath(path) != entry["source"]:
            raise UsageError(f"--problem {path}: the name {name!r} is registered for another file, "
                             f"{entry['source']}; import this one under another name "
                             f"(`mskbench import {path} --name OTHER`) and pass --problem OTHER")
        log(f"--problem {path}: using the registered import {name!r} (its options: "
            f"{', '.join(f'{k}={v}' for k, v in entry['options'].items() if k in ('muscle', 'tendon', 'weld_free_joints'))})")
        try:
            get_problem(name)
        except Exception as exc:  # noqa: BLE001 - a registered model that no longer imports
            raise UsageError(f"--problem {path}: {exc}") from None
        return name
    return import_model(path, None, None, True).name
