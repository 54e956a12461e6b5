"""``mskbench validate``: a user's model through a release battery (``--mjcf``: a MuJoCo
model with its shipped integrator and timestep; ``--osim``: an OpenSim model and trial).
Writes ``--out``/validate-<model>.html and .json and store rows; exit 1 when a check fails."""

from __future__ import annotations

import json
import os

from mskbench.formulations.mjcf_import.spec import mujoco_warnings_kept
from mskbench.formulations.ocp.redundancy.opensim_inputs import check_request
from mskbench.reports.validation import mjcf_page, osim_page

from ..harness.options import UsageError
from ..harness.report import legend
from ..results.environment import git_commit, machine_info, package_versions
from ..results.store import ResultsStore
from ..validate import mjcf, osim
from ..validate.against import compare_mjcf, compare_osim
from .common import DEFAULT_OUT, apply_machine, machine_option, check_cache, check_out_store, positive, positive_int, prepare_out


#: The options of --osim alone (refused with --mjcf rather than ignored).
OSIM_ONLY = ("ik", "grf", "coordinates", "muscles", "window", "intervals", "checks", "costate_muscles",
             "time_limit")
#: validate_osim's argument names -> the options a CLI user typed.
OSIM_OPTIONS = {"model": "--osim", "ik": "--ik", "grf_xml": "--grf", "window": "--window",
                "coordinates": "--coordinates", "checks": "--checks"}


def add_arguments(v) -> None:
    machine_option(v)
    v.add_argument("--mjcf", help="path of an MJCF model")
    v.add_argument("--budget", help="--mjcf: error budget, deg RMS (default 1)")
    v.add_argument("--osim", help="path of an OpenSim .osim model (exit 1 if a check fails)")
    v.add_argument("--ik", help="--osim: IK coordinates of the trial (.mot)")
    v.add_argument("--grf", help="--osim: external loads of the trial (GRF .xml)")
    v.add_argument("--coordinates", nargs="+", help="--osim: coordinates to validate")
    v.add_argument("--muscles", nargs="+", help="--osim: muscles (default: all spanning the coordinates)")
    v.add_argument("--window", nargs=2, metavar=("T0", "T1"), help="--osim: time window, s (default: the trial)")
    v.add_argument("--intervals", help="--osim: mesh intervals N (mesh accuracy: N vs 2N; default 100)")
    v.add_argument("--checks", help="--osim: comma-separated subset of span,moment_arms,curves,"
                   "fibers,forward,redundancy,costate (default: all but forward, which is asked for by "
                   "name: our forms against OpenSim's own simulation of the model)")
    v.add_argument("--costate-muscles", dest="costate_muscles",
                   help="--osim: muscles in the costate check (default 3)")
    v.add_argument("--time-limit", dest="time_limit",
                   help="--osim: wall-time limit per solve, s (default 600)")
    v.add_argument("--full", action="store_true",
                   help="run the expensive checks even when a prerequisite check failed (default: "
                        "skip them, saying so)")
    v.add_argument("--scenario", help="--mjcf: a scenario file of excitations over time (CSV with a "
                   "time column and one column per actuator, or an MJCF <keyframe> sequence), judged "
                   "besides the default constant and ramp scenarios")
    v.add_argument("--against", help="the last release of the model (an MJCF file with --mjcf, an .osim "
                   "with --osim and the same trial): the same battery on both, side by side; exit 1 when "
                   "this one is worse")
    v.add_argument("--no-weld", dest="no_weld", action="store_true",
                   help="--mjcf: keep a floating base instead of welding it where the file puts it (as "
                        "`mskbench import` does by default)")
    v.add_argument("--out", default=DEFAULT_OUT)


