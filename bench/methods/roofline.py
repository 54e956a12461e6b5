"""How close each kernel comes to what this machine can do: operations counted, the rate
achieved beside the measured peak, and what bounds it.

- :func:`count_operations`: a CasADi SX Function's generated C is one statement per
  instruction of the Function's algorithm, so its operations are counted exactly from it:
  ``flops`` (add, subtract, multiply, divide, negate, square, twice), ``transcendental``
  (sin, cos, exp, log, tanh, sqrt, pow, ...; each one call) and ``other`` (comparisons,
  min/max, if_else, abs).
- :func:`machine_peak` (``peak.c``, once per process): scalar multiply-add in independent
  chains without fused multiply-add (the most CasADi's straight-line scalar code compiled
  ``-ffp-contract=off`` can reach), the same vectorised (``-O3 -march=native``), the read
  bandwidth of main memory, and the L2 cache size the OS reports.
- :func:`roofline`: a kernel's achieved GFLOP/s, its share of the scalar peak, the bytes of
  machine code one call runs through (the library's ``.text`` shared out over its kernels by
  instruction count) and the bound: ``flops`` at half the scalar peak or more; else
  ``instruction fetch`` when that code is larger than L2 (straight-line code executes each
  instruction once per call, so every call streams it from L3 or memory); else
  ``latency`` (dependency chains of scalar operations). The kernels' data (work vectors of
  a few thousand doubles) fit in L1/L2, so data memory is not what bounds them; the work
  vector size is recorded beside. A kernel with a hand-written part (the path tables of
  :mod:`formulations.kernels.path_tables`) adds that part's executed flops and the tables it reads
  (``extra``); its tables are vectorised, so its rate may pass the scalar peak.
"""

from __future__ import annotations

import ctypes
import functools
import struct
from pathlib import Path

import casadi as ca

from mskbench.formulations.kernels import compiler

HERE = Path(__file__).resolve().parent
#: Flags of the peak measurement: the vector peak needs the machine's own instructions.
PEAK_FLAGS = ("-O3", "-march=native", "-ffp-contract=off", "-fPIC", "-shared")
#: Seconds of CPU each peak figure is measured over.
PEAK_SECONDS = 0.3

_FLOPS = {"OP_ADD", "OP_SUB", "OP_MUL", "OP_DIV", "OP_NEG", "OP_SQ", "OP_TWICE", "OP_INV"}
_TRANSCENDENTAL = {"OP_SIN", "OP_COS", "OP_TAN", "OP_EXP", "OP_LOG", "OP_POW", "OP_CONSTPOW", "OP_SQRT",
                   "OP_TANH", "OP_SINH", "OP_COSH", "OP_ASIN", "OP_ACOS", "OP_ATAN", "OP_ATAN2", "OP_ERF",
                   "OP_LOG1P", "OP_EXPM1", "OP_HYPOT", "OP_ASINH", "OP_ACOSH", "OP_ATANH"}
_OTHER = {"OP_LT", "OP_LE", "OP_EQ", "OP_NE", "OP_NOT", "OP_AND", "OP_OR", "OP_IF_ELSE_ZERO", "OP_FMIN",
          "OP_FMAX", "OP_FABS", "OP_SIGN", "OP_COPYSIGN", "OP_FLOOR", "OP_CEIL", "OP_FMOD", "OP_REMAINDER"}


def _codes(names) -> set:
    return {getattr(ca, n) for n in names if hasattr(ca, n)}


def count_operations(fn: ca.Function) -> dict:
    """Operations of SX Function ``fn`` by class (see module docstring)."""
    if not fn.is_a("SXFunction"):
        raise ValueError(f"count_operations needs an SX Function, got {fn.class_name()} {fn.name()!r}")
    flops, trans, other = _codes(_FLOPS), _codes(_TRANSCENDENTAL), _codes(_OTHER)
    out = {"flops": 0, "transcendental": 0, "other": 0, "instructions": fn.n_instructions()}
    for k in range(fn.n_instructions()):
        op = fn.instruction_id(k)
        if op in flops:
            out["flops"] += 1
        elif op in trans:
            out["transcendental"] += 1
        elif op in other:
            out["other"] += 1
    return out


