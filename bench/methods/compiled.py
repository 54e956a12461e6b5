"""The compiled backend: the step loops in C (``driver.c``, ``mujoco_loop.c``) over a form's
compiled kernels (:mod:`formulations.kernels.library`).

A run is prepared once (kernels generated and compiled or found in the cache, driver
library loaded, the method's tableau and the excitation schedule handed to C) and then
advanced in blocks of steps: :func:`run_blocks` returns to Python only between blocks
(about every 20 ms of CPU time), where it checks the time limit. Within a block no
Python runs. The linear algebra is LAPACK's dgetrf/dgetrs taken from
``scipy.linalg.cython_lapack`` (the routines scipy's ``lu_factor``/``lu_solve`` use).
"""

from __future__ import annotations

import ctypes
import functools
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mskbench.formulations.kernels import compiler
from mskbench.formulations.kernels.library import C_SOURCES as FORMULATION_SOURCES
from mskbench.formulations.kernels.library import MskKernel, form_kernels

from .base import DIVERGENCE_LIMIT, StepCounters
from .schur import form_schur_structure

HERE = Path(__file__).resolve().parent
#: Driver return codes (driver.c) -> step statuses (base.STEP_STATUSES).
STATUS_CODES = {0: "ok", 1: "unstable", 2: "newton_not_converged", 3: "singular",
                4: "inner_not_converged"}
#: The method families driver.c has a step loop for (a method of another family runs on
#: the VM, saying so: :func:`has_c_loop`).
FAMILY_CODES = {"erk": 1, "dirk": 2, "rosenbrock": 3}
KERNEL_SLOTS = ("rhs", "jacobians", "residual")
#: CPU time a block should take before control returns to Python (time limit checks).
BLOCK_CPU_S = 0.02
#: Rows of the block buffer when only every stride-th state is kept.
MAX_BUFFER_ROWS = 4096


class MskSparsity(ctypes.Structure):
    _fields_ = [("nrow", ctypes.c_int), ("ncol", ctypes.c_int), ("colind", ctypes.c_void_p),
                ("row", ctypes.c_void_p), ("dense", ctypes.c_void_p)]


class MskSchedule(ctypes.Structure):
    _fields_ = [("n_breaks", ctypes.c_int), ("m", ctypes.c_int), ("times", ctypes.c_void_p),
                ("values", ctypes.c_void_p)]


class MskSchur(ctypes.Structure):
    """``msk_schur`` of driver.c (block elimination, :mod:`bench.methods.schur`)."""

    _INTS = ("blk_start", "D_pos", "qv_row", "qv_col", "qv_pos", "h_row", "h_col", "h_pos",
             "ss_ptr", "ss_r", "ss_c", "ss_pos", "sx_ptr", "sx_r", "sx_ci", "sx_pos", "tc_ptr", "tc_col",
             "vs_ptr", "vs_r", "vs_c", "vs_pos", "bk_off", "t_off")
    _DOUBLES = ("H", "S", "Bk", "T", "vs_val", "qv_val", "D", "tmp")
    _fields_ = [(k, ctypes.c_int) for k in ("n_dof", "n_blocks", "n_qv", "n_h")] + [
        (k, ctypes.c_void_p) for k in _INTS + _DOUBLES + ("Bpiv", "Spiv")]


class MskLinsol(ctypes.Structure):
    _fields_ = [("kind", ctypes.c_int), ("lu", ctypes.c_void_p), ("qr", ctypes.c_void_p),
                ("qr_solve", ctypes.c_void_p), ("sp_G", ctypes.c_void_p), ("sp_v", ctypes.c_void_p),
                ("sp_r", ctypes.c_void_p), ("prinv", ctypes.c_void_p), ("pc", ctypes.c_void_p),
                ("v", ctypes.c_void_p), ("r", ctypes.c_void_p), ("beta", ctypes.c_void_p),
                ("w", ctypes.c_void_p), ("schur", ctypes.c_void_p)]


