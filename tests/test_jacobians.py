"""The structured Jacobians (formulations.forms.jacobians) against CasADi's AD of the whole
residual, and polynomial paths' derivatives against AD of their length.

Agreement is norm-wise per output: max |structured - AD| <= 1e-12 max |AD|, with the same
sparsity pattern (the compiled step loops and the block elimination depend on it).
"""

from __future__ import annotations

import itertools

import casadi as ca
import numpy as np
import pytest

from conftest import DATA, data_marks
from test_skeleton3d import SYNTHETIC
from mskbench.formulations.catalog import get_problem
from mskbench.formulations.forms.builders import build_implicit
from mskbench.formulations.model.paths import PolynomialPath, pairwise_sum
from mskbench.formulations.model.problem import MusclePath

RTOL = 1e-12


def _agree(problem, points: int = 4, seed: int = 0) -> float:
    """Worst norm-wise relative difference between the structured and AD forms' (f, df/dx,
    df/dxdot, df/du) at random points near the default scenario's start."""
    ad, st = build_implicit(problem, "ad"), build_implicit(problem, "structured")
    for k in ("df_dx", "df_dxdot", "df_du"):
        assert ad.sparsity[k] == st.sparsity[k], f"{problem.name}: {k} pattern differs"
    rng = np.random.default_rng(seed)
    x0 = np.asarray(problem.scenario().initial_state, float)
    worst = 0.0
    for _ in range(points):
        x = x0 + 0.05 * rng.standard_normal(x0.size)
        xdot = rng.standard_normal(x0.size)
        u = rng.uniform(0, 1, problem.n_muscles)
        for a, s in zip(ad.jacobians(x, xdot, u), st.jacobians(x, xdot, u)):
            a, s = np.asarray(a.nonzeros()), np.asarray(s.nonzeros())
            assert np.all(np.isfinite(s))
            if a.size:
                worst = max(worst, float(np.max(np.abs(s - a)) / max(np.max(np.abs(a)), 1e-300)))
        assert np.allclose(np.asarray(st.residual(x, xdot, u)).ravel(),
                           np.asarray(ad.residual(x, xdot, u)).ravel(), rtol=RTOL, atol=0)
    return worst


@pytest.mark.parametrize("name", ["kick", "kick_compliant", "single_mtu", "stiff_arm", "chain_n4_m2"])
def test_structured_jacobians_equal_ad_on_builtin_problems(name):
    worst = _agree(get_problem(name))
    print(f"{name}: worst relative difference {worst:.2e}")
    assert worst <= RTOL


def _myoelbow():
    from mskbench.formulations.mjcf_import.importer import import_mjcf
    from mskbench.formulations.forms.default_scenarios import with_default_scenarios

    return with_default_scenarios(import_mjcf(str(DATA / "myo_sim" / "elbow" / "myoelbow_2dof6muscles.xml"),
                                              name="myoelbow"))


def _arm26(muscle):
    from mskbench.formulations.mjcf_import.options import ImportOptions
    from mskbench.formulations.mjcf_import.importer import import_mjcf
    from mskbench.formulations.forms.default_scenarios import with_default_scenarios

    path = DATA / "myoconverter" / "Arm26" / "arm26_cvt3_mj4.xml"
    return with_default_scenarios(import_mjcf(str(path), ImportOptions(muscle=muscle), name=f"arm26_{muscle}"))


@pytest.mark.parametrize("build", [
    pytest.param(_myoelbow, id="myoelbow", marks=data_marks("myo_sim", "elbow")),
    pytest.param(lambda: _arm26("mujoco"), id="arm26-mujoco-muscles", marks=data_marks("myoconverter", "Arm26")),
    pytest.param(lambda: _arm26("degroote2016"), id="arm26-compliant", marks=data_marks("myoconverter", "Arm26")),
])
def test_structured_jacobians_equal_ad_on_imported_models(build):
    """Models nobody here wrote: MyoSuite's elbow (wrapping tendons, MuJoCo's muscles) and
    MyoConverter's Arm26 on MuJoCo's muscles and on the compliant-tendon reformulation."""
    problem = build()
    worst = _agree(problem, points=3)
    print(f"{problem.name}: worst relative difference {worst:.2e}")
    assert worst <= RTOL


