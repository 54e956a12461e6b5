"""A form's functions as compiled C: the kernels of the compiled backend.

:func:`form_kernels` generates C for a form's functions with CasADi's code generator,
compiles them once into a shared library (:mod:`formulations.kernels.compiler`: cached on disk,
keyed by the generated code, compiler, flags and versions) and loads it. Which functions
are kernels depends on the form:

==========  ==========================================================================
form        kernels (CasADi Function -> kind)
==========  ==========================================================================
explicit    ``rhs``: ``checked_rhs`` (x, u) -> (xdot, n_unconverged);
            ``guard``: (x) -> muscles whose explicit-form guard is active
implicit    ``jacobians``: (x, xdot, u) -> (f, df/dx, df/dxdot, df/du) (the step loops
            assemble iteration matrices c_x df/dx + df/dxdot from it);
            ``residual``: (x, xdot, u) -> f;
            ``linsol``: (G, b) -> G \\ b by CasADi's sparse QR, in the iteration matrix's
            pattern: generated so that the library carries CasADi's QR factorisation and
            solve as C functions (``<unit>_qr``, ``<unit>_qr_solve``), which the compiled
            step loops call separately (factorise once, solve per stage)
mujoco      ``forces`` (built by :mod:`formulations.mujoco.builtin`)
==========  ==========================================================================

A kernel may also be a :class:`CKernel`: C written around generated code (the implicit
forms' Jacobians and residual with the polynomial paths in tables,
:mod:`formulations.kernels.path_tables`); it is called and loaded like any other.

Each :class:`Kernel` carries the C entry point (for the step loops and MuJoCo callbacks,
which call it through :c:type:`msk_kernel` in ``msk_kernel.h``), its work arrays, the
sparsity of its matrix outputs, and the same code as a ``casadi.external`` Function for
calls from Python. A Function CasADi cannot generate C for (e.g. one embedding CasADi's
'newton' rootfinder) raises :class:`KernelUnavailable`; callers fall back to the VM.
"""

from __future__ import annotations

import ctypes
import threading
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from . import compiler

#: Where msk_kernel.h, the interface every C caller of a kernel includes, lives.
C_SOURCES = Path(__file__).resolve().parent


class KernelUnavailable(RuntimeError):
    """A form's functions cannot be compiled (no compiler, or no C generator for them)."""


class MskKernel(ctypes.Structure):
    """``msk_kernel`` of msk_kernel.h."""

    _fields_ = [("fn", ctypes.c_void_p), ("arg", ctypes.c_void_p), ("res", ctypes.c_void_p),
                ("iw", ctypes.c_void_p), ("w", ctypes.c_void_p)]


@dataclass(eq=False)
class Kernel:
    """One compiled function.

    Attributes
    ----------
    kind : str
    function : casadi.Function
        The compiled code loaded back through ``casadi.external``.
    address : int
        The C entry point.
    sparsity_out : list of (nrow, ncol, colind int64 array, row int64 array)
    struct : MskKernel
        Entry point plus work arrays, ready to hand to C.
    """

    kind: str
    function: ca.Function
    address: int
    sparsity_out: list
    struct: MskKernel
    _keep: list = field(default_factory=list, repr=False)

    def nnz_out(self, i: int) -> int:
        return int(self.sparsity_out[i][2][-1])

    @property
    def work_doubles(self) -> int:
        """Size of its work vector ``w``, doubles."""
        return int(self._keep[3].size)


@dataclass(eq=False)
class KernelLibrary:
    """The compiled kernels of one form (see module docstring)."""

    label: str
    library: compiler.BuiltLibrary
    kernels: dict
    generate_s: float
    unit: str = ""
    handle: object = None
    #: Implicit forms: the pattern of c_x df/dx + c_xdot df/dxdot (None for explicit forms).
    iteration_pattern: object = None
    flags: tuple = ()
    code_bytes: int = 0

    def qr_entry_points(self) -> tuple[int, int]:
        """Addresses of CasADi's generated sparse QR factorisation and solve in this library."""
        if "linsol" not in self.kernels:
            raise KernelUnavailable(f"{self.label}: no sparse QR in this library (explicit form)")
        return tuple(ctypes.cast(getattr(self.handle, f"{self.unit}_{name}"), ctypes.c_void_p).value
                     for name in ("qr", "qr_solve"))

    @property
    def compile_s(self) -> float:
        return self.library.compile_s

    @property
    def from_cache(self) -> bool:
        return self.library.from_cache

    def __getitem__(self, kind: str) -> Kernel:
        return self.kernels[kind]


