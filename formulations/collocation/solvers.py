"""NLP solvers and how the NLP's functions are evaluated: the two axes of a collocation solve.

**Solvers** (:data:`NLP_SOLVERS`, chosen by name with ``solver=``):

``ipopt``
    IPOPT with MUMPS, the linear solver of CasADi's wheels (paper 001's settings).
``ipopt-spral``
    IPOPT with SPRAL (built into CasADi 3.8's wheel). Measured here: 3-6x MUMPS's time per
    iteration on the time-optimal kick, 16-27x on gait2392 (``../shared/README.md``).
``fatrop``
    FATROP, CasADi's bundled interior-point solver for optimal control, on the by-kind
    transcription (:func:`~.transcribe.transcribe`: all states, then all controls,
    neighbouring nodes coupled implicitly): it runs in its generic mode (one dense stage),
    a correct solve without the structure.
``fatrop-stages``
    FATROP on the stage-ordered transcription (:mod:`.stages`: explicit gaps
    x_{k+1} = x_k + h v_k, the ends' coupling carried as copied states) with CasADi's
    structure detection, so its Riccati recursion exploits the stages. One-step schemes
    only (backward Euler, midpoint).
``madnlp``
    MadNLP, where CasADi was built with it (not in the 3.8.2 wheel: recorded as skipped).

**Evaluation** (``compile=``, :data:`COMPILE_MODES`):

``none``
    CasADi's MX virtual machine over the mapped per-point functions (fastest to build).
``expand``
    The whole NLP expanded to scalar SX form: faster evaluations, slower build.
``jit``
    The NLP's functions (objective, constraints, their gradient, Jacobian and the Hessian
    of the Lagrangian) generated as C by CasADi, compiled with the system compiler at -O1
    and loaded back (``nlpsol`` from the shared library). Libraries are cached by a hash of
    their source (:mod:`formulations.kernels.compiler`), so a second build of the same NLP compiles
    nothing; the compile time is recorded apart from the solve.
``auto``
    ``jit`` from :data:`JIT_FROM_VARIABLES` free variables where a compiler exists, else
    ``none``. Measured here (median solve CPU): gait10dof18musc's redundancy NLP (11 718
    variables) 2.83 s in the VM, 1.54 s expanded, 0.96 s compiled (compile 7.8 s, once);
    gait2392's (53 186) 71 s VM, 39 s compiled (evaluations 22.7 s -> 4.8 s; compile 54 s,
    once). Small NLPs solve in well under a second in any mode, where a compile of 4-6 s
    (time-optimal kick, 60 points) only pays across runs.
"""

from __future__ import annotations

import functools
import os
import tempfile
import time
from dataclasses import dataclass, field

import casadi as ca

from ..kernels import compiler


class SolverUnavailable(RuntimeError):
    """The named solver is not part of this CasADi build, or cannot solve here."""


@dataclass(frozen=True)
class NlpSolver:
    """One solver choice: a CasADi ``nlpsol`` plugin and the options that make it this one."""

    name: str
    plugin: str
    description: str
    #: Plugin options fixed by this choice (e.g. IPOPT's linear solver).
    options: dict = field(default_factory=dict)
    #: The transcription's order: ``by_kind`` or ``stages`` (:mod:`.stages`).
    layout: str = "by_kind"

    @property
    def is_ipopt(self) -> bool:
        return self.plugin == "ipopt"


#: Solvers by name (see the module docstring).
NLP_SOLVERS: dict[str, NlpSolver] = {s.name: s for s in (
    NlpSolver("ipopt", "ipopt", "IPOPT with MUMPS", {"linear_solver": "mumps"}),
    NlpSolver("ipopt-spral", "ipopt", "IPOPT with SPRAL", {"linear_solver": "spral"}),
    NlpSolver("fatrop", "fatrop", "FATROP (generic mode: the transcription is not stage-ordered)"),
    NlpSolver("fatrop-stages", "fatrop", "FATROP on the stage-ordered transcription (its structure exploited)",
              layout="stages"),
    NlpSolver("madnlp", "madnlp", "MadNLP"),
)}
DEFAULT_SOLVER = "ipopt"
COMPILE_MODES = ("auto", "none", "expand", "jit")
#: ``compile="auto"`` compiles NLPs with at least this many variables (see module docstring).
JIT_FROM_VARIABLES = 10_000


def get_solver(name: str) -> NlpSolver:
    """The solver called ``name``; a ValueError naming the valid ones otherwise."""
    if name not in NLP_SOLVERS:
        raise ValueError(f"unknown NLP solver {name!r}; valid solvers: {', '.join(NLP_SOLVERS)} "
                         f"(available in this CasADi build: {', '.join(available_solvers()) or 'none'})")
    return NLP_SOLVERS[name]


