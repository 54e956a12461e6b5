"""Suites: named lists of step-size sweeps and studies, kept as data.

- ``quick``: every built-in problem of the catalog (:data:`formulations.catalog.PROBLEMS`)
  in every form, every method, a small sweep (:data:`QUICK_GRIDS` where a problem needs its
  own), and the scaling study on two chain sizes (``chain_n4_m2``, ``chain_n8_m4``). Needs no external
  data; about 2 minutes on 2 cores. Runs ``stiff_arm`` and the chains on their short
  scenarios.
- ``nightly``: the full log-spaced grid (1-2-5 steps, 10 us to 20 ms) with timings
  repeated 3 times; ``stiff_arm`` on paper 000's 4 s test, explicit methods from 1 us
  (RK4 from 2 us: 1 us would take over 25 min) to 1 ms, implicit methods from 10 us to
  20 ms plus paper 000's 3 ms and 6 ms. The imported models (four chain sizes and
  MyoSuite's myoelbow, myohand, myoarm and myolegs, which need ``--data``) on paper 000's
  4 s test: implicit methods from 0.1 ms to 0.1 s, explicit from 10 us to 2 ms, MuJoCo
  from 10 us to 20 ms; then the scaling study over all of them. The built-in part takes
  about 40 minutes on 2 cores; the MyoSuite models add hours (each MuJoCo sweep from
  10 us steps 755 000 times per repeat): run them by ``--problem`` where time is short.

The nightly suite also runs paper 000's gait optimal control (gait2d tracking Winter's
gait, able-bodied from eight starts and the prosthesis from the able-bodied solution, on
backward Euler and the midpoint rule at 50 intervals; minutes per solve), its mesh
convergence (25-200 intervals) and every transcription on both forms at 25 intervals,
from the data and from backward Euler's solution. The quick suite runs a small version
(about 10 s): the able-bodied problem at 10 intervals from a stored solution at 25 (hot)
and from standing (stopped at 150 iterations), the exact Hessian; solving at 25 intervals
from the data takes about 1300 iterations, two minutes, against its 20 s budget.

Both suites end with muscle redundancy studies (paper 001): ``quick`` on
``kick_redundancy`` (25 and 50 intervals), ``nightly`` on ``kick_redundancy`` and the
OpenSim gait models (100 and 200 intervals; these need ``--data``/``MSKBENCH_DATA`` and
are recorded as skipped without it).

Steps are 1-2-5 multiples of powers of ten so that each divides (or is a multiple of) the
reference grid step of 1 ms and errors are measured at exact reference values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from mskbench.formulations.catalog import NIGHTLY_PROBLEMS, PROBLEMS, is_imported
from mskbench.formulations.collocation import SCHEMES
from mskbench.formulations.mujoco.base import VARIANTS

from ..methods import METHODS
from ..studies import (ActivationCheckStudy, AdaptiveStudy, CostateStudy, Das3Study, GaitTrackingStudy, KickStudy,
    LimitStudy,
    MocoComparisonStudy, MocoPeerTestStudy, OpenSimNativeStudy, PostOptimalityStudy, RedundancyStudy, ScalingStudy, SolverStudy,
    StiffnessStudy, Study, paper_configs)
from ..sweeps import Sweep

#: What a suite holds: step-size sweeps and studies.
Item = Sweep | Study


def steps_125(lo: float, hi: float) -> tuple[float, ...]:
    """1-2-5 steps from ``lo`` to ``hi`` (inclusive), s."""
    out = []
    for e in range(math.floor(math.log10(lo)) - 1, math.ceil(math.log10(hi)) + 1):
        for m in (1, 2, 5):
            h = float(f"{m}e{e}")
            if lo * (1 - 1e-9) <= h <= hi * (1 + 1e-9):
                out.append(h)
    return tuple(out)


def _all_methods(problem: str, steps, scenario=None, repeats=1, time_limit=600.0, mujoco_steps=None):
    """Every method on its form; MuJoCo methods in both variants (``mujoco_steps`` or ``steps``)."""
    out = []
    for name, cls in METHODS.items():
        if cls.form_kind == "mujoco":
            for v in VARIANTS:
                out.append(Sweep(problem, "mujoco", name, tuple(mujoco_steps or steps), scenario,
                                 repeats, time_limit, variant=v))
        else:
            out.append(Sweep(problem, cls.form_kind, name, tuple(steps), scenario, repeats, time_limit))
    return out


#: The scaling study's built-in family (no data needed) and MyoSuite's models (need --data).
SCALING_CHAINS = ("chain_n4_m2", "chain_n8_m4", "chain_n16_m4", "chain_n32_m4")
QUICK_CHAINS = SCALING_CHAINS[:2]
MYOSUITE_MODELS = ("myoelbow", "myohand", "myoarm", "myolegs")
#: Imported models on paper 000's 4 s test: implicit steps up to 0.1 s (the 1 deg step of
#: the full-size models lies beyond 20 ms) plus the paper's 3 and 6 ms; explicit and
#: MuJoCo steps from 10 us (measured: explicit Euler is stable at 0.1 ms on myohand).
IMPORTED_IMPLICIT_STEPS = tuple(sorted(steps_125(1e-4, 1e-1) + (3e-3, 6e-3)))
IMPORTED_EXPLICIT_STEPS = steps_125(1e-5, 2e-3)
IMPORTED_MUJOCO_STEPS = steps_125(1e-5, 2e-2)


def _imported_sweeps(problem: str, scenario: str = "ramp", repeats: int = 3, time_limit: float = 900.0):
    """Every method on an imported model, each form on its own grid."""
    out = []
    for sw in _all_methods(problem, IMPORTED_IMPLICIT_STEPS, scenario, repeats, time_limit,
                           mujoco_steps=IMPORTED_MUJOCO_STEPS):
        if sw.form == "explicit":
            sw = replace(sw, steps=IMPORTED_EXPLICIT_STEPS)
        out.append(sw)
    return out


def problem_sweeps(suite: str, problem: str) -> list[Sweep]:
    """Every method on ``problem`` at the grid ``suite`` uses for problems like it (for
    ``mskbench run --problem`` with a problem the suite does not hold)."""
    if suite == "quick":
        return _all_methods(problem, (1e-4, 1e-3, 1e-2), scenario="ramp_short" if is_imported(problem) else None,
                            time_limit=120.0)
    if is_imported(problem):
        return _imported_sweeps(problem)
    return _all_methods(problem, steps_125(1e-5, 2e-2), repeats=3)


@dataclass(frozen=True)
class Grid:
    """The steps (s), scenario (None: the problem's default) and time limit per case (s) of
    a problem's sweeps in a suite."""

    steps: tuple = (1e-4, 1e-3, 1e-2)
    scenario: str | None = None
    time_limit: float = 600.0


#: The quick suite's grid of a built-in problem (the default :class:`Grid` unless listed),
#: and of an imported model (the chain family: its 1 s scenario).
QUICK_GRIDS = {"stiff_arm": Grid((1e-5, 1e-4, 1e-3, 1e-2), "ramp_short", 60.0)}
QUICK_IMPORTED = Grid(scenario="ramp_short", time_limit=60.0)


def _quick_grid(problem: str) -> Grid:
    return QUICK_GRIDS.get(problem) or (QUICK_IMPORTED if is_imported(problem) else Grid())


def quick() -> list[Item]:
    sweeps = []
    for problem in [*PROBLEMS, *(c for c in QUICK_CHAINS if c not in PROBLEMS)]:
        g = _quick_grid(problem)
        sweeps += _all_methods(problem, g.steps, scenario=g.scenario, time_limit=g.time_limit)
    sweeps.append(ScalingStudy(QUICK_CHAINS, scenario="ramp_short", repeats=3))
    # The adaptive solvers beside the fixed-step ones (work-precision), three tolerances
    # (stiff_arm is nightly: CVODES-Adams takes 3 million steps there, about 80 s).
    sweeps.append(AdaptiveStudy(problems=("kick", "kick_compliant", "single_mtu"), tolerances=(1e-2, 1e-4, 1e-6)))
    sweeps.append(StiffnessStudy(problems=("kick", "kick_compliant", "single_mtu")))
    sweeps.append(StiffnessStudy(problems=("stiff_arm",) + QUICK_CHAINS, scenario="ramp_short"))
    # Every timed NLP solve of the quick suite is repeated (three samples a side): a solve
    # measured once cannot be told from noise, so a doubled solve went unjudged.
    # At 25 and 50 intervals (the nightly suite's 100 and 200): the same verdicts (formulations
    # 1, 3, 4 converge from both starts, 2 from the hot one; mesh accuracy 1e-3) in 68 s of
    # CPU, against 128 s at 50 and 100 (measured 2026-12-25; the test command's budget).
    sweeps.append(RedundancyStudy("kick_redundancy", paper_configs(), n_intervals=25, time_limit=120.0))
    sweeps.append(CostateStudy(meshes=(5, 10, 20)))
    # Table 5's check where it means something: at 50 intervals every muscle's verdict is
    # inconclusive (a mesh too coarse or finite differences not converged in delta); at
    # 100, three of five pass (measured), so the quick suite's verdict can catch a change.
    sweeps.append(PostOptimalityStudy("kick_redundancy", formulations=(3,), n_intervals=100))
    sweeps.append(LimitStudy("kick_redundancy", n_intervals=50))
    sweeps.append(KickStudy(grid_points=(10, 60)))
    # The solver axis on small NLPs, midpoint (a scheme FATROP's stage-ordered transcription
    # takes): FATROP's generic mode only on the explicit one (its implicit one is over the
    # limit: 32 s at 461 variables), compiled (jit) NLPs in the nightly suite (their
    # compiles took 16 s of this study's 41).
    sweeps.append(SolverStudy("kick_time_optimal", schemes=("midpoint",), sizes=(20,), compiles=("expand",)))
    # Paper 000's gait optimal control, small (issue 40): the able-bodied problem at 10
    # intervals, backward Euler, from our own 25-interval solution (a hot start from another
    # mesh: 57 iterations, 2.7 s) and from standing (2798 iterations to a local minimum at
    # J = 14.8 when let run: stopped at 150, about 6 s). The exact Hessian: from the stored
    # solution L-BFGS took 1308 iterations, 48 s (measured 2026-12-25). No replay: a
    # certified replay of 10 coarse intervals with contact takes 79 s.
    sweeps.append(GaitTrackingStudy(scenarios=("able_bodied",), meshes=(10,), starts=("stored", "standing"),
                                    ipopt={"hessian_approximation": "exact", "mu_init": 1e-4, "max_iter": 150},
                                    time_limit=120.0, replays=(), repeats=3))
    sweeps.append(ActivationCheckStudy())  # needs opensim; recorded as skipped without it
    return sweeps


#: DAS3 (paper 000's model; needs --data) on paper 000's 4 s test: implicit steps with the
#: paper's 3 and 6 ms and the steps between them (its stability limit lies there), explicit
#: from 1 us (ode23 averaged ~2 us in the paper), MuJoCo from 5 us (its Euler step is stable
#: at 10 us on the 0.3 s test, measured; each 1 us sweep would take 6 minutes per integrator).
DAS3_IMPLICIT_STEPS = tuple(sorted(set(steps_125(1e-4, 2e-2) + (3e-3, 4e-3, 6e-3))))
DAS3_EXPLICIT_STEPS = steps_125(1e-6, 2e-4)
DAS3_MUJOCO_STEPS = steps_125(5e-6, 1e-3)


def das3_items() -> list[Item]:
    """Paper 000's experiment on DAS3: every method's sweep, the adaptive solvers (ode23's
    pair and the others at MATLAB's default tolerances beside the stiff ones' sweep) and the
    DAS3 study (checks against OpenSim; the paper's own measure); on the two other path sets
    Rosenbrock-1's sweep and the study."""
    out = []
    for sw in _all_methods("das3", DAS3_IMPLICIT_STEPS, "paper000", 1, 3600.0, mujoco_steps=DAS3_MUJOCO_STEPS):
        if sw.form == "explicit":
            sw = replace(sw, steps=DAS3_EXPLICIT_STEPS)
        out.append(sw)
    matlab = tuple((m, 1e-3, 1e-6) for m in ("scipy_rk23", "scipy_rk45", "scipy_dop853"))
    out.append(AdaptiveStudy(problems=("das3",), scenario="paper000",
                             methods=("cvodes_bdf", "idas", "scipy_radau", "scipy_bdf"),
                             tolerances=(1e-3, 1e-4, 1e-6, 1e-8), runs=matlab, time_limit=1800.0))
    out.append(Das3Study())
    # the other path sets side by side (issue 41): Rosenbrock-1's stability limit and real-time
    # factor, and the study (the paths against OpenSim, ode23's mean step, Rosenbrock-1 at 3 ms)
    for variant in ("das3_2019", "das3_osim"):
        out.append(Sweep(variant, "implicit", "rosenbrock1", DAS3_IMPLICIT_STEPS, "paper000", 1, 3600.0))
        out.append(Das3Study(problem=variant))
    return out


STIFF_ARM_EXPLICIT_STEPS = {"explicit_euler": steps_125(1e-6, 1e-3), "rk4": steps_125(2e-6, 1e-3)}
STIFF_ARM_MUJOCO_STEPS = (2e-6, 5e-6, 1e-5, 1e-4, 1e-3)
STIFF_ARM_IMPLICIT_STEPS = tuple(sorted(steps_125(1e-5, 2e-2) + (3e-3, 6e-3)))


def nightly() -> list[Item]:
    sweeps = []
    # The built-in problems on the full grid (stiff_arm on paper 000's test, below; the
    # imported ones with the chain family).
    for problem in [p for p in PROBLEMS if p != "stiff_arm" and not is_imported(p)]:
        sweeps += _all_methods(problem, steps_125(1e-5, 2e-2), repeats=3)
    # The scaling study (and paper 000's test on myoarm): the chain family and MyoSuite's
    # models on paper 000's 4 s test; the MyoSuite models need --data (else: skipped).
    imported = [p for p in PROBLEMS if is_imported(p) and p not in SCALING_CHAINS]
    for problem in SCALING_CHAINS + MYOSUITE_MODELS + tuple(imported):
        sweeps += _imported_sweeps(problem)
    sweeps.append(ScalingStudy(SCALING_CHAINS + MYOSUITE_MODELS, scenario="ramp", compare_ad=True))
    # Every adaptive solver over rtol 1e-2..1e-10 on every built-in problem.
    sweeps.append(AdaptiveStudy(problems=("kick", "kick_compliant", "single_mtu", "stiff_arm") + SCALING_CHAINS,
                                time_limit=60.0))
    sweeps.append(StiffnessStudy(problems=("kick", "kick_compliant", "single_mtu", "stiff_arm") + SCALING_CHAINS))
    for sw in _all_methods("stiff_arm", STIFF_ARM_IMPLICIT_STEPS, "ramp", 3, 1500.0,
                           mujoco_steps=STIFF_ARM_MUJOCO_STEPS):
        if sw.method in STIFF_ARM_EXPLICIT_STEPS:
            sw = Sweep(sw.problem, sw.form, sw.method, STIFF_ARM_EXPLICIT_STEPS[sw.method],
                       sw.scenario, sw.repeats, sw.time_limit)
        sweeps.append(sw)
    # gait2d with gait2d's stiff contact (issue 40): every method in all three forms on its
    # landing (the contact made for collocation: the toes touch down at 8 ms, where every
    # explicit method and MuJoCo's matched variant stop at any step tried, down to 0.1 us).
    for problem in NIGHTLY_PROBLEMS:
        sweeps += _all_methods(problem, steps_125(1e-6, 1e-2), time_limit=600.0)
    # Paper 000 on its own model, DAS3 (needs --data; skipped without it).
    sweeps += das3_items()
    # Paper 001 (Tables 1-4, Fig. 4): 100 and 200 LGR intervals, both starts, both bounds,
    # formulation 3 over the other transcriptions. The OpenSim problems need --data.
    # Evaluation modes measured on gait10dof18musc (formulation 3, arbitrary start, median
    # solve CPU): 2.83 s in the MX VM, 1.54 s expanded, 0.96 s compiled (compile 7.8 s
    # once, then cached); the kick's small NLPs build fastest expanded.
    sweeps.append(RedundancyStudy("kick_redundancy", paper_configs(), n_intervals=100, compile="expand"))
    sweeps.append(RedundancyStudy("gait10dof18musc_redundancy", paper_configs(sensitivity=True),
                                  n_intervals=100, compile="jit"))
    sweeps.append(CostateStudy(meshes=(5, 10, 20, 40, 80)))
    # 400 uniform intervals stand in for GPOPS-II's mesh refinement: at 100 the costate at t0
    # misses the initial boundary layer (hamstrings: -0.01067 vs dJ/da -0.01051; at 400 both
    # -0.01084).
    sweeps.append(PostOptimalityStudy("gait10dof18musc_redundancy", n_intervals=400))
    sweeps.append(LimitStudy("gait10dof18musc_redundancy", n_intervals=100))
    sweeps.append(KickStudy(grid_points=(10, 20, 40, 60, 100), repeats=3, compile="jit"))
    # Paper 000's gait experiment: the able-bodied model from the data, standing, zeros and
    # five random starts, the prosthesis from the able-bodied solution; BioMAC's backward
    # Euler and the paper's midpoint rule, 50 intervals (minutes per solve).
    # Every converged solve's sensitivity to speed from its multipliers against differences.
    sweeps.append(GaitTrackingStudy(schemes=("backward_euler", "midpoint"), meshes=(50,),
                                    starts=("data", "standing", "zeros") + tuple(f"random{k}" for k in range(1, 6)),
                                    speed_delta=0.01))
    # Winter's duration free (paper 000's option): the able-bodied model from the data at 50
    # intervals, the gait cycle within 0.8-1.6 s at Winter's speed.
    sweeps.append(GaitTrackingStudy(scenarios=("able_bodied",), meshes=(50,), starts=("data",),
                                    free_duration=(0.8, 1.6), speed_delta=0.01))
    # Its mesh convergence (issue 40's study 2) and open-loop replays: the able-bodied model from
    # the data at 25, 50, 100 and 200 intervals, each against the finest.
    sweeps.append(GaitTrackingStudy(scenarios=("able_bodied",), meshes=(25, 50, 100, 200), starts=("data",),
                                    replays=("local", "open_loop"), speed_delta=0.01))
    # Transcriptions and forms side by side (issue 40's study 3): every scheme on both forms,
    # 25 intervals, from the data and from backward Euler's solution (from the data only
    # backward Euler on the implicit form converged here; docs/results/2026-12-24-gait2d.md),
    # 10 minutes each at most; the costate check (dJ*/dv) per transcription that converges.
    sweeps.append(GaitTrackingStudy(scenarios=("able_bodied",), schemes=tuple(SCHEMES),
                                    forms=("implicit", "explicit"), meshes=(25,), starts=("data", "backward_euler"),
                                    time_limit=600.0, speed_delta=0.01))
    # OpenSim models as written against OpenSim's own simulation of the file (issue 41: the
    # native variant's model-form error, and OpenSim's integrators); needs --data.
    sweeps.append(OpenSimNativeStudy())
    # The solver axis (issue 16): every solver and evaluation mode on the kick's NLPs at 60
    # points, and on the redundancy NLPs of the gait models (SPRAL took 600 s for 54
    # iterations on gait2392, so only MUMPS there).
    # Both with IPOPT's exact Hessian and L-BFGS (issue 40's solver axis).
    sweeps.append(SolverStudy("kick_time_optimal", schemes=tuple(SCHEMES), sizes=(60,),
                              compiles=("none", "expand", "jit"), generic_max_variables=900,
                              hessians=("exact", "limited-memory")))
    sweeps.append(SolverStudy("gait10dof18musc_redundancy", schemes=("lgr3",), sizes=(100,),
                              solvers=("ipopt", "ipopt-spral"), compiles=("expand", "jit"),
                              hessians=("exact", "limited-memory")))
    # The solver axis on paper 000's gait tracking (25 intervals, backward Euler, from the
    # data): L-BFGS (the gait study's) and the exact Hessian, MUMPS and SPRAL, expanded and
    # compiled; FATROP's generic mode is over its size limit (a skipped row). FATROP on the
    # stage-ordered transcription is not in it: on this NLP (even at 5 intervals) it did not
    # finish its first iteration in 120 s (measured 2026-12-25), and FATROP has no time limit
    # to make that a timeout row.
    sweeps.append(SolverStudy("gait2d_tracking", forms=("implicit",), schemes=("backward_euler",), sizes=(25,),
                              solvers=("ipopt", "ipopt-spral", "fatrop"), compiles=("expand", "jit"),
                              hessians=("limited-memory", "exact"), repeats=1, time_limit=900.0,
                              generic_max_variables=900))
    sweeps.append(SolverStudy("gait2392_redundancy", schemes=("lgr3",), sizes=(100,), solvers=("ipopt",),
                              compiles=("none", "jit"), repeats=1, time_limit=900.0))
    sweeps.append(ActivationCheckStudy())
    sweeps.append(MocoComparisonStudy())
    sweeps.append(MocoPeerTestStudy())
    sweeps.append(RedundancyStudy("gait2392_redundancy", paper_configs(transcriptions=(), sensitivity=True),
                                  n_intervals=100, repeats=1, time_limit=900.0))
    return sweeps


#: Suites by name.
SUITES = {
    "quick": quick,
    "nightly": nightly,
}


def get_suite(name: str) -> list[Item]:
    if name not in SUITES:
        raise ValueError(f"unknown suite {name!r}; valid suites: {', '.join(SUITES)}")
    return SUITES[name]()