class MskProblem(ctypes.Structure):
    _fields_ = [("n", ctypes.c_int), ("m", ctypes.c_int), ("kernels", MskKernel * 3),
                ("G", MskSparsity), ("A", MskSparsity), ("B", MskSparsity), ("C", MskSparsity),
                ("A_to_G", ctypes.c_void_p), ("B_to_G", ctypes.c_void_p),
                ("schedule", MskSchedule), ("dgetrf", ctypes.c_void_p), ("dgetrs", ctypes.c_void_p),
                ("linsol", MskLinsol), ("divergence_limit", ctypes.c_double),
                ("work", ctypes.c_void_p), ("ipiv", ctypes.c_void_p)]


class MskMethod(ctypes.Structure):
    _fields_ = [("family", ctypes.c_int), ("stages", ctypes.c_int), ("a", ctypes.c_void_p),
                ("b", ctypes.c_void_p), ("c", ctypes.c_void_p), ("cr", ctypes.c_void_p),
                ("gamma_i", ctypes.c_void_p), ("gamma", ctypes.c_double),
                ("interpolate_controls", ctypes.c_int), ("max_newton", ctypes.c_int),
                ("newton_tol", ctypes.c_double), ("linearize_at", ctypes.c_double)]


class MskMjProblem(ctypes.Structure):
    _fields_ = [("n_states", ctypes.c_int), ("n_controls", ctypes.c_int), ("na", ctypes.c_int),
                ("n_q", ctypes.c_int), ("n_v", ctypes.c_int), ("qidx", ctypes.c_void_p),
                ("vidx", ctypes.c_void_p),
                ("act_slots", ctypes.c_void_p), ("excite", ctypes.c_void_p),
                ("schedule", MskSchedule), ("inner_failures", ctypes.c_void_p),
                ("divergence_limit", ctypes.c_double), ("u", ctypes.c_void_p)]


def _capsule_pointer(module, name: str) -> int:
    capsule = module.__pyx_capi__[name]
    get_name = ctypes.pythonapi.PyCapsule_GetName
    get_name.restype, get_name.argtypes = ctypes.c_char_p, [ctypes.py_object]
    get_ptr = ctypes.pythonapi.PyCapsule_GetPointer
    get_ptr.restype, get_ptr.argtypes = ctypes.c_void_p, [ctypes.py_object, ctypes.c_char_p]
    return get_ptr(capsule, get_name(capsule))


@functools.lru_cache(maxsize=None)
def lapack() -> tuple[int, int]:
    """Addresses of LAPACK's dgetrf and dgetrs as scipy provides them."""
    import scipy.linalg.cython_lapack as cl

    return _capsule_pointer(cl, "dgetrf"), _capsule_pointer(cl, "dgetrs")


def _sources(*names, base=HERE) -> dict:
    out = {n: (base / n).read_text() for n in names}
    out["msk_kernel.h"] = (FORMULATION_SOURCES / "msk_kernel.h").read_text()
    return out


_P, _I, _L, _D = ctypes.c_void_p, ctypes.c_int, ctypes.c_long, ctypes.c_double
_DONE = ctypes.POINTER(ctypes.c_long)
#: The C functions of driver.c and mujoco_loop.c: name -> (restype, argtypes).
DRIVER_SIGNATURES = {
    "msk_run": (_I, [_P, _P, _D, _L, _L, _P, _P, _P, _P, _DONE]),
    "msk_work_size": (_L, [_I, _I, _I, _L]),
    "msk_time_kernel": (_D, [_P, _I, _P, _P, _P, _D, _D, _L]),
    "msk_time_function": (_D, [_P, _P, _I, _P, _I, _L]),
}
MUJOCO_LOOP_SIGNATURES = {
    "msk_mj_run": (_I, [_P, _P, _P, _D, _L, _L, _P, _P, _P, _DONE]),
    "msk_mj_time_step": (_D, [_P, _P, _D, _L]),
    "msk_mj_time_split": (None, [_P, _P, _D, _L, _P]),
}


