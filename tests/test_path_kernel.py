"""The compiled kernels' tables against the symbolic code they stand in for: the
polynomial paths' C tables (formulations.kernels.path_tables) and the RNEA derivatives' pair
loop (formulations.kernels.rnea_pairs).

The path table's output is checked against PolynomialPath.derivatives evaluated in plain
floating point (an evaluation that shares only the coefficient tables with it), and the
compiled kernels built on both against the form's own CasADi Functions: norm-wise
max |compiled - form| <= 1e-12 max |form| per output.
"""

from __future__ import annotations

import dataclasses
import itertools

import casadi as ca
import numpy as np
import pytest

from conftest import data_marks
from test_jacobians import _arm26, _myoelbow
from mskbench.formulations.catalog import get_problem
from mskbench.formulations.forms.builders import build_implicit
from mskbench.formulations.kernels.library import CKernel, compile_functions, form_kernels
from mskbench.formulations.kernels.path_tables import PathTable
from mskbench.formulations.model.paths import PolynomialPath
from mskbench.formulations.model.problem import MusclePath

RTOL = 1e-12


def _paths(rng):
    """Paths of several shapes: five complete cubics in three coordinates (two batches, one
    with lanes to spare), a sparse one with terms absent, one linear in a coordinate (its
    Hessian rows structurally zero), a single-coordinate one and one with moment arms of
    its own (left to the symbolic code)."""
    full = [e for e in itertools.product(range(4), repeat=3) if sum(e) <= 3]
    polys = [PolynomialPath(tuple(rng.choice(7, 3, replace=False)), tuple(full),
                            tuple(rng.standard_normal(len(full)) * 0.02),
                            centre=tuple(rng.uniform(-0.5, 0.5, 3)), half_width=tuple(rng.uniform(0.3, 1.5, 3)))
             for _ in range(5)]
    polys.append(PolynomialPath((0, 3, 6, 2), ((0, 0, 0, 0), (2, 0, 1, 0), (0, 3, 0, 1), (1, 1, 1, 1), (0, 0, 0, 4)),
                                (0.1, -0.03, 0.02, 0.05, -0.01), centre=(0.1, 0.2, -0.3, 0.0)))
    polys.append(PolynomialPath((5, 1), ((0, 0), (1, 0), (0, 1), (0, 2)), (0.2, 0.04, -0.01, 0.03)))
    polys.append(PolynomialPath((4,), ((0,), (1,), (2,), (5,)), (0.3, 0.01, -0.02, 0.004), half_width=(0.8,)))
    paths = [MusclePath.from_polynomial(p) for p in polys]
    paths.insert(2, MusclePath.from_polynomial(polys[0], moment_arms=lambda q: [0.01] * 7))
    return paths


def _table_kernel(table, n_dof, label):
    """The table's C alone: q -> P, through the wrapper around an identity core."""
    q, P = ca.SX.sym("q", n_dof), ca.SX.sym("P", table.size)
    core = ca.Function(f"{label}_core", [q, P], [P])
    signature = ca.Function(label, [q], [ca.SX.zeros(table.size)])
    lib = compile_functions(label, {"paths": CKernel(signature, (core,), table.wrapper_source(label, core.name(), 1))})
    return lib["paths"].function


def test_table_equals_the_polynomials_evaluated_in_floating_point():
    rng = np.random.default_rng(7)
    paths = _paths(rng)
    # by default only shapes two paths share: the five cubics
    assert PathTable(paths).tabled == (0, 1, 3, 4, 5)
    for hessian in (True, False):
        table = PathTable(paths, hessian=hessian, min_shared=1)
        assert table.tabled == (0, 1, 3, 4, 5, 6, 7, 8)  # the one with its own arms left out
        fn = _table_kernel(table, 7, f"pathtable_test_{int(hessian)}")
        for _ in range(3):
            q = rng.uniform(-1, 1, 7)
            got = np.asarray(fn(q)).ravel()
            for m in table.muscles:
                L, g, H = paths[m.index].polynomial.derivatives(list(q), hessian)
                k = len(g)
                want = {"L": L, **{("g", i): g[i] for i in range(k)}}
                if hessian:
                    want.update({("H", i, j): H[i][j] for i in range(k) for j in range(i, k)})
                for name, value in want.items():
                    if name not in m.slots:  # left out: structurally zero
                        assert value == 0, (m.index, name)
                        continue
                    assert got[m.slots[name]] == pytest.approx(float(value), rel=1e-13, abs=1e-16), (m.index, name)
        # the linear coordinate's Hessian rows are left out of P
        assert ("H", 0, 0) not in table.muscles[-2].slots and ("H", 0, 1) not in table.muscles[-2].slots


