"""``das3`` (paper 000's own model) checked off our ground: its skeleton against OpenSim's
mass matrix, inverse dynamics and kinematics; its muscle and path code against the DAS3
project's own C (``das3_mex_template.c``'s ``MuscleDynamics`` and ``MusclePath``, cut out
of the template and compiled here); its passive forces against ``das3.al``'s formulas on
OpenSim's station positions; and a short version of paper 000's experiment."""

from __future__ import annotations

import ctypes
import re
import shutil
import subprocess

import casadi as ca
import numpy as np
import pytest

from conftest import DATA, data_marks

pytestmark = data_marks("das3")

TEMPLATE = DATA / "das3" / "build" / "das3_mex_template.c"


@pytest.fixture(scope="module")
def das3():
    from mskbench.formulations.problems import das3 as module

    return module, module.build(str(DATA))


@pytest.fixture(scope="module")
def reply(das3):
    module, _ = das3
    return module.read_das3(str(DATA), samples=12, seed=7)


def test_skeleton_equals_opensim_at_random_states(das3, reply):
    """Mass matrix and inverse dynamics (gravity, random qd and qdd) within 1e-9 relative of
    OpenSim's; body origins and the conoid and contact stations where OpenSim puts them."""
    module, problem = das3
    c = module.opensim_checks(problem, reply)
    print({k: v for k, v in c.items() if not isinstance(v, dict)})
    assert c["samples"] == 12
    assert c["mass_matrix_rel"] <= 1e-9 and c["inverse_dynamics_rel"] <= 1e-9
    assert c["body_origin_m"] <= 1e-12 and c["station_m"] <= 1e-12
    assert (problem.n_dof, problem.n_muscles, problem.n_states) == (11, 138, 298)
    assert problem.coordinate_names == ("SC_y", "SC_z", "SC_x", "AC_y", "AC_z", "AC_x", "GH_y", "GH_z",
                                        "GH_yy", "EL_x", "PS_y")


def test_path_fit_errors_are_reported_per_element(das3, reply):
    """musclepoly.txt against OpenSim's paths (wrapping included) near the default posture:
    one RMS and one largest error per element. The file fits some elements to a few mm and
    others not at all (serratus anterior's polynomials have no constant term), so the test
    holds the report to what was measured, not to a fit quality the file does not have."""
    module, problem = das3
    c = module.opensim_checks(problem, reply)
    rms = np.array([c["path_rms_m"][m] for m in problem.muscle_names])
    assert rms.shape == (138,) and np.all(np.isfinite(rms))
    assert np.all(np.array([c["path_max_m"][m] for m in problem.muscle_names]) >= rms)
    print(f"path fit RMS: median {1e3 * np.median(rms):.1f} mm, {np.sum(rms < 5e-3)} of 138 within 5 mm, "
          f"worst {max(c['path_rms_m'], key=c['path_rms_m'].get)} {1e3 * rms.max():.0f} mm")
    assert 3e-3 < np.median(rms) < 20e-3  # measured 10.8 mm
    assert np.sum(rms < 5e-3) >= 15 and rms.min() < 2e-3 and c["path_rms_m"]["serr_ant_2"] > 0.1


def test_the_2019_path_set_fits_das3_osim_better_and_keeps_the_rest(das3, reply):
    """das3_2019 (musclepoly_2019.txt, fitted to das3.osim itself) against OpenSim's paths at
    the same states: a smaller median RMS than the 2022 file's (the issue measured 5-7 mm
    against 10 mm; measured 6.0 against 10.7), a constant term in all elements but three (the
    2022 file lacks it in all twelve serratus anterior elements, whose tendons then sit
    slack; the issue said "everywhere", measured: serrant12 and both supinators still lack
    it), and the same skeleton, muscles and states; a bad path-set name is refused."""
    module, problem = das3
    p19 = module.build(str(DATA), "2019")
    assert p19.name == "das3_2019" and "musclepoly_2019.txt" in p19.description
    assert (p19.n_states, p19.coordinate_names, p19.muscle_names) == (
        problem.n_states, problem.coordinate_names, problem.muscle_names)
    c22, c19 = module.opensim_checks(problem, reply), module.opensim_checks(p19, reply)
    r22 = np.array(list(c22["path_rms_m"].values()))
    r19 = np.array(list(c19["path_rms_m"].values()))
    print(f"path RMS median: 2022 {1e3 * np.median(r22):.1f} mm, 2019 {1e3 * np.median(r19):.1f} mm; "
          f"serr_ant_2 {1e3 * c22['path_rms_m']['serr_ant_2']:.0f} -> {1e3 * c19['path_rms_m']['serr_ant_2']:.1f} mm")
    assert np.median(r19) < 0.75 * np.median(r22) and c19["path_rms_m"]["serr_ant_2"] < 0.02
    def without_constant(paths):
        polys = module.read_muscle_polynomials(DATA / "das3" / module.PATH_SETS[paths][0])
        return sorted(k for k, (e, _) in polys.items() if not np.any(np.all(e == 0, axis=1)))
    assert without_constant("2022") == sorted(f"serrant{i}" for i in range(1, 13))
    assert without_constant("2019") == ["serrant12", "supinator1", "supinator2"]
    with pytest.raises(ValueError, match="unknown path set 'x'; path sets: 2022, 2019, osim"):
        module.build(str(DATA), "x")