def text_bytes(path) -> int:
    """Size of the ``.text`` section (machine code) of an ELF-64 shared library, bytes."""
    data = Path(path).read_bytes()
    if data[:4] != b"\x7fELF" or data[4] != 2:
        raise ValueError(f"{path} is not an ELF-64 file")
    shoff, = struct.unpack_from("<Q", data, 0x28)
    shentsize, shnum, shstrndx = struct.unpack_from("<HHH", data, 0x3A)
    def section(i):
        return struct.unpack_from("<IIQQQQIIQQ", data, shoff + i * shentsize)
    names_off = section(shstrndx)[4]
    for i in range(shnum):
        sh = section(i)
        name = data[names_off + sh[0]:data.index(b"\0", names_off + sh[0])]
        if name == b".text":
            return int(sh[5])
    return 0


def l2_bytes() -> int | None:
    """The L2 cache of CPU 0 as the OS reports it, bytes (None where it does not)."""
    base = Path("/sys/devices/system/cpu/cpu0/cache")
    for idx in sorted(base.glob("index*")) if base.is_dir() else ():
        try:
            if (idx / "level").read_text().strip() == "2" and (idx / "type").read_text().strip() != "Instruction":
                size = (idx / "size").read_text().strip().upper()
                mult = {"K": 1 << 10, "M": 1 << 20}.get(size[-1], 1)
                return int(size.rstrip("KM")) * mult
        except (OSError, ValueError):
            continue
    return None


@functools.lru_cache(maxsize=None)
def machine_peak() -> dict:
    """This machine's measured peaks (see module docstring), once per process."""
    sources = {"peak.c": (HERE / "peak.c").read_text()}
    built = compiler.build_library("msk-peak", sources, flags=PEAK_FLAGS)
    lib = compiler.load_library(built, {n: (ctypes.c_double, [ctypes.c_double, ctypes.c_void_p])
                                        for n in ("msk_peak_scalar", "msk_peak_vector", "msk_read_bandwidth")})
    sink = ctypes.c_double()
    return {"scalar_gflops": lib.msk_peak_scalar(PEAK_SECONDS, ctypes.byref(sink)),
            "vector_gflops": lib.msk_peak_vector(PEAK_SECONDS, ctypes.byref(sink)),
            "memory_read_gbs": lib.msk_read_bandwidth(PEAK_SECONDS, ctypes.byref(sink)),
            "l2_bytes": l2_bytes()}


def roofline(fn: ca.Function, seconds_per_call: float, code_bytes: float, work_doubles: int,
             peak: dict | None = None, extra: dict | None = None) -> dict:
    """A kernel's operations, achieved rate and bound (see module docstring).

    Parameters
    ----------
    fn : casadi.Function (SX)
    seconds_per_call : float
        Its measured CPU time per call.
    code_bytes : float
        Machine code one call runs through, bytes.
    work_doubles : int
        Its work vector, doubles.
    extra : dict, optional
        A hand-written part called beside ``fn`` (:class:`formulations.kernels.library.CKernel`'s
        ``operations``: ``flops`` added to the count, ``table_bytes`` to the data read).
    """
    peak = peak or machine_peak()
    ops = count_operations(fn)
    extra = extra or {}
    ops["flops"] += int(extra.get("flops", 0))
    gflops = ops["flops"] / seconds_per_call * 1e-9 if seconds_per_call > 0 else float("nan")
    share = gflops / peak["scalar_gflops"]
    l2 = peak.get("l2_bytes")
    if share >= 0.5:
        bound = "flops"
    elif l2 and code_bytes > l2:
        bound = "instruction fetch"
    else:
        bound = "latency"
    return {**ops, "gflops": gflops, "peak_share": share, "code_bytes": float(code_bytes),
            "code_gbs": code_bytes / seconds_per_call * 1e-9 if seconds_per_call > 0 else float("nan"),
            "work_bytes": 8.0 * work_doubles, "table_bytes": float(extra.get("table_bytes", 0)),
            "bound": bound}