def run(args) -> int:
    apply_machine(args)
    if bool(args.mjcf) == bool(args.osim):
        raise UsageError("validate needs exactly one of --mjcf PATH (a MuJoCo model) or --osim PATH "
                         "(an OpenSim model, with --ik, --grf and --coordinates)")
    if args.osim and args.budget is not None:
        raise UsageError("--budget (the error budget of --mjcf's integrator checks) does not apply to "
                         "--osim; drop it (the OpenSim battery's thresholds are in its report)")
    if args.osim and args.scenario:
        raise UsageError("--scenario (excitations for --mjcf's simulations) does not apply to --osim, "
                         "whose motion is the trial's (--ik); drop it")
    if args.osim and args.no_weld:
        raise UsageError("--no-weld (keep an MJCF model's floating base) does not apply to --osim; drop it")
    if args.mjcf:
        given = [f"--{k.replace('_', '-')}" for k in OSIM_ONLY if getattr(args, k) is not None]
        if given:
            raise UsageError(f"{', '.join(given)} apply to --osim only (an OpenSim model and its trial); "
                             f"--mjcf takes --budget, --scenario, --full, --no-weld and --out: drop them")
    return _osim(args) if args.osim else _mjcf(args)


def _store(out: str, rows) -> None:
    with ResultsStore(os.path.join(out, "results.sqlite")) as store:
        run_id = store.begin_run("validate", git_commit=git_commit(), machine=machine_info(),
                                 versions=package_versions())
        store.add_case(run_id, rows)
        store.finish_run(run_id)


def _write(out: str, name: str, page: str, result: dict, as_json) -> str:
    """The battery's page and JSON beside the store; their common path stem."""
    _store(out, result["rows"])
    base = os.path.join(out, f"validate-{name}")
    with open(base + ".html", "w", encoding="utf-8") as fh:
        fh.write(page)
    with open(base + ".json", "w", encoding="utf-8") as fh:
        json.dump(as_json(result), fh, indent=1, default=str)
    print("\n".join(result["headline"]))
    print(f"report: {base}.html (and .json)")
    return base


def _mujoco_log(out: str, name: str, warned: list) -> None:
    """MuJoCo's warnings of a battery (steps that diverged: the timestep sweep records them
    as unstable) into OUT/logs/validate-<name>.log, and one console line saying so."""
    if not warned:
        return
    path = os.path.join(out, "logs", f"validate-{name}.log")
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w", encoding="utf-8") as fh:
        fh.writelines(f"MuJoCo warning: {w}\n" for w in warned)
    print(f"  MuJoCo warned {len(warned)} time(s) (steps that diverge, recorded as unstable): {path}")


#: Exit code of a battery with no failed check but some it could not judge (our own
#: reference missed its tolerance): not a verdict on the model either way.
INCONCLUSIVE = 3


def _mjcf(args) -> int:
    check_cache()
    try:
        budget = positive("--budget", args.budget if args.budget is not None else "1.0")
        form = mjcf.load_user_mjcf(args.mjcf, weld=not args.no_weld)  # bad files fail here, before any work
        if args.scenario:
            mjcf.load_scenario_file(args.scenario, form)
    except (mjcf.MJCFError, ValueError) as exc:
        raise UsageError(str(exc)) from None
    old_form = None
    if args.against:
        try:
            old_form = mjcf.load_user_mjcf(args.against, weld=not args.no_weld)
        except (mjcf.MJCFError, ValueError) as exc:
            raise UsageError(f"--against: {exc}") from None
    check_out_store(args.out)
    out = prepare_out(args.out)
    with mujoco_warnings_kept() as warned:
        result = mjcf.validate_mjcf(args.mjcf, budget_deg=budget, scenario_file=args.scenario, full=args.full,
                                    weld=not args.no_weld)
    _mujoco_log(out, result["model"], warned)
    _write(out, result["model"], mjcf_page(result, legend()), result, mjcf.as_json)
    if old_form is not None:  # the release question: is this release worse than the last one?
        print(f"validate {args.against} (the release --against compares with) ...", flush=True)
        with mujoco_warnings_kept() as warned:
            old = mjcf.validate_mjcf(args.against, budget_deg=budget, scenario_file=args.scenario,
                                     full=args.full, log=lambda *a: None, weld=not args.no_weld)
        _mujoco_log(out, f"{old['model']}-against", warned)
        side = compare_mjcf(old, result, old_form, form)
        print("\n".join(side["lines"]))
        with open(os.path.join(out, f"against-{result['model']}.json"), "w", encoding="utf-8") as fh:
            json.dump({k: v for k, v in side.items()}, fh, indent=1)
        return 1 if side["worse"] else 0
    if not result["passed"]:
        return 1
    return INCONCLUSIVE if any(c.inconclusive for c in result["checks"]) else 0


