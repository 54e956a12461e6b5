"""``mskbench simulate``: one fixed-step sweep of one problem, form and method, against the
reference, stored as an ``adhoc`` run; the exit code is the run's verdict, as ``run``'s."""

from __future__ import annotations

import os
import sys

from mskbench.formulations.catalog import get_problem
from mskbench.formulations.mujoco.base import VARIANTS
from mskbench.formulations.model.scenario import constant_name

from ..harness import engine
from ..harness.options import RunOptions, UsageError
from ..methods import METHODS, FormMismatchError, method_class, require_form
from ..results.store import ResultsStore
from ..results.verdict import Outcome, run_verdict
from ..sweeps import MAX_STEPS, Sweep
from .common import DEFAULT_OUT, apply_machine, machine_option, backend, choice, positive, prepare_out, problem_arg, unit_interval


def add_arguments(s) -> None:
    machine_option(s)
    s.add_argument("--problem", required=True, help="a problem's name (mskbench list) or an MJCF file")
    s.add_argument("--data", help="directory with myo_sim/ for the MyoSuite models (default: $MSKBENCH_DATA)")
    s.add_argument("--method", required=True)
    s.add_argument("--step", required=True, help="fixed step(s), s; comma-separated for a sweep")
    s.add_argument("--form", help="explicit, implicit or mujoco (default: the method's form)")
    s.add_argument("--variant", help="mujoco form only: matched (default) or native")
    s.add_argument("--scenario")
    s.add_argument("--excitation", help="constant excitation for every muscle, in [0, 1]")
    s.add_argument("--backend", help="compiled (default where a C compiler runs) or vm")
    s.add_argument("--out", default=DEFAULT_OUT)


def _form_and_variant(args) -> tuple[str, str | None]:
    """--form (default: the method's) and --variant, checked against --method."""
    try:
        cls = method_class(args.method)
    except ValueError:
        raise UsageError(f"--method {args.method!r} is not known; valid: {', '.join(METHODS)}") from None
    form = args.form or cls.form_kind
    choice("--form", form, ("explicit", "implicit", "mujoco"))
    variant = None
    if form == "mujoco":
        variant = choice("--variant", args.variant or "matched", VARIANTS)
    elif args.variant is not None:
        raise UsageError(f"--variant {args.variant!r} applies to the mujoco form only; --method "
                         f"{args.method!r} integrates the {form} form (drop --variant, or pick a mujoco_* method)")
    try:
        require_form(args.method, form)
    except FormMismatchError as exc:
        raise UsageError(f"--method {args.method!r}, --form {form!r}: {exc}") from None
    return form, variant


def _steps(text: str, duration: float, scenario: str) -> list[float]:
    steps = [positive("--step", v) for v in text.split(",") if v.strip()]
    if not steps:
        raise UsageError("--step needs at least one step in s (e.g. 0.001 or 0.001,0.002)")
    twice = sorted({v for v in steps if steps.count(v) > 1})
    if twice:
        raise UsageError(f"--step lists {', '.join(f'{v:g}' for v in twice)} more than once; give each step once")
    if max(steps) > duration:
        raise UsageError(f"--step {max(steps)} s is longer than scenario {scenario!r} ({duration} s)")
    if duration / min(steps) > MAX_STEPS:
        raise UsageError(f"--step {min(steps):g} s needs {duration / min(steps):.3g} steps for "
                         f"scenario {scenario!r} ({duration} s), more than the {MAX_STEPS:.0e} "
                         f"a run may take; use a step of at least {duration / MAX_STEPS:.2g} s")
    return steps


def run(args) -> int:
    apply_machine(args)
    args.problem = problem_arg(args.problem, args.data)
    form, variant = _form_and_variant(args)
    chosen = backend(args)
    problem = get_problem(args.problem)
    if args.scenario is not None:
        choice("--scenario", args.scenario, problem.scenarios)
    excitation = None if args.excitation is None else unit_interval("--excitation", args.excitation)
    scenario = problem.scenario(args.scenario)
    steps = _steps(args.step, scenario.duration, scenario.name)
    out = prepare_out(args.out)
    # A constant excitation is the scenario's variant ``<scenario>_const<e>`` (Problem.scenario).
    name = scenario.name if excitation is None else constant_name(scenario.name, excitation)
    run_id = engine.run([Sweep(args.problem, form, args.method, tuple(steps), name, variant=variant)], out,
                        RunOptions(suite="adhoc", workers=0, backend=chosen))  # one short sweep: no worker start-up
    with ResultsStore(os.path.join(out, "results.sqlite"), readonly=True) as store:
        df = store.results(run_id)
    for cid, g in df[df["kind"] == "case"].groupby("case_id", sort=False):
        print(case_line(cid, dict(zip(g["metric"], g["value"])), g["status"].iloc[0],
                        str(g["message"].iloc[0] or "")))
    where = df[df["metric"].str.startswith("rms_model_form_") & df["message"].fillna("").str.startswith("largest")]
    for cid, g in where.groupby("case_id", sort=False):  # what the model-form error is made of
        print(f"{cid}: model-form error {g['message'].iloc[0]}")
    give = df[(df["kind"] == "native_reference") & df["metric"].str.startswith("max_coupling_violation_")]
    for r in give.itertuples():  # what MuJoCo's soft couplings add to the model-form error
        print(f"{r.case_id}: coupled joints give way by up to {r.value:.3g} {r.unit} in MuJoCo's model "
              f"({r.message})")
    verdict = run_verdict(df)  # the report's headline: the exit code says the same
    if verdict.outcome is not Outcome.PASS:
        print("\n".join(verdict.lines()), file=sys.stderr)
    return verdict.exit_code


def _shown(v) -> bool:
    return v is not None and v == v


def case_line(case_id: str, values: dict, status: str, message: str) -> str:
    """One case as the console shows it: ``ok`` only for a stable run, otherwise its status
    and the reason; errors by kind, each named for what it is: the error against our forms'
    reference (for the native variant the model-form error: MuJoCo's model against ours),
    and for the native variant its own integration error."""
    first = message.splitlines()[0] if message else ""
    stable = values.get("stable")
    word = status if status != "ok" else ("ok" if stable == 1 else "not stable")
    native = _shown(values.get("rms_integration_error_deg")) or _shown(values.get("rms_integration_translation_error_mm"))
    parts = []
    # the native variant: its model-form error (its converged solution against our
    # reference) apart from its integration error; the error of the run against our
    # reference is both together
    shown = ((("rms_model_form_error_deg", "deg", "model-form error"),
              ("rms_model_form_translation_error_mm", "mm", "model-form translation error"),
              ("rms_integration_error_deg", "deg", "integration error"),
              ("rms_integration_translation_error_mm", "mm", "integration translation error"),
              ("rms_error_deg", "deg", "error against our reference (both)"),
              ("rms_translation_error_mm", "mm", "translation error against our reference (both)"))
             if native else (("rms_error_deg", "deg", "error"), ("rms_translation_error_mm", "mm", "translation error")))
    for metric, unit, what in shown:
        if _shown(values.get(metric)):
            parts.append(f"{what} {values[metric]:.3g} {unit} RMS")
    if _shown(values.get("cpu_s_per_step")):
        parts.append(f"{1e6 * values['cpu_s_per_step']:.3g} us/step")
    reason = f" ({first})" if word != "ok" and first else ""
    return f"{case_id}: {word}" + "".join(f", {p}" for p in parts) + reason