@functools.lru_cache(maxsize=None)
def driver_library():
    """(ctypes library, BuiltLibrary) of driver.c, compiled once per machine and cache."""
    built = compiler.build_library("msk-driver", _sources("driver.c"),
                                   include_dirs=[str(FORMULATION_SOURCES)])
    return compiler.load_library(built, DRIVER_SIGNATURES), built


@functools.lru_cache(maxsize=None)
def mujoco_loop_library():
    """(ctypes library, BuiltLibrary) of mujoco_loop.c (linked against MuJoCo)."""
    built = compiler.build_library("msk-mujoco-loop", _sources("mujoco_loop.c"),
                                   **compiler.mujoco_build_args(FORMULATION_SOURCES))
    return compiler.load_library(built, MUJOCO_LOOP_SIGNATURES), built


def schedule_struct(excitation, keep: list) -> MskSchedule:
    times = np.ascontiguousarray(excitation._t, dtype=float)
    values = np.ascontiguousarray(excitation._v, dtype=float)
    keep += [times, values]
    return MskSchedule(times.size, values.shape[1], times.ctypes.data, values.ctypes.data)


def _sparsity(kernel, output: int, keep: list) -> MskSparsity:
    nrow, ncol, colind, row = kernel.sparsity_out[output]
    return _ccs(nrow, ncol, colind, row, keep)


def _pattern(sp, keep: list) -> MskSparsity:
    colind, row = sp.get_ccs()
    return _ccs(sp.size1(), sp.size2(), colind, row, keep)


def _ccs(nrow, ncol, colind, row, keep: list) -> MskSparsity:
    colind = np.ascontiguousarray(colind, dtype=np.int64)
    row = np.ascontiguousarray(row, dtype=np.int64)
    cols = np.repeat(np.arange(ncol, dtype=np.int64), np.diff(colind))
    dense = np.ascontiguousarray(cols * nrow + row, dtype=np.int64)
    keep += [colind, row, dense]
    return MskSparsity(nrow, ncol, colind.ctypes.data, row.ctypes.data, dense.ctypes.data)


def has_c_loop(method) -> bool:
    """Whether the compiled backend has a step loop for ``method`` (an instance or class)."""
    return method.family == "mujoco" or method.family in FAMILY_CODES


def method_struct(method, keep: list) -> MskMethod:
    """The C descriptor of a method's class data (its tableau)."""
    fam = method.family
    s = method.n_stages
    A = np.zeros((s, s))
    CR = np.zeros((s, s))
    if fam == "rosenbrock":
        for i in range(s):
            for j, v in enumerate(method.a[i] if i < len(method.a) else ()):
                A[i, j] = v
            for j, v in enumerate(method.c[i] if i < len(method.c) else ()):
                CR[i, j] = v
        b, c, gi, gamma = method.m, method.alpha, method.gamma_t, method.gamma
    else:
        for i in range(s):
            for j, v in enumerate(method.A[i]):
                A[i, j] = v
        b, c, gi, gamma = method.B, method.C, (0.0,) * s, 0.0
    arrays = [np.ascontiguousarray(v, dtype=float) for v in (A.ravel(), b, c, CR.ravel(), gi)]
    keep += arrays
    settings = getattr(method, "newton_settings", None)
    return MskMethod(FAMILY_CODES[fam], s, *[a.ctypes.data for a in arrays], float(gamma),
                     int(getattr(method, "interpolate_controls", False)),
                     settings.max_iterations if settings else 0, settings.tol if settings else 0.0,
                     (-1.0 if getattr(method, "linearize_at", None) is None
                      else float(method.linearize_at)))


@dataclass(eq=False)
class CompiledProblem:
    """A form's kernels, a schedule and workspace, ready for ``msk_run``."""

    struct: MskProblem
    kernels: object
    linear_solver: str
    keep: list = field(default_factory=list)


def _array(values, keep, dtype=np.int64) -> int:
    a = np.ascontiguousarray(values, dtype=dtype)
    keep.append(a)
    return a.ctypes.data