def test_polynomial_path_derivatives_equal_ad_of_its_length():
    rng = np.random.default_rng(3)
    exps = [e for e in itertools.product(range(5), repeat=3) if sum(e) <= 4]
    poly = PolynomialPath((4, 1, 2), tuple(exps), tuple(rng.standard_normal(len(exps)) * 0.01),
                          centre=(0.2, -0.1, 0.5), half_width=(0.7, 1.3, 0.4))
    q = ca.SX.sym("q", 6)
    L, g, H = poly.derivatives(q)
    qc = ca.vertcat(*[q[c] for c in poly.coordinates])
    L_ad = poly.length(q)
    ref = ca.Function("ref", [q], [L_ad, ca.jacobian(L_ad, qc), ca.hessian(L_ad, qc)[0]])
    got = ca.Function("got", [q], [L, ca.horzcat(*g), ca.vertcat(*[ca.horzcat(*r) for r in H])])
    # the same polynomial written as a plain sum of scaled powers (an independent evaluation)
    for _ in range(5):
        x = rng.uniform(-1, 1, 6)
        z = [(x[c] - m) / w for c, m, w in zip(poly.coordinates, poly.centre, poly.half_width)]
        plain = sum(c * np.prod([zi ** p for zi, p in zip(z, e)]) for e, c in zip(exps, poly.coefficients))
        for r, s in zip(ref(x), got(x)):
            np.testing.assert_allclose(np.asarray(s), np.asarray(r), rtol=1e-12, atol=1e-15)
        assert float(got(x)[0]) == pytest.approx(plain, rel=1e-13)
    path = MusclePath.from_polynomial(poly)
    assert path.polynomial is poly and float(path.length(np.zeros(6))) == pytest.approx(float(ref(np.zeros(6))[0]))


def test_polynomial_path_refuses_malformed_terms():
    with pytest.raises(ValueError, match="exponents must be 2 non-negative integers"):
        PolynomialPath((0, 1), ((1, 0), (2,)), (1.0, 2.0))
    with pytest.raises(ValueError, match="2 exponent rows for 1 coefficients"):
        PolynomialPath((0, 1), ((1, 0), (0, 1)), (1.0,))
    with pytest.raises(ValueError, match="half widths non-zero"):
        PolynomialPath((0,), ((1,),), (1.0,), half_width=(0.0,))


def test_pairwise_sum_is_the_sum():
    assert pairwise_sum([]) == 0
    assert pairwise_sum([1.0, 2.0, 3.0, 4.0, 5.0]) == 15.0
    with pytest.raises(ValueError, match="jacobians must be one of"):
        build_implicit(get_problem("kick"), "finite_differences")


#: test_skeleton3d's synthetic tree with its free and ball joints made hinges and a slide
#: added: hinges and slides off the axes, several joints on one body (with a ref and
#: armature), branches, offsets and rotated inertias everywhere, tilted gravity.
BRANCHED = (SYNTHETIC.replace('<freejoint name="root"/>', '<joint name="h0" type="hinge" axis="0 1 0"/>')
            .replace('type="ball"', 'type="hinge" axis="0.3 0.1 1"')
            .replace('<body name="b4" pos="0 0 -0.2">',
                     '<body name="b4" pos="0 0 -0.2"><joint name="s4" type="slide" axis="0 0 1"/>'))
assert BRANCHED.count("<joint") == 7


def test_analytic_rnea_derivatives_equal_ad_of_the_recursion():
    import mujoco

    from mskbench.formulations.skeletons.tree import tree_from_mujoco

    tree = tree_from_mujoco(mujoco.MjModel.from_xml_string(BRANCHED))
    assert tree.has_analytic_derivatives and tree.nv == 7
    q, qd, qdd = (ca.SX.sym(n, tree.nv) for n in ("q", "qd", "qdd"))
    ID = tree.inverse_dynamics(q, qd, qdd)
    ad = ca.Function("ad", [q, qd, qdd], [ID, ca.jacobian(ID, q), ca.jacobian(ID, qd), ca.jacobian(ID, qdd)])
    an = ca.Function("an", [q, qd, qdd], list(tree.inverse_dynamics_derivatives(q, qd, qdd)))
    rng = np.random.default_rng(5)
    for _ in range(4):
        args = [rng.uniform(-1.5, 1.5, tree.nv) for _ in range(3)]
        for name, a, b in zip(("ID", "dq", "dqd", "M"), ad(*args), an(*args)):
            a, b = np.asarray(a), np.asarray(b)
            assert np.max(np.abs(b - a)) <= RTOL * np.max(np.abs(a)), name
    ball = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><body><joint type='ball'/><geom size='0.1'/></body></worldbody></mujoco>")
    tree = tree_from_mujoco(ball)
    assert not tree.has_analytic_derivatives
    with pytest.raises(ValueError, match="hinge and slide joints"):
        tree.inverse_dynamics_derivatives(ca.SX.sym("q", 4), ca.SX.sym("v", 3), ca.SX.sym("a", 3))