@dataclass(frozen=True)
class CKernel:
    """A kernel whose C entry point is written around generated code.

    Attributes
    ----------
    signature : casadi.Function
        What the entry point computes: its name is the entry point's, its inputs and
        outputs (and their sparsity) the entry point's; it is not itself compiled.
    generated : tuple of casadi.Function
        Functions CasADi generates C for, which ``source`` calls.
    source : str
        C placed after the generated code (it may use CasADi's ``casadi_real``,
        ``casadi_int`` and ``CASADI_SYMBOL_EXPORT``).
    operations : dict
        What the hand-written part executes per call (``flops``, ``table_bytes``), for
        :mod:`bench.methods.roofline`; the generated part is counted from ``generated``.
    """

    signature: ca.Function
    generated: tuple
    source: str
    operations: dict = field(default_factory=dict)


def delegated_metadata(entry: str, core: str, n_in: int, also=()) -> str:
    """C for the CasADi metadata functions of a hand-written ``entry`` (a
    :class:`CKernel`'s) that computes what generated ``core`` does with ``core``'s first
    ``n_in`` inputs: memory and reference counting, input and output counts, names and
    sparsity, all ``core``'s (reference counts also of the generated functions ``also``).
    ``entry`` and ``entry_work`` are the caller's to write."""
    refs = [core, *also]
    incref = " ".join(f"{c}_incref();" for c in refs)
    decref = " ".join(f"{c}_decref();" for c in refs)
    return f"""CASADI_SYMBOL_EXPORT int {entry}_checkout(void) {{ return {core}_checkout(); }}
CASADI_SYMBOL_EXPORT void {entry}_release(int mem) {{ {core}_release(mem); }}
CASADI_SYMBOL_EXPORT void {entry}_incref(void) {{ {incref} }}
CASADI_SYMBOL_EXPORT void {entry}_decref(void) {{ {decref} }}
CASADI_SYMBOL_EXPORT casadi_int {entry}_n_in(void) {{ return {n_in}; }}
CASADI_SYMBOL_EXPORT casadi_int {entry}_n_out(void) {{ return {core}_n_out(); }}
CASADI_SYMBOL_EXPORT casadi_real {entry}_default_in(casadi_int i) {{ return {core}_default_in(i); }}
CASADI_SYMBOL_EXPORT const char* {entry}_name_in(casadi_int i) {{ return i < {n_in} ? {core}_name_in(i) : 0; }}
CASADI_SYMBOL_EXPORT const char* {entry}_name_out(casadi_int i) {{ return {core}_name_out(i); }}
CASADI_SYMBOL_EXPORT const casadi_int* {entry}_sparsity_in(casadi_int i) {{ return i < {n_in} ? {core}_sparsity_in(i) : 0; }}
CASADI_SYMBOL_EXPORT const casadi_int* {entry}_sparsity_out(casadi_int i) {{ return {core}_sparsity_out(i); }}
"""


def _c_name(fn: ca.Function) -> str:
    return fn.name()


def _load_kernel(lib: ctypes.CDLL, path: Path, kind: str, fn: ca.Function) -> Kernel:
    name = _c_name(fn)
    entry = getattr(lib, name)
    work = getattr(lib, f"{name}_work")
    work.restype = ctypes.c_int
    sizes = [ctypes.c_longlong() for _ in range(4)]
    work(*[ctypes.byref(s) for s in sizes])
    sz_arg, sz_res, sz_iw, sz_w = (max(int(s.value), 1) for s in sizes)
    arg = (ctypes.c_void_p * sz_arg)()
    res = (ctypes.c_void_p * sz_res)()
    iw = np.zeros(sz_iw, dtype=np.int64)
    w = np.zeros(sz_w)
    struct = MskKernel(ctypes.cast(entry, ctypes.c_void_p).value, ctypes.addressof(arg),
                       ctypes.addressof(res), iw.ctypes.data, w.ctypes.data)
    sparsity = []
    for i in range(fn.n_out()):
        sp = fn.sparsity_out(i)
        colind, row = sp.get_ccs()
        sparsity.append((sp.size1(), sp.size2(), np.asarray(colind, dtype=np.int64),
                         np.asarray(row, dtype=np.int64)))
    external = ca.external(name, str(path))
    return Kernel(kind=kind, function=external, address=struct.fn, sparsity_out=sparsity,
                  struct=struct, _keep=[arg, res, iw, w])


_LOCK = threading.Lock()
_LOADED: dict = {}