def _positions(kernel, output, pattern, keep) -> int:
    """For each non-zero of ``kernel``'s output, its position among ``pattern``'s."""
    gc, gr = pattern.get_ccs()
    where = {(int(r), int(c)): k for c in range(len(gc) - 1) for k, r in
             zip(range(gc[c], gc[c + 1]), gr[gc[c]:gc[c + 1]])}
    _, _, ac, ar = kernel.sparsity_out[output]
    pos = [where[(int(r), c)] for c in range(len(ac) - 1) for r in ar[ac[c]:ac[c + 1]]]
    return _array(pos, keep)


def _schur(form, keep: list) -> MskSchur:
    """The C block-elimination structure of ``form`` (its storage kept alive in ``keep``)."""
    st = form_schur_structure(form)
    n, nb = st.n_dof, len(st.blocks)
    starts = [s for s, _ in st.blocks] + [st.blocks[-1][0] + st.blocks[-1][1] if nb else 2 * n]
    sizes = [b for _, b in st.blocks]

    def by_block(rows):
        order = np.argsort(rows[:, 0], kind="stable") if len(rows) else np.zeros(0, int)
        rows = rows[order]
        ptr = np.searchsorted(rows[:, 0], np.arange(nb + 1)) if len(rows) else np.zeros(nb + 1, int)
        return rows, ptr

    ss, ss_ptr = by_block(st.ss)
    sx, sx_ptr = by_block(st.sx)
    vs, vs_ptr = by_block(st.vs)
    tc_col, tc_ptr, sx_ci = [], [0], np.zeros(len(sx), int)
    for k in range(nb):
        cols = sorted(set(sx[sx_ptr[k]:sx_ptr[k + 1], 2].tolist()))
        where = {c: i for i, c in enumerate(cols)}
        sx_ci[sx_ptr[k]:sx_ptr[k + 1]] = [where[c] for c in sx[sx_ptr[k]:sx_ptr[k + 1], 2]]
        tc_col += cols
        tc_ptr.append(len(tc_col))
    bk_off = np.concatenate([[0], np.cumsum([b * b for b in sizes])]).astype(int)
    t_off = np.concatenate([[0], np.cumsum([b * (tc_ptr[k + 1] - tc_ptr[k]) for k, b in enumerate(sizes)])]).astype(int)
    Z = MskSchur()
    Z.n_dof, Z.n_blocks, Z.n_qv, Z.n_h = n, nb, len(st.qv), len(st.h)
    ints = {"blk_start": starts, "D_pos": st.D_pos, "qv_row": st.qv[:, 0], "qv_col": st.qv[:, 1],
            "qv_pos": st.qv[:, 2], "h_row": st.h[:, 0], "h_col": st.h[:, 1], "h_pos": st.h[:, 2],
            "ss_ptr": ss_ptr, "ss_r": ss[:, 1], "ss_c": ss[:, 2], "ss_pos": ss[:, 3],
            "sx_ptr": sx_ptr, "sx_r": sx[:, 1], "sx_ci": sx_ci, "sx_pos": sx[:, 3],
            "tc_ptr": tc_ptr, "tc_col": tc_col, "vs_ptr": vs_ptr, "vs_r": vs[:, 1], "vs_c": vs[:, 2],
            "vs_pos": vs[:, 3], "bk_off": bk_off, "t_off": t_off}
    for k in MskSchur._INTS:
        v = np.asarray(ints[k], dtype=np.intc)
        setattr(Z, k, _array(v if v.size else np.zeros(1, np.intc), keep, np.intc))
    sizes_d = {"H": 2 * n * n, "S": n * n, "Bk": bk_off[-1], "T": t_off[-1], "vs_val": len(vs),
               "qv_val": len(st.qv), "D": n, "tmp": n}
    for k in MskSchur._DOUBLES:
        setattr(Z, k, _array(np.zeros(max(int(sizes_d[k]), 1)), keep, float))
    Z.Bpiv = _array(np.zeros(max(sum(sizes), 1), np.intc), keep, np.intc)
    Z.Spiv = _array(np.zeros(max(n, 1), np.intc), keep, np.intc)
    keep.append(Z)
    return Z