def _compiled_agree(problem, pair_loop: bool = True) -> float:
    """Worst norm-wise relative difference between the tabled compiled kernels and the
    form's Functions (f, df/dx, df/dxdot, df/du; the residual) at random points; with
    ``pair_loop`` the RNEA pair products in their loop however few they are."""
    form = build_implicit(problem)
    if pair_loop:
        form = dataclasses.replace(form, min_pairs=0)
    tabled = form.tabled_kernels()
    assert set(tabled) == {"jacobians", "residual"}
    # with the loop, the Jacobians in two generated stages around it
    stages = ["stage1", "core"] if pair_loop else ["core"]
    assert [g.name() for g in tabled["jacobians"].generated] == [
        f"{problem.name}_implicit_jac_{s}" for s in stages]
    assert build_implicit(problem, tables=False).tabled_kernels() == {}
    lib = form_kernels(form)
    assert "-march=native" in lib.flags
    rng = np.random.default_rng(1)
    x0 = np.asarray(problem.scenario().initial_state, float)
    worst = 0.0
    for _ in range(3):
        x, xdot = x0 + 0.05 * rng.standard_normal(x0.size), rng.standard_normal(x0.size)
        u = rng.uniform(0, 1, problem.n_muscles)
        pairs = list(zip(form.jacobians(x, xdot, u), lib["jacobians"].function(x, xdot, u)))
        pairs.append((form.residual(x, xdot, u), lib["residual"].function(x, xdot, u)))
        for a, c in pairs:
            assert a.sparsity() == c.sparsity()
            a, c = np.asarray(a.nonzeros()), np.asarray(c.nonzeros())
            assert np.all(np.isfinite(c))
            if a.size:
                worst = max(worst, float(np.max(np.abs(c - a)) / max(np.max(np.abs(a)), 1e-300)))
    return worst


@pytest.mark.parametrize("pair_loop", [True, False], ids=["pair-loop", "paths-only"])
def test_tabled_kernels_equal_the_form_on_a_chain(pair_loop):
    worst = _compiled_agree(get_problem("chain_n4_m2"), pair_loop)
    print(f"chain_n4_m2: worst relative difference {worst:.2e}")
    assert worst <= RTOL


def test_tabled_kernels_equal_the_form_on_a_plain_tree():
    """The same chain on its rigid-body tree itself (no coupling layer between the pair
    loop and the Jacobians)."""
    chain = get_problem("chain_n4_m2")
    assert chain.skeleton.couplings == ()
    problem = dataclasses.replace(chain, name="chain_tree", skeleton=chain.skeleton.tree)
    worst = _compiled_agree(problem)
    print(f"chain as a plain tree: worst relative difference {worst:.2e}")
    assert worst <= RTOL


@pytest.mark.parametrize("build", [
    pytest.param(_myoelbow, id="myoelbow", marks=data_marks("myo_sim", "elbow")),
    pytest.param(lambda: _arm26("degroote2016"), id="arm26-compliant", marks=data_marks("myoconverter", "Arm26")),
])
def test_tabled_kernels_equal_the_form_on_imported_models(build):
    problem = build()
    worst = _compiled_agree(problem)
    print(f"{problem.name}: worst relative difference {worst:.2e}")
    assert worst <= RTOL
