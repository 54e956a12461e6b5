"""``mskbench list``: every name mskbench knows — problems (built-in, chain family, MyoSuite,
imported), redundancy problems, transcriptions, forms, backends, methods, muscle models,
suites."""

from __future__ import annotations

import os
import sys

from mskbench.formulations.catalog import DATA_PROBLEMS, FORMS, NIGHTLY_PROBLEMS, PROBLEMS, describe, registry
from mskbench.formulations.collocation import SCHEMES
from mskbench.formulations.support.external import DATA_ENV
from mskbench.formulations.muscles import MUSCLE_MODELS
from mskbench.formulations.problems.myosuite import MYOSUITE
from mskbench.formulations.ocp.redundancy import REDUNDANCY_PROBLEMS
from mskbench.reports.format import significant

from ..harness.options import UsageError
from ..harness.suites import SUITES
from ..methods import BACKENDS, METHODS, default_backend
from ..methods.adaptive import ADAPTIVE_METHODS
from ..studies import Study


def add_arguments(parser) -> None:
    pass  # no options


def _problems() -> None:
    print("problems:")
    for name in PROBLEMS:
        p = describe(name)  # writes nothing (the chain family is described, not built)
        print(f"  {name:16s} {p['n_dof']} dof, {p['n_muscles']} muscles, {p['n_states']} states; "
              f"scenarios: {', '.join(p['scenarios'])}\n  {'':16s} {p['description']}")
    print("  chain_n<N>_m<M>[_rigid] the chain family of any size (N segments, M muscles per joint)")
    print("built-in problems of the nightly suite only (their references take minutes):")
    for name in NIGHTLY_PROBLEMS:
        p = describe(name)
        print(f"  {name:16s} {p['n_dof']} dof, {p['n_muscles']} muscles, {p['n_states']} states; "
              f"scenarios: {', '.join(p['scenarios'])}\n  {'':16s} {p['description']}")
    data = os.environ.get(DATA_ENV)
    print(f"MyoSuite models (need --data or {DATA_ENV} with myo_sim/; {'set: ' + data if data else 'not set'}):")
    for name, rel in MYOSUITE.items():
        print(f"  {name:16s} myo_sim/{rel}")
    print(f"models read from the data directory (--data or {DATA_ENV}):")
    for name, build in DATA_PROBLEMS.items():
        mod = sys.modules[build.__module__]
        print(f"  {name:16s} {mod.SUMMARY} ({', '.join(mod.FILES.values())} under {name}/); "
              f"scenarios: {', '.join(mod.SCENARIOS)}")
    try:
        models = registry()
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    print("imported models (mskbench import PATH):" + ("" if models else " none yet"))
    for name, entry in models.items():
        sm = entry.get("summary", {})
        kind = ("OpenSim's muscles as written" if entry.get("format") == "osim" else
                "MuJoCo muscles" if sm.get("muscle") == "mujoco" else f"De Groote muscles, {sm.get('tendon')} tendons")
        print(f"  {name:16s} {sm.get('n_dof')} dof, {sm.get('n_muscles')} muscles, {sm.get('n_states')} states, "
              f"{kind}; "
              f"paths: moment-arm RMS median "
              f"{significant(sm.get('moment_arm_rms_mm_median'))} mm, worst "
              f"{significant(sm.get('moment_arm_rms_mm_worst'))} mm\n  {'':16s} {entry.get('source')} "
              f"(imported {entry.get('imported')})")
        truth = "OpenSim" if entry.get("format") == "osim" else "MuJoCo"
        for what, key in ((f"paths {truth} makes jump", "discontinuous_paths"),
                          ("path fits over the thresholds at the range edges", "fits_over_thresholds")):
            if sm.get(key):
                print(f"  {'':16s} {what}: {', '.join(sm[key])}")
    print("redundancy problems (paper 001):")
    for name, trial in REDUNDANCY_PROBLEMS.items():
        print(f"  {name:28s} {trial.description if trial else 'synthesised from kick_compliant; no data needed'}")


def _gait() -> None:
    print("gait optimal control (paper 000, section 4.3; GaitTrackingStudy, nightly suite):")
    print(f"  {'gait2d_tracking':28s} gait2d (9 dof, 16 muscles, heel and toe contact, 66 states) tracking "
          f"Winter's normal gait; scenarios: able_bodied (half cycle, left-right symmetry), prosthesis "
          f"(right ankle muscles removed, 5 kN m/rad ankle spring: 13 muscles, 60 states, full cycle)")


def run(args) -> int:
    _problems()
    _gait()
    print("transcriptions:", ", ".join(SCHEMES))
    print("forms:")
    for name in FORMS:
        print(f"  {name}")
    try:
        here = default_backend()
    except ValueError as exc:
        raise UsageError(f"MSKBENCH_BACKEND: {exc}") from None
    print(f"backends: {', '.join(BACKENDS)} (default here: {here})")
    print("methods (fixed step):")
    for name, cls in METHODS.items():
        print(f"  {name:16s} order {cls.order}, {cls.form_kind} form: {cls.description}")
    print("adaptive methods (over a tolerance sweep):")
    for name, m in ADAPTIVE_METHODS.items():
        print(f"  {name:16s} {m.form_kind} form, {m.library}: {m.description}; Jacobian {m.jacobian}")
    print("muscle models:")
    for name, desc in MUSCLE_MODELS.items():
        print(f"  {name:16s} {desc}")
    print("suites:")
    for name, make in SUITES.items():
        items = make()
        sweeps = [s for s in items if not isinstance(s, Study)]
        studies = [s for s in items if isinstance(s, Study)]
        print(f"  {name:16s} {len(sweeps)} sweeps, {sum(len(s.steps) for s in sweeps)} cases; "
              f"{len(studies)} studies, {sum(s.n_cases for s in studies)} cases")
    return 0
