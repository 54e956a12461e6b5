"""Operation counts and the machine's peaks (bench.methods.roofline); the cache key of code
built for this CPU (formulations.kernels.compiler)."""

from __future__ import annotations

import casadi as ca
import pytest

from mskbench.bench.methods import roofline
from mskbench.formulations.kernels import compiler
from mskbench.formulations.kernels.library import compile_functions


def test_operations_are_counted_from_the_function_by_class():
    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    f = ca.Function("f", [x, y], [x * y + ca.sin(x) - y / x, ca.fmax(x, y)])
    ops = roofline.count_operations(f)
    assert (ops["flops"], ops["transcendental"], ops["other"]) == (4, 1, 1)
    with pytest.raises(ValueError, match="needs an SX Function"):
        z = ca.MX.sym("z")
        roofline.count_operations(ca.Function("g", [z], [z * 2]))


def test_machine_code_size_is_read_from_the_library(tmp_path):
    x = ca.SX.sym("x", 30)
    small = compile_functions("roof_small", {"k": ca.Function("k", [x], [ca.sumsqr(x)])}, directory=tmp_path)
    big = compile_functions("roof_big", {"k": ca.Function("k", [x], [ca.vertcat(*[ca.sin(x[i]) * x[(i * 7) % 30]
                                                                                for i in range(30)] * 20)])},
                            directory=tmp_path)
    a, b = roofline.text_bytes(small.library.path), roofline.text_bytes(big.library.path)
    assert 0 < a < b < big.library.path.stat().st_size
    with pytest.raises(ValueError, match="not an ELF-64 file"):
        (tmp_path / "x.so").write_bytes(b"not elf")
        roofline.text_bytes(tmp_path / "x.so")


def test_bound_follows_rate_and_code_size():
    x = ca.SX.sym("x")
    fn = ca.Function("f", [x], [x * x + x])  # 2 flops
    peak = {"scalar_gflops": 4.0, "l2_bytes": 1 << 20}
    assert roofline.roofline(fn, 0.5e-9, 100, 10, peak)["bound"] == "flops"  # 4 GFLOP/s: the peak
    assert roofline.roofline(fn, 1e-6, 2 << 20, 10, peak)["bound"] == "instruction fetch"
    r = roofline.roofline(fn, 1e-6, 1000, 10, peak)
    assert r["bound"] == "latency" and r["gflops"] == pytest.approx(2e-3) and r["work_bytes"] == 80


def test_native_code_is_keyed_by_the_cpu(tmp_path, monkeypatch):
    src = {"k.c": "double k(double x) { return 2 * x; }\n"}
    native = ("-O2", "-march=native", "-fPIC", "-shared")
    a = compiler.build_library("k", src, flags=native, directory=tmp_path)
    assert compiler.build_library("k", src, flags=native, directory=tmp_path).key == a.key
    monkeypatch.setattr(compiler, "cpu_identity", lambda: "cpu another one flags 0")
    assert compiler.build_library("k", src, flags=native, directory=tmp_path).key != a.key
    plain = ("-O2", "-fPIC", "-shared")  # portable code does not depend on the CPU
    b = compiler.build_library("k", src, flags=plain, directory=tmp_path)
    monkeypatch.undo()
    assert compiler.build_library("k", src, flags=plain, directory=tmp_path).key == b.key
    assert compiler.cpu_identity().startswith("cpu ")