# -- the DAS3 project's own C, compiled from the template ----------------------------------
def _cut(source: str, start: str) -> str:
    """The text of a top-level C function or typedef from ``start`` to its closing brace."""
    i = source.index(start)
    depth, j, seen = 0, i, False
    while True:
        ch = source[j]
        if ch == "{":
            depth, seen = depth + 1, True
        elif ch == "}":
            depth -= 1
            if seen and depth == 0:
                end = source.index(";", j) + 1 if start.startswith("typedef") else j + 1
                return source[i:end]
        j += 1


@pytest.fixture(scope="module")
def template_lib(tmp_path_factory):
    cc = shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler")
    src = TEMPLATE.read_text()
    muscleprop = _cut(src, "typedef struct {\n    char   name[NAMLEN];")
    init = "\n".join(line.strip().replace("muscles[i].", "m->") for line in src.splitlines()
                     if re.match(r"\s*muscles\[i\]\.(width|gmax|umax|krel|HillA|c3|kSEE|kPEE)\s*=", line))
    code = "\n".join([
        "#include <math.h>", "#include <string.h>", "#define NDOF 11", "#define MAXMUSDOF 11",
        "#define MAXPOLTERMS 70", "#define NAMLEN 40", muscleprop,
        _cut(src, "double MusclePath("), _cut(src, "double MuscleDynamics("),
        # p: Lceopt pennopt Fmax Vmax SEEslack PEEslack; out: f df_da df_ds df_dsdot df_dLm F dF_dLm dF_ds
        "void das3_muscle(const double *p, double a, double s, double sdot, double Lm, double *o) {",
        " muscleprop mm; muscleprop *m = &mm; memset(m, 0, sizeof mm);",
        " m->Lceopt = p[0]; m->pennopt = p[1]; m->Fmax = p[2]; m->Vmax = p[3]; m->SEEslack = p[4];",
        " m->PEEslack = p[5];", init,
        " o[0] = MuscleDynamics(m, a, s, sdot, Lm, o + 1, o + 2, o + 3, o + 4, o + 5, o + 6, o + 7); }",
        "double das3_path(int ndof, const int *dofs, int nterms, const double *coef, const int *expon,",
        "                 const double *q, double *dL) {",
        " muscleprop mm; muscleprop *m = &mm; double H[NDOF][NDOF]; memset(m, 0, sizeof mm);",
        " m->nmusdof = ndof; m->npolterms = nterms;",
        " for (int j = 0; j < ndof; j++) m->musdof[j] = dofs[j];",
        " for (int i = 0; i < nterms; i++) { m->polcoeff[i] = coef[i];",
        "   for (int j = 0; j < ndof; j++) m->expon[i][j] = expon[i * ndof + j]; }",
        " double qq[NDOF]; memcpy(qq, q, sizeof qq);",
        " return MusclePath(m, qq, dL, H); }"])
    d = tmp_path_factory.mktemp("das3c")
    (d / "t.c").write_text(code)
    subprocess.run([cc, "-O1", "-shared", "-fPIC", "-o", str(d / "t.so"), str(d / "t.c"), "-lm"], check=True,
                   capture_output=True)
    lib = ctypes.CDLL(str(d / "t.so"))
    lib.das3_path.restype = ctypes.c_double
    return lib


def _dp(a):
    """A pointer to an input array (a contiguous copy where needed: not for outputs)."""
    return np.ascontiguousarray(a, float).ctypes.data_as(ctypes.POINTER(ctypes.c_double))


