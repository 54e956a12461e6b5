"""``mskbench import PATH``: an MJCF model as a registered problem (path surrogates fitted
and cached, default scenarios found), then usable by name everywhere."""

from __future__ import annotations

import numpy as np

from mskbench.formulations.catalog import cached_form
from mskbench.formulations.mujoco.imported import describe_give, first_stable_give

from .common import import_model, is_osim


def add_arguments(im) -> None:
    im.add_argument("path", help="the MJCF (.xml) or OpenSim (.osim) file")
    im.add_argument("--name", help="problem name (default: the file's stem)")
    im.add_argument("--muscle", default=None,
                    help="MJCF only: mujoco (default: MuJoCo's own muscle model, as the file has it) or "
                         "degroote2016 (De Groote 2016 muscles mapped from MuJoCo's parameters, for the papers' "
                         "reformulations); an OpenSim model's muscles are imported as it declares them")
    im.add_argument("--tendon", default=None,
                    help="rigid or compliant tendons (compliant needs --muscle degroote2016, and is its "
                         "default; MuJoCo's muscles are rigid)")
    im.add_argument("--no-weld", dest="no_weld", action="store_true",
                    help="keep a floating base (a free joint, or slide/hinge joints giving the root body "
                         "translation; in an OpenSim model a joint to ground with two or more translations) "
                         "instead of welding it where the file puts it; the model must then be held up by "
                         "something (its forms run without contact)")
    im.add_argument("--hold", nargs="+", default=(), metavar="COORDINATE",
                    help="OpenSim only: coordinates held at their default values (a trunk that nothing holds "
                         "up once the pelvis is welded, toes that flop)")


#: The steps of the native run in which the import measures how far couplings give way, s:
#: the first at which MuJoCo's RK4 does not diverge (Gait10dof18musc diverges at 1 ms).
GIVE_STEPS = (1e-3, 2.5e-4, 5e-5)


def run(args) -> int:
    problem = import_model(args.path, args.name, args.tendon, not args.no_weld, muscle=args.muscle,
                           hold=tuple(args.hold))
    fits = problem.path_fits
    ma = np.array([f.rms_moment_arm_mm for f in fits])
    ln = np.array([f.rms_length_mm for f in fits])
    print(f"  {problem.n_dof} coordinates, {problem.n_muscles} muscles, {problem.n_states} states")
    for note in problem.preparation:
        print(f"  preparation: {note}")
    truth = "OpenSim's paths" if is_osim(args.path) else "MuJoCo's tendons"
    print(f"  path surrogates vs {truth} on {problem.options.test_postures} held-out postures: "
          f"moment-arm RMS median {np.median(ma):.3g} mm, worst {ma.max():.3g} mm "
          f"({fits[int(ma.argmax())].muscle}); length RMS median {np.median(ln):.3g} mm, worst {ln.max():.3g} mm")
    for note in problem.muscle_notes:
        print(f"  muscle mapping: {note}")
    built = getattr(problem, "forces", ())
    if built:
        print(f"  other forces built: {', '.join(built)}")
    for force in getattr(problem, "not_built", ()):
        print(f"  not built: {force}")
    sc = problem.scenario("ramp")
    if problem.coupled.couplings and not is_osim(args.path):  # what MuJoCo's soft couplings add to the model-form error
        give, step, diverged = first_stable_give(cached_form(problem.name, "mujoco", "native"), sc, GIVE_STEPS)
        tried = "; ".join(f"at {h:g} s it diverged at t = {t:.3f} s" for h, t in diverged)
        if "diverged" in give:
            print(f"  couplings: how far they give way is not measured: the native model's {sc.name} scenario "
                  f"diverges with MuJoCo RK4 at every step tried ({tried})")
        else:
            print(f"  couplings: {describe_give(give)} in the native model's {sc.name} scenario (MuJoCo RK4 at "
                  f"{step:g} s{'; ' if tried else ''}{tried})")
    print(f"  scenarios: {', '.join(problem.scenarios)}; {sc.description}")
    print(f"registered as {problem.name!r}: e.g. mskbench simulate --problem {problem.name} "
          f"--method rosenbrock1 --step 0.001 --scenario ramp_short")
    return 0