@functools.lru_cache(maxsize=None)
def unavailable_reason(name: str) -> str | None:
    """Why solver ``name`` cannot run here, or None when it can.

    A plugin missing from the CasADi build is reported by CasADi itself; IPOPT's linear
    solvers are checked by solving a one-variable NLP (IPOPT reports an unknown or
    unloadable linear solver only when it solves).
    """
    s = get_solver(name)
    if not ca.has_nlpsol(s.plugin):
        return f"CasADi {ca.__version__} was built without the {s.plugin!r} NLP solver plugin"
    if s.is_ipopt:
        x = ca.SX.sym("x")
        probe = ca.nlpsol("probe", "ipopt", {"x": x, "f": (x - 1) ** 2},
                          {"print_time": False, "ipopt": dict(s.options, print_level=0, sb="yes")})
        probe(x0=0)
        status = probe.stats().get("return_status")
        if status != "Solve_Succeeded":
            return (f"IPOPT in CasADi {ca.__version__} cannot use linear solver "
                    f"{s.options.get('linear_solver')!r} (probe NLP: {status})")
    return None


def available_solvers() -> list[str]:
    """The names in :data:`NLP_SOLVERS` that run in this environment."""
    return [n for n in NLP_SOLVERS if unavailable_reason(n) is None]


def require_solver(name: str) -> NlpSolver:
    """The solver ``name``; ValueError if unknown, :class:`SolverUnavailable` if not here."""
    s = get_solver(name)
    reason = unavailable_reason(name)
    if reason is not None:
        raise SolverUnavailable(f"NLP solver {name!r} is not available: {reason}; available: "
                                f"{', '.join(available_solvers())}")
    return s


def resolve_compile(mode: str, n_variables: int) -> str:
    """``mode`` with ``auto`` resolved for an NLP of ``n_variables`` (see module docstring)."""
    if mode not in COMPILE_MODES:
        raise ValueError(f"unknown compile mode {mode!r}; valid modes: {', '.join(COMPILE_MODES)}")
    if mode != "auto":
        return mode
    return "jit" if n_variables >= JIT_FROM_VARIABLES and compiler.compiler_available() else "none"


def plugin_options(s: NlpSolver, options: dict, time_limit: float | None) -> dict:
    """The ``nlpsol`` options of solver ``s`` from the shared settings.

    ``options`` holds IPOPT option names (the suite's settings are stated in IPOPT's
    terms); for other solvers the tolerance and iteration cap are carried over under
    their own names and the rest is dropped (it has no meaning there).
    """
    if s.is_ipopt:
        opts = dict(options, **s.options)
        if time_limit is not None:
            opts["max_wall_time"] = float(time_limit)
        return {"ipopt": opts}
    if s.plugin == "fatrop":
        return {"fatrop": {"tol": float(options.get("tol", 1e-6)),
                           "max_iter": int(options.get("max_iter", 2000)), "print_level": 0},
                "structure_detection": "auto" if s.layout == "stages" else "none"}
    if s.plugin == "madnlp":  # pragma: no cover - not in the CasADi wheels used here
        return {"madnlp": {"tol": float(options.get("tol", 1e-6)), "max_iter": int(options.get("max_iter", 2000)),
                           "print_level": 5}}
    return {}


@dataclass(frozen=True)
class CompiledNlp:
    """An NLP solver whose functions run from a compiled library."""

    solver: ca.Function
    generate_s: float
    compile_s: float
    from_cache: bool


def compiled_nlpsol(label: str, plugin: str, nlp: dict, options: dict) -> CompiledNlp:
    """``nlpsol`` with the NLP's functions generated as C, compiled once (cached) and loaded.

    Raises :class:`~formulations.kernels.compiler.CompilerUnavailable` without a working compiler.
    """
    t0 = time.perf_counter()
    proto = ca.nlpsol(label, plugin, nlp, dict(options, print_time=False))
    with tempfile.TemporaryDirectory(prefix="mskbench-nlp-") as tmp:
        cwd = os.getcwd()
        os.chdir(tmp)  # CasADi writes generated code to the working directory
        try:
            proto.generate_dependencies(f"{label}.c", {"with_header": False})
            code = open(f"{label}.c").read()
        finally:
            os.chdir(cwd)
    generate_s = time.perf_counter() - t0
    # -O1: gcc's -O2 took 1.7x as long on these sources for no faster solve (kick, 60
    # points: 4.9 vs 8.4 s to compile, 0.178 vs 0.179 s to solve).
    built = compiler.build_library(f"{label}-nlp", {f"{label}.c": code},
                                   flags=("-O1", "-ffp-contract=off", "-fPIC", "-shared"))
    solver = ca.nlpsol(label, plugin, str(built.path), dict(options, print_time=False))
    return CompiledNlp(solver, generate_s, built.compile_s, built.from_cache)