def _linsol(kl, n: int, linear_solver: str, keep: list, form=None) -> MskLinsol:
    """Storage and entry points of the chosen linear solver (see driver.c's msk_linsol)."""
    L = MskLinsol()
    if linear_solver == "dense":
        L.kind, L.lu = 0, _array(np.zeros(max(n * n, 1)), keep, float)
        return L
    if linear_solver == "schur":
        L.kind, L.schur = 2, ctypes.addressof(_schur(form, keep))
        return L
    sp = kl.iteration_pattern
    sp_v, sp_r, prinv, pc = sp.qr_sparse()
    L.kind = 1
    L.qr, L.qr_solve = kl.qr_entry_points()
    L.sp_G, L.sp_v, L.sp_r = (_array(p.compress(), keep) for p in (sp, sp_v, sp_r))
    L.prinv, L.pc = _array(prinv, keep), _array(pc, keep)
    L.v = _array(np.zeros(max(sp_v.nnz(), 1)), keep, float)
    L.r = _array(np.zeros(max(sp_r.nnz(), 1)), keep, float)
    L.beta = _array(np.zeros(max(sp.size2(), 1)), keep, float)
    L.w = _array(np.zeros(max(sp_v.size1(), 1)), keep, float)
    return L


def problem_struct(form, excitation, stages: int, linear_solver: str = "dense") -> CompiledProblem:
    """Build the C problem of ``form`` (compiling its kernels if needed) with the linear
    solver ``dense`` (LAPACK LU) or ``sparse`` (CasADi's sparse QR)."""
    lib, _ = driver_library()
    kl = form_kernels(form)
    keep: list = []
    st = MskProblem()
    st.n, st.m = form.n_states, form.n_controls
    for slot, kind in enumerate(KERNEL_SLOTS):
        if kind in kl.kernels:
            st.kernels[slot] = kl[kind].struct
    nnz = 0
    if form.kind == "implicit":
        G = kl.iteration_pattern
        st.G = _pattern(G, keep)
        st.A, st.B, st.C = (_sparsity(kl["jacobians"], i, keep) for i in (1, 2, 3))
        st.A_to_G = _positions(kl["jacobians"], 1, G, keep)
        st.B_to_G = _positions(kl["jacobians"], 2, G, keep)
        nnz = G.nnz() + sum(kl["jacobians"].nnz_out(i) for i in (1, 2, 3))
        st.linsol = _linsol(kl, st.n, linear_solver, keep, form)
    st.schedule = schedule_struct(excitation, keep)
    st.dgetrf, st.dgetrs = lapack()
    st.divergence_limit = DIVERGENCE_LIMIT
    work = np.zeros(lib.msk_work_size(st.n, st.m, max(stages, 1), nnz))
    ipiv = np.zeros(max(st.n, 1), dtype=np.intc)
    keep += [work, ipiv]
    st.work, st.ipiv = work.ctypes.data, ipiv.ctypes.data
    return CompiledProblem(st, kl, linear_solver, keep)