def compile_functions(label: str, functions: dict, *, directory=None, flags=None) -> KernelLibrary:
    """Generate, compile (or find in the cache) and load ``functions`` (kind -> Function).

    ``flags``: the compiler flags (default :func:`formulations.kernels.compiler.flags_for` the
    code's size); they are part of the cache key and recorded in :attr:`KernelLibrary.flags`.

    Raises :class:`KernelUnavailable` when there is no compiler or CasADi cannot generate
    C for one of the functions; the message says which and why.
    """
    import time

    start = time.perf_counter()
    unit = f"{label}_kernels"
    cg = ca.CodeGenerator(f"{unit}.c", {"with_header": False})
    try:
        for fn in functions.values():
            for part in (fn.generated if isinstance(fn, CKernel) else (fn,)):
                cg.add(part)
        code = cg.dump() + "".join(fn.source for fn in functions.values() if isinstance(fn, CKernel))
    except RuntimeError as exc:
        raise KernelUnavailable(f"CasADi cannot generate C for {label}'s functions: "
                                f"{str(exc).splitlines()[-1][:300]}") from None
    # For a part without a C generator (e.g. CasADi's 'newton' rootfinder) CasADi writes an
    # #error line instead of failing: report that before the compiler does.
    errors = [line.strip().removeprefix("#error").strip() for line in code.splitlines()
              if line.lstrip().startswith("#error")]
    if errors:
        raise KernelUnavailable(f"CasADi cannot generate C for {label}'s functions: {errors[0]}")
    generate_s = time.perf_counter() - start
    vector = any(isinstance(fn, CKernel) for fn in functions.values())
    flags = tuple(flags) if flags is not None else compiler.flags_for(len(code), vector)
    try:
        built = compiler.build_library(f"{label}-kernels", {f"{unit}.c": code},
                                       directory=directory, flags=flags)
    except compiler.CompilerUnavailable as exc:
        raise KernelUnavailable(str(exc)) from None
    with _LOCK:
        lib = _LOADED.get(built.path)
        if lib is None:
            try:
                lib = _LOADED[built.path] = compiler.open_library(built.path)
            except compiler.CompilerUnavailable as exc:
                raise KernelUnavailable(str(exc)) from None
    kernels = {kind: _load_kernel(lib, built.path, kind, fn.signature if isinstance(fn, CKernel) else fn)
               for kind, fn in functions.items()}
    return KernelLibrary(label=label, library=built, kernels=kernels, generate_s=generate_s,
                         unit=unit, handle=lib, flags=flags, code_bytes=len(code))


def form_functions(form) -> dict:
    """The functions of ``form`` that the compiled step loops call (kind -> Function)."""
    needed = {"explicit": ("checked_rhs", "guard"), "implicit": ("newton", "jacobians", "residual")}
    missing = [a for a in needed.get(form.kind, ()) if not isinstance(getattr(form, a, None), ca.Function)]
    if missing:
        raise KernelUnavailable(f"form {getattr(form, 'name', type(form).__name__)!r} has no CasADi "
                                f"{', '.join(missing)} to compile (build it with formulations.forms.builders)")
    if form.kind == "explicit":
        return {"rhs": form.checked_rhs, "guard": form.guard}
    if form.kind == "implicit":
        sp = form.newton.sparsity_out(1)
        G, b = ca.MX.sym("G", sp), ca.MX.sym("b", sp.size1())
        linsol = ca.Function(f"{form.newton.name()}_linsol", [G, b], [ca.solve(G, b, "qr")])
        functions = {"jacobians": form.jacobians, "residual": form.residual, "linsol": linsol}
        tabled = getattr(form, "tabled_kernels", None)
        functions.update(tabled() if tabled is not None else {})
        return functions
    raise ValueError(f"form kind {form.kind!r} has no generic kernels; the MuJoCo form builds "
                     f"its own (formulations.mujoco.builtin)")


def form_kernels(form, *, directory=None) -> KernelLibrary:
    """The compiled kernels of an explicit or implicit form, built once per process."""
    cached = getattr(form, "_kernels", None)
    if cached is not None and (directory is None or cached.library.path.parent == Path(directory)):
        return cached
    functions = form_functions(form)
    lib = compile_functions(f"{form.name}_{form.kind}", functions, directory=directory)
    if form.kind == "implicit":
        lib.iteration_pattern = form.newton.sparsity_out(1)
    object.__setattr__(form, "_kernels", lib)
    return lib


class NoKernels:
    """Stands in for a :class:`KernelLibrary` where a form has nothing to compile (a MuJoCo
    model on its own muscles)."""

    compile_s = 0.0
    generate_s = 0.0
    from_cache = True
    library = None


NO_KERNELS = NoKernels()