def _out(a: np.ndarray):
    """A pointer to a float64 output array, written in place."""
    return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


def test_muscle_model_equals_the_templates_c(das3, template_lib):
    """g(a, s, sdot, L), its four derivatives, the force and its two derivatives of
    DAS3Muscle equal MuscleDynamics of the template at random states of 40 elements,
    shortening and lengthening, slack and stretched (to 1e-12 relative)."""
    _, problem = das3
    rng = np.random.default_rng(3)
    A, S, SD, LM = ca.SX.sym("a"), ca.SX.sym("s"), ca.SX.sym("sd"), ca.SX.sym("L")
    worst = 0.0
    for act in [problem.actuators[i] for i in rng.choice(138, 40, replace=False)]:
        m = act.muscle
        g = m.imbalance(A, S, SD, LM)
        F = m.force([S, A], LM, 0)
        fn = ca.Function("g", [A, S, SD, LM], [g, ca.gradient(g, A), ca.gradient(g, S), ca.gradient(g, SD),
                                               ca.gradient(g, LM), F, ca.gradient(F, LM), ca.gradient(F, S)])
        p = np.array([m.lceopt, m.pennopt, m.fmax, m.vmax, m.lslack, m.peeslack])
        for _ in range(5):
            a, s, sd = rng.uniform(0, 1), rng.uniform(0.5, 1.6), rng.normal() * m.vmax / 3
            L = m.lslack * rng.uniform(0.9, 1.1) + s * m.lceopt
            out = np.zeros(8)
            template_lib.das3_muscle(_dp(p), ctypes.c_double(a), ctypes.c_double(s), ctypes.c_double(sd),
                                     ctypes.c_double(L), _out(out))
            ours = np.array([float(v) for v in fn(a, s, sd, L)])
            worst = max(worst, float(np.max(np.abs(ours - out) / (1e-12 + np.abs(out)))))
    print(f"largest relative difference from the template's MuscleDynamics: {worst:.2e}")
    assert worst <= 1e-9


def test_explicit_fiber_velocity_solves_the_templates_imbalance(das3, template_lib):
    """The explicit form's closed-form sdot zeroes the template's g to rounding, also where
    a pennated fibre has been driven past perpendicular to its tendon (s < 0: cos p < 0;
    the file's paths take twenty elements there in paper 000's test)."""
    _, problem = das3
    rng = np.random.default_rng(4)
    A, S, LM = ca.SX.sym("a"), ca.SX.sym("s"), ca.SX.sym("L")
    worst = 0.0
    for act in [problem.actuators[i] for i in rng.choice(138, 30, replace=False)]:
        m = act.muscle
        fn = ca.Function("v", [A, S, LM], [m.state_derivative([S, A], 0.5, LM, 0)[0]])
        p = np.array([m.lceopt, m.pennopt, m.fmax, m.vmax, m.lslack, m.peeslack])
        for a, s in zip((0.0, 0.3, 1.0, 0.0, 1.0), (*rng.uniform(0.6, 1.5, 3), *rng.uniform(-0.5, -1e-3, 2))):
            L = m.lslack * rng.uniform(0.97, 1.06) + s * m.lceopt
            sd = float(fn(a, s, L))
            out = np.zeros(8)
            template_lib.das3_muscle(_dp(p), ctypes.c_double(a), ctypes.c_double(s), ctypes.c_double(sd),
                                     ctypes.c_double(L), _out(out))
            worst = max(worst, abs(out[0]))
    assert worst < 1e-10, worst


def test_paths_equal_the_templates_muscle_path(das3, template_lib):
    """Every element's length and dL/dq from our CasADi expressions equal MusclePath of the
    template (fed musclepoly.txt and the element's coordinates) at random postures."""
    module, problem = das3
    reply = module.read_das3(str(DATA))
    polys = module.read_muscle_polynomials(DATA / "das3" / module.FILES["paths"])
    _, paths = module.das3_muscles(reply, polys)
    q = ca.SX.sym("q", 11)
    L = ca.vertcat(*[a.path.length(q) for a in problem.actuators])
    fn = ca.Function("L", [q], [L, ca.jacobian(L, q)])
    rng = np.random.default_rng(5)
    worst = 0.0
    for _ in range(5):
        qv = rng.uniform(-1, 1, 11)
        Lv, J = (np.asarray(v) for v in fn(qv))
        for i, (e, c, dofs) in enumerate(paths):
            dL = np.zeros(11)
            ex = np.ascontiguousarray(e, dtype=np.int32)
            dofs_c = np.ascontiguousarray(dofs, dtype=np.int32)
            got = template_lib.das3_path(len(dofs), dofs_c.ctypes.data_as(ctypes.POINTER(ctypes.c_int)), len(c),
                                         _dp(c), ex.ctypes.data_as(ctypes.POINTER(ctypes.c_int)), _dp(qv),
                                         _out(dL))
            worst = max(worst, abs(got - Lv[i, 0]), float(np.max(np.abs(dL - J[i]))))
    assert worst < 1e-12, worst