def run_blocks(advance, n: int, xs: np.ndarray, start: float, time_limit: float | None,
               stride: int = 1):
    """Call ``advance(k0, n_block, out)`` (-> (code, done)) until n steps, a failure or the
    time limit. ``xs`` receives the states after steps stride, 2 stride, ... (row j is
    after step j stride). Returns (code, steps done, timed_out)."""
    k, block = 0, 64
    buf = None if stride == 1 else np.empty((min(n, MAX_BUFFER_ROWS), xs.shape[1]))
    while k < n:
        nb = min(block, n - k)
        t0 = time.process_time()
        if buf is None:
            code, done = advance(k, nb, xs[k + 1:k + 1 + nb])
        else:
            nb = min(nb, buf.shape[0])
            code, done = advance(k, nb, buf[:nb])
            first = -(-(k + 1) // stride) * stride  # first multiple of stride after step k
            if first <= k + done:
                idx = np.arange(first, k + done + 1, stride)
                xs[idx // stride] = buf[idx - k - 1]
        spent = time.process_time() - t0
        k += done
        if code != 0:
            return code, k, False
        if time_limit is not None and time.process_time() - start > time_limit:
            return 0, k, k < n
        per = spent / max(done, 1)
        block = int(min(max(BLOCK_CPU_S / max(per, 1e-9), 64), 1 << 20))
    return 0, k, False


class CompiledRun:
    """A method on a form, prepared for the C step loop (everything allocated up front, so
    the timed loop is only C calls): :meth:`run` advances n steps from x0."""

    def __init__(self, form, method, scenario, state, linear_solver: str = "dense"):
        self.form, self.n_states = form, form.n_states
        self.keep: list = []
        self.counters = np.zeros(6, dtype=np.int64)
        self.done = ctypes.c_long()
        if form.kind == "mujoco":
            self.lib, _ = mujoco_loop_library()
            P = MskMjProblem()
            P.n_states, P.n_controls = form.n_states, form.n_controls
            slots = np.ascontiguousarray(form.act_slots, dtype=np.intc)
            excite = np.ascontiguousarray(form.excitation_actuators, dtype=np.intc)
            u = np.zeros(max(form.n_controls, 1))
            self.keep += [slots, excite, u]
            P.na, P.act_slots, P.excite, P.u = slots.size, slots.ctypes.data, excite.ctypes.data, u.ctypes.data
            qidx = np.ascontiguousarray(getattr(form, "qpos_index", range(form.model.nq)), dtype=np.intc)
            vidx = np.ascontiguousarray(getattr(form, "qvel_index", range(form.model.nv)), dtype=np.intc)
            self.keep += [qidx, vidx]
            P.n_q, P.n_v, P.qidx, P.vidx = qidx.size, vidx.size, qidx.ctypes.data, vidx.ctypes.data
            P.schedule = schedule_struct(scenario.excitation, self.keep)
            P.inner_failures = form.inner_failures_address() or None
            P.divergence_limit = DIVERGENCE_LIMIT
            self.problem = P
        else:
            self.lib, _ = driver_library()
            self.cp = problem_struct(form, scenario.excitation, method.n_stages, linear_solver)
            self.method = method_struct(method, self.cp.keep)
            self.carry = np.array(state if state is not None else np.zeros(form.n_states), float)

    def run(self, h, n, x0, time_limit, start, stride: int = 1):
        """(xs with rows 1..done // stride filled (row j: after step j stride), code, done,
        timed_out, StepCounters)."""
        xs = np.empty((n // stride + 1, self.n_states))
        xs[0] = x0
        xcur = np.array(x0, float)
        lib, counters, done = self.lib, self.counters, self.done
        if self.form.kind == "mujoco":
            m, d, P = self.form.model._address, self.form.data._address, ctypes.byref(self.problem)

            def advance(k0, nb, out):
                code = lib.msk_mj_run(m, d, P, h, k0, nb, xcur.ctypes.data, out.ctypes.data,
                                      counters.ctypes.data, ctypes.byref(done))
                return code, done.value
        else:
            P, M, carry = ctypes.byref(self.cp.struct), ctypes.byref(self.method), self.carry

            def advance(k0, nb, out):
                code = lib.msk_run(P, M, h, k0, nb, xcur.ctypes.data, carry.ctypes.data,
                                   out.ctypes.data, counters.ctypes.data, ctypes.byref(done))
                return code, done.value
        code, k, timed_out = run_blocks(advance, n, xs, start, time_limit, stride)
        if self.form.kind == "mujoco":
            result = StepCounters(mj_steps=int(counters[0]))
        else:
            result = StepCounters.from_array(counters)
        return xs, code, k, timed_out, result