def _osim_option_names(message: str) -> str:
    """An error of :func:`~bench.validate.osim.validate_osim` with its argument name
    (``model:``) replaced by the CLI option (``--osim``)."""
    for name, option in OSIM_OPTIONS.items():
        if message.startswith((f"{name}:", f"{name} ")):
            return option + message[len(name):]
    return message


def _osim_request(args):
    """(window, groups) of --osim, checked."""
    missing = [f"--{k}" for k in ("ik", "grf", "coordinates") if not getattr(args, k)]
    if missing:
        raise UsageError(f"--osim needs {', '.join(missing)}: the IK .mot of the trial, its GRF "
                         f".xml external loads and the coordinates to validate")
    window = None
    if args.window:
        try:
            window = tuple(float(v) for v in args.window)
        except ValueError:
            raise UsageError(f"--window expects two times in s (T0 T1), got {args.window}") from None
        if not window[0] < window[1]:
            raise UsageError(f"--window {window[0]:g} {window[1]:g}: T0 must be before T1")
    groups = tuple(g.strip() for g in args.checks.split(",")) if args.checks else osim.DEFAULT_GROUPS
    bad = [g for g in groups if g not in osim.GROUPS]
    if bad:
        raise UsageError(f"--checks {args.checks!r}: unknown {bad}; choose from {', '.join(osim.GROUPS)}")
    return window, groups


def _check_osim_files(args, window) -> None:
    """The files, coordinates and window of --osim, checked before anything is created."""
    try:  # the files, coordinates and window first: bad input creates nothing
        w = window
        if w is None:
            if not os.path.isfile(args.ik):
                raise FileNotFoundError(f"ik: file {args.ik!r} does not exist")
            try:
                w = osim.default_window(args.ik)
            except Exception as exc:  # noqa: BLE001 - any reader error is a bad file
                raise ValueError(f"ik: {args.ik!r} could not be read as an OpenSim table: {exc}") from None
        check_request(args.osim, args.ik, args.grf, args.coordinates, args.muscles, w)
    except (ValueError, FileNotFoundError) as exc:
        raise UsageError(_osim_option_names(str(exc))) from None
    if args.against:
        try:
            check_request(args.against, args.ik, args.grf, args.coordinates, args.muscles, w)
        except (ValueError, FileNotFoundError) as exc:
            raise UsageError(f"--against: {_osim_option_names(str(exc))}") from None


def _osim(args) -> int:
    """Exit 0 when every check passes, 1 when one fails (the failing checks are printed)."""
    window, groups = _osim_request(args)
    intervals = positive_int("--intervals", args.intervals or "100")
    costate_n = positive_int("--costate-muscles", args.costate_muscles or "3")
    time_limit = positive("--time-limit", args.time_limit or "600")
    _check_osim_files(args, window)
    check_out_store(args.out)
    out = prepare_out(args.out)
    try:
        result = osim.validate_osim(args.osim, args.ik, args.grf, args.coordinates, args.muscles, window,
                                    n_intervals=intervals, groups=groups, costate_muscles=costate_n,
                                    time_limit=time_limit, full=args.full)
    except (ValueError, FileNotFoundError) as exc:
        raise UsageError(_osim_option_names(str(exc))) from None
    _write(out, result["name"], osim_page(result), result, osim.as_json)
    if args.against:  # the release question, on the same trial and checks
        print(f"validate {args.against} (the release --against compares with) ...", flush=True)
        try:
            old = osim.validate_osim(args.against, args.ik, args.grf, args.coordinates, args.muscles, window,
                                     n_intervals=intervals, groups=groups, costate_muscles=costate_n,
                                     time_limit=time_limit, full=args.full, log=lambda *a: None)
        except (ValueError, FileNotFoundError) as exc:
            raise UsageError(f"--against: {_osim_option_names(str(exc))}") from None
        side = compare_osim(old, result)
        print("\n".join(side["lines"]))
        with open(os.path.join(out, f"against-{result['name']}.json"), "w", encoding="utf-8") as fh:
            json.dump(side, fh, indent=1)
        return 1 if side["worse"] else 0
    return 0 if result["passed"] else 1