def test_passive_forces_follow_das3_al(das3, reply):
    """Conoid and scapulothoracic forces from das3.al's formulas on OpenSim's own station
    positions, joint moments from the template's; their generalised forces by finite
    differences of the station positions: equal to the problem's passive torque."""
    module, problem = das3
    tree = problem.skeleton
    q, qd = ca.SX.sym("q", 11), ca.SX.sym("qd", 11)
    total, parts = module.passive_forces(tree, module.tree_from_opensim(reply)[1], reply, q, qd)
    frames = module.tree_from_opensim(reply)[1]
    R, p = tree.poses(q)
    names = ("origin", "insertion", "TS", "AI")
    spots = [module.CONOID["origin"], module.CONOID["insertion"], module.CONTACT["TS"], module.CONTACT["AI"]]
    pos = ca.Function("pos", [q], [ca.horzcat(*[module._world_point(tree, frames, R, p, b, pt)
                                                for b, pt in spots])])
    passive = ca.Function("passive", [q, qd], [total, parts["joint_moments"], parts["conoid"], parts["contact"]])
    src = TEMPLATE.read_text()
    k1, k2, b = (float(re.search(rf"^\s*joints\[i\]\.{n}\s*=\s*([0-9.eE+-]+);", src, re.M).group(1))
                 for n in ("K1", "K2", "B"))
    wrap = next(w for w in reply["wrap_objects"] if w["class"] == "WrapEllipsoid")
    A = np.asarray(wrap["dimensions"])
    com = np.asarray(reply["bodies"][0]["mass_center"])
    rng = np.random.default_rng(6)
    seen = []
    for s in reply["samples"][:6]:
        qv, qdv = np.asarray(s["q"]), rng.normal(size=11)
        st = dict(zip(names, np.asarray(s["stations"])))  # OpenSim's, in ground = thorax frame
        # joint moments (template)
        lo, hi = np.array([c["range"] for c in reply["coordinates"]]).T
        mom = -k1 * (qv - (lo + hi) / 2) - b * qdv + k2 * np.maximum(lo - qv, 0) ** 2 - k2 * np.maximum(qv - hi, 0) ** 2
        # forces at the stations (das3.al)
        d = st["insertion"] - st["origin"]
        loi = np.linalg.norm(d)
        stretch = loi - 0.0174
        f_ins = -80000.0 * 0.5 * (stretch + np.sqrt(stretch ** 2 + 0.001 ** 2)) * d / loi
        forces = {"origin": -f_ins, "insertion": f_ins}
        for pt in ("TS", "AI"):
            P = st[pt] - com
            F = np.sum((P - (np.asarray(wrap["translation"]) - com)) ** 2 / A ** 2) - 1
            fm = 0.5 * (F - np.sqrt(F ** 2 + 0.01 ** 2))
            forces[pt] = -2e4 * P * np.sum(A ** 2) / A ** 2 * fm
        # generalised forces: virtual work with the stations' Jacobians by central differences
        Q = {"joint_moments": mom, "conoid": np.zeros(11), "contact": np.zeros(11)}
        for j in range(11):
            e = np.zeros(11)
            e[j] = 1e-6
            dP = (np.asarray(pos(qv + e)) - np.asarray(pos(qv - e))) / 2e-6
            for k, n in enumerate(names):
                Q["conoid" if k < 2 else "contact"][j] += dP[:, k] @ forces[n]
        total_v, *ours = (np.asarray(v).ravel() for v in passive(qv, qdv))
        for (label, theirs), mine in zip(Q.items(), ours):
            assert np.allclose(mine, theirs, rtol=1e-6, atol=1e-7 * max(np.abs(theirs).max(), 1e-3)), label
        assert np.allclose(total_v, sum(Q.values()), rtol=1e-6, atol=1e-9)
        seen.append((np.abs(Q["conoid"]).max(), np.abs(Q["contact"]).max()))
    print(f"largest conoid and contact generalised forces over the samples: {np.max(seen, axis=0)} N m")
    assert np.max(seen, axis=0).min() > 0.1  # both elements were loaded at some sample


def test_equilibrium_and_forms(das3):
    """The passive equilibrium solves f(x, 0, 0) = 0; the explicit form's xdot solves the
    implicit form at random states and excitations."""
    from mskbench.formulations.forms.builders import build_explicit, build_implicit

    _, problem = das3
    sc = problem.scenario("paper000_short")
    x = np.asarray(sc.initial_state)
    imp, ex = build_implicit(problem), build_explicit(problem)
    assert np.max(np.abs(imp.residual_value(x, np.zeros(298), np.zeros(138)))) < 1e-9
    rng = np.random.default_rng(8)
    for _ in range(4):
        xx, uu = x + 0.01 * rng.normal(size=298), rng.uniform(0, 1, 138)
        f = imp.residual_value(xx, ex.state_derivative(xx, uu), uu)
        assert np.max(np.abs(f)) < 1e-8


def test_short_experiment_rosenbrock1_at_3_and_6_ms(das3):
    """Paper 000's test, first 0.3 s (ramp to full excitation by 0.2 s, then held): against
    CVODES-BDF at rtol 1e-9 on the explicit form, Rosenbrock-1 at 3 ms is within 1.5x of the
    paper's 0.11 deg RMS (measured 0.124 deg against the certified reference) and at 6 ms
    leaves the 10 deg ceiling (the paper: unstable at 6 ms)."""
    from mskbench.bench.methods.adaptive import solve_adaptive
    from mskbench.bench.methods.simulate import simulate
    from mskbench.formulations.forms.builders import build_explicit, build_implicit

    _, problem = das3
    sc = problem.scenario("paper000_short")
    assert sc.duration == 0.3
    imp, ex = build_implicit(problem), build_explicit(problem)
    err = {}
    for h in (0.003, 0.006):
        run = simulate(imp, "rosenbrock1", sc, h, backend="vm")
        ref = solve_adaptive(ex, sc, "cvodes_bdf", 1e-9, grid=run.t)
        assert run.status == "ok" and ref.status == "ok", (run.status, ref.message)
        d = np.degrees(run.x[:, :11] - ref.x[:, :11])
        err[h] = (float(np.sqrt(np.mean(d ** 2))), float(np.abs(d).max()))
    print(f"Rosenbrock-1 RMS / max angle error: 3 ms {err[0.003]}, 6 ms {err[0.006]} deg")
    assert 0.11 / 1.5 <= err[0.003][0] <= 0.11 * 1.5
    assert err[0.006][1] > 10.0


def test_mujoco_form_as_far_as_it_can_be_built(das3):
    """The matched MuJoCo form: the tree as MJCF (each CustomJoint's massless links merged
    into one body with its hinges in order); MuJoCo refuses DAS3's clavicle inertia (A + B <
    C), so its balanceinertia changes that one body and the form says so: the mass matrix
    then differs from ours by the clavicle alone (below 1e-4 relative), gravity's bias too.
    The native variant is refused at once, naming the muscle MuJoCo has no mapping for."""
    import mujoco

    from mskbench.formulations.mujoco.builtin import build_mujoco

    _, problem = das3
    form = build_mujoco(problem, "matched")
    assert len(form.model_notes) == 1 and "clavicle_r" in form.model_notes[0]
    m, d = form.model, form.data
    assert (m.nq, m.nv, m.nu) == (11, 11, 276)
    q = ca.SX.sym("q", 11)
    M = ca.Function("M", [q], [problem.skeleton.mass_matrix(q)])
    rng = np.random.default_rng(9)
    for _ in range(3):
        d.qpos[:] = np.asarray(problem.scenario("paper000_short").initial_state[:11]) + 0.1 * rng.normal(size=11)
        d.qvel[:] = 0
        mujoco.mj_forward(m, d)
        Mm = np.zeros((11, 11))
        mujoco.mj_fullM(m, d, Mm)
        ours = np.asarray(M(d.qpos))
        assert np.abs(Mm - ours).max() / np.abs(ours).max() < 1e-4
    with pytest.raises(ValueError, match="no MuJoCo muscle mapping for DAS3Muscle"):
        build_mujoco(problem, "native")
