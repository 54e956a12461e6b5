"""``gait2d`` checked off our ground: its implicit residual and exact sparse Jacobians against
``gait2dc.c`` itself (BioMAC-Sim-Toolbox's C source, compiled here with a stand-in for the
MEX interface), its skeleton and contact forces against MuJoCo, and the forms' own
consistency.

``gait2dc.c`` calls functions that Autolev generated from ``gait2dc_dyn.al`` and
``contact.al`` (the multibody equations and the contact point's equations), which the
toolbox ships only as those ``.al`` sources. The stand-ins for them here are a second
transcription of the ``.al`` files, written in this test and not in the package: the
multibody equations by Lagrange's equations on the segments' centres of mass (the package
uses recursive Newton-Euler on a rigid-body tree), the contact point's equations in
Autolev's own variable names. They are compiled from CasADi expressions into C and linked
with ``gait2dc.c``, which then does what it does in the toolbox: reads the parameter
matrix, computes the muscles, the joint moments, the ground reaction forces from the
contact states, and assembles f and the sparse df/dx, df/dxdot, df/du by its own chain
rules.
"""

from __future__ import annotations

import csv
import ctypes
import math
import shutil
import subprocess

import casadi as ca
import numpy as np
import pytest
from conftest import DATA, needs_data

GAIT2DC = DATA / "gait2d" / "gait2dc.c"

MEX_H = r"""
#include <stddef.h>
typedef size_t mwSize;
typedef size_t mwIndex;
typedef enum { mxREAL = 0 } mxComplexity;
typedef struct mxArray_s { mwSize m, n; double *pr; mwIndex *ir, *jc; int sparse; char *str; } mxArray;
mxArray *mxCreateDoubleMatrix(mwSize m, mwSize n, mxComplexity c);
mxArray *mxCreateSparse(mwSize m, mwSize n, mwSize nzmax, mxComplexity c);
double *mxGetPr(const mxArray *a);
mwIndex *mxGetIr(const mxArray *a);
mwIndex *mxGetJc(const mxArray *a);
mwSize mxGetM(const mxArray *a);
mwSize mxGetN(const mxArray *a);
int mxIsDouble(const mxArray *a);
int mxIsComplex(const mxArray *a);
int mxIsChar(const mxArray *a);
char *mxArrayToString(const mxArray *a);
void mexErrMsgTxt(const char *msg);
"""

# The MEX functions over plain structs, and a call that returns gait2dc's error message
# instead of ending the process.
HARNESS_C = r"""
#include <setjmp.h>
#include <stdlib.h>
#include <string.h>
#include "mex.h"
void mexFunction(int nlhs, mxArray *plhs[], int nrhs, const mxArray *prhs[]);
static jmp_buf failed;
static char message[512];
mxArray *mxCreateDoubleMatrix(mwSize m, mwSize n, mxComplexity c) {
    mxArray *a = calloc(1, sizeof(mxArray)); a->m = m; a->n = n; a->pr = calloc(m * n + 1, sizeof(double));
    return a; }
mxArray *mxCreateSparse(mwSize m, mwSize n, mwSize nzmax, mxComplexity c) {
    mwSize cap = nzmax > m * n ? nzmax : m * n;   /* gait2dc checks its estimates after writing */
    mxArray *a = calloc(1, sizeof(mxArray)); a->m = m; a->n = n; a->sparse = 1;
    a->pr = calloc(cap + 1, sizeof(double)); a->ir = calloc(cap + 1, sizeof(mwIndex));
    a->jc = calloc(n + 1, sizeof(mwIndex)); return a; }
double *mxGetPr(const mxArray *a) { return a->pr; }
mwIndex *mxGetIr(const mxArray *a) { return a->ir; }
mwIndex *mxGetJc(const mxArray *a) { return a->jc; }
mwSize mxGetM(const mxArray *a) { return a->m; }
mwSize mxGetN(const mxArray *a) { return a->n; }
int mxIsDouble(const mxArray *a) { return a->str == NULL; }
int mxIsComplex(const mxArray *a) { return 0; }
int mxIsChar(const mxArray *a) { return a->str != NULL; }
char *mxArrayToString(const mxArray *a) { return a->str; }
void mexErrMsgTxt(const char *msg) { strncpy(message, msg, sizeof message - 1); longjmp(failed, 1); }
mxArray *h_double(mwSize m, mwSize n, const double *data) {
    mxArray *a = mxCreateDoubleMatrix(m, n, mxREAL); memcpy(a->pr, data, m * n * sizeof(double)); return a; }
mxArray *h_string(const char *s) {
    mxArray *a = calloc(1, sizeof(mxArray)); a->m = 1; a->n = strlen(s); a->str = strdup(s); return a; }
int h_call(int nlhs, mxArray **plhs, int nrhs, const mxArray **prhs, char *err, int len) {
    if (setjmp(failed)) { strncpy(err, message, len - 1); return 1; }
    mexFunction(nlhs, plhs, nrhs, prhs); return 0; }
int h_sparse(const mxArray *a) { return a->sparse; }
"""

# Glue from gait2dc's Autolev prototypes (gait2dc.h) to the CasADi-generated stand-ins.
GLUE_C = r"""
#include <math.h>
#include <stdlib.h>
#include "mex.h"
#include "gait2dc.h"
#include "standins.h"
#define NP 21
static void params(param_struct *p, double *v) {
    double w[NP] = {p->TrunkMass, p->TrunkInertia, p->TrunkCMy, p->ThighMass, p->ThighInertia, p->ThighCMy,
        p->ThighLen, p->ShankMass, p->ShankInertia, p->ShankCMy, p->ShankLen, p->FootMass, p->FootInertia,
        p->FootCMx, p->FootCMy, p->bodyweight, p->airdrag, p->wind, p->slope, p->gravity, 0.0};
    for (int i = 0; i < NP; i++) v[i] = w[i]; }
static void rows(const double *cm, int m, int n, double *out) {   /* column-major -> row-major */
    for (int i = 0; i < m; i++) for (int j = 0; j < n; j++) out[i * n + j] = cm[i + j * m]; }
static void multibody(param_struct *par, double *q, double *qd, double *qdd, double *mom, double *grf,
                      double *Zero, double *dz_dq, double *dz_dqd, double *dz_dqdd, double *dz_dmom,
                      double *dz_dgrf, double *fk, double *dfk_dq, double *fkdot, double *dfkdot_dq) {
    static double p[NP], r[6][81], rf[3][42 * 9];
    static casadi_int iw[mb_SZ_IW]; static double w[mb_SZ_W];
    const double *arg[mb_SZ_ARG] = {p, q, qd, qdd, mom, grf};
    double *res[mb_SZ_RES] = {Zero, r[0], r[1], r[2], r[3], r[4], fk, rf[0], fkdot, rf[1]};
    params(par, p);
    multibody_standin(arg, res, iw, w, 0);
    rows(r[0], 9, 9, dz_dq); rows(r[1], 9, 9, dz_dqd); rows(r[2], 9, 9, dz_dqdd);
    rows(r[3], 9, 6, dz_dmom); rows(r[4], 9, 6, dz_dgrf); rows(rf[0], 42, 9, dfk_dq); rows(rf[1], 42, 9, dfkdot_dq); }
void gait2dc_dynamics_al(param_struct* par, double q[NDOF], double qd[NDOF], double qdd[NDOF], double mom[NMOM],
    double grf[NGRF], double Zero[NDOF], double dz_dq[NDOF][NDOF], double dz_dqd[NDOF][NDOF],
    double dz_dqdd[NDOF][NDOF], double dz_dmom[NDOF][NMOM], double dz_dgrf[NDOF][NGRF], double fk[NFK],
    double dfk_dq[NFK][NDOF], double fkdot[NFK], double dfkdot_dq[NFK][NDOF]) {
    multibody(par, q, qd, qdd, mom, grf, Zero, &dz_dq[0][0], &dz_dqd[0][0], &dz_dqdd[0][0], &dz_dmom[0][0],
              &dz_dgrf[0][0], fk, &dfk_dq[0][0], fkdot, &dfkdot_dq[0][0]); }
void gait2dc_FK_al(param_struct* par, double q[NDOF], double qd[NDOF], double qdd[NDOF], double fk[NFK],
    double dfk_dq[NFK][NDOF], double fkdot[NFK], double dfkdot_dq[NFK][NDOF]) {
    double mom[NMOM] = {0}, grf[NGRF] = {0}, z[NDOF], a[NDOF][NDOF], b[NDOF][NDOF], c[NDOF][NDOF], d[NDOF][NMOM], e[NDOF][NGRF];
    multibody(par, q, qd, qdd, mom, grf, z, &a[0][0], &b[0][0], &c[0][0], &d[0][0], &e[0][0], fk, &dfk_dq[0][0],
              fkdot, &dfkdot_dq[0][0]); }
void gait2dc_stick_al(param_struct* par, double q[NDOF], double qd[NDOF], double qdd[NDOF], double fk[NFK],
    double dfk_dq[NFK][NDOF], double fkdot[NFK], double dfkdot_dq[NFK][NDOF], double Stick[NSTICK][2]) {
    mexErrMsgTxt("stand-in: Stick is not used by this test"); }
void acc_al(param_struct* par, double q[NDOF], double qd[NDOF], double qdd[NDOF], double acc[42],
    double dacc_dq[42][NDOF], double dacc_dqd[42][NDOF], double dacc_dqdd[42][NDOF]) {
    mexErrMsgTxt("stand-in: Accelerometer is not used by this test"); }
void contact_al(contactprop* c, double fk[6], double fkdot[6], double xc[4], double xcdot[2], double f[4],
    double df_dfk[4][6], double df_dfkdot[4][6], double df_dxc[4][4], double df_dxcdot[4][2]) {
    static double r[4][24]; static casadi_int iw[ct_SZ_IW]; static double w[ct_SZ_W];
    double p[9] = {c->kxx, c->kxy, c->kyy, c->b, c->c, c->x, c->y, c->LambdaX, c->LambdaY};
    const double *arg[ct_SZ_ARG] = {p, fk, fkdot, xc, xcdot};
    double *res[ct_SZ_RES] = {f, r[0], r[1], r[2], r[3]};
    contact_standin(arg, res, iw, w, 0);
    rows(r[0], 4, 6, &df_dfk[0][0]); rows(r[1], 4, 6, &df_dfkdot[0][0]); rows(r[2], 4, 4, &df_dxc[0][0]);
    rows(r[3], 4, 2, &df_dxcdot[0][0]); }
"""


def multibody_standin() -> ca.Function:
    """gait2dc_dyn.al by Lagrange's equations: (par, q, qd, qdd, mom, grf) -> Zero = (Fr + Fr*)/100
    and its Jacobians, with fk (per segment: its origin, then its rotation row by row), fkdot and
    their derivatives in q."""
    p = ca.SX.sym("p", 21)
    (mT, IT, cT, mTh, ITh, cTh, lTh, mS, IS, cS, lS, mF, IF, cFx, cFy, bw, drag, wind, slope,
     g) = (p[i] for i in range(20))
    q, qd, qdd = ca.SX.sym("q", 9), ca.SX.sym("qd", 9), ca.SX.sym("qdd", 9)
    mom, grf = ca.SX.sym("mom", 6), ca.SX.sym("grf", 6)

    def axes(th):
        return ca.vertcat(ca.cos(th), ca.sin(th)), ca.vertcat(-ca.sin(th), ca.cos(th))

    hip = q[0:2]
    th = {"T": q[2]}
    seg = []  # (mass, inertia, com, angle, origin)
    e1, e2 = axes(th["T"])
    seg.append((mT, IT, hip + cT * e2, th["T"], hip))
    feet = []
    for k in (3, 6):
        a_th, a_sh, a_ft = q[2] + q[k], q[2] + q[k] + q[k + 1], q[2] + q[k] + q[k + 1] + q[k + 2]
        _, t2 = axes(a_th)
        knee = hip - lTh * t2
        _, s2 = axes(a_sh)
        ankle = knee - lS * s2
        f1, f2 = axes(a_ft)
        seg += [(mTh, ITh, hip + cTh * t2, a_th, hip), (mS, IS, knee + cS * s2, a_sh, knee),
                (mF, IF, ankle + cFx * f1 + cFy * f2, a_ft, ankle)]
        feet.append((ankle, a_ft, f1, f2))
    gvec = g * ca.vertcat(-ca.sin(slope), -ca.cos(slope))
    T, V = 0, 0
    for m, inertia, c, a, _ in seg:
        v = ca.jtimes(c, q, qd)
        T += 0.5 * m * ca.dot(v, v) + 0.5 * inertia * ca.jtimes(a, q, qd) ** 2
        V -= m * ca.dot(gvec, c)
    M = ca.hessian(T, qd)[0]
    lhs = M @ qdd + ca.jtimes(ca.gradient(T, qd), q, qd) - ca.gradient(T, q) + ca.gradient(V, q)
    Q = ca.vertcat(0, 0, 0, mom)
    cvec = ca.SX.sym("c", 2)
    for (ankle, a_ft, f1, f2), k in zip(feet, (0, 3)):
        R = ca.horzcat(f1, f2)
        # the foot's material point at the world origin carries (Fx, Fy) and Mz, in body weights
        point = ankle + R @ cvec
        J = ca.substitute(ca.jacobian(point, q), cvec, R.T @ (0 - ankle))
        Q += bw * (J.T @ grf[k:k + 2] + ca.jacobian(a_ft, q).T * grf[k + 2])
    com = seg[0][2]
    air = ca.jtimes(com, q, qd) - ca.vertcat(wind, 0)
    Q += ca.jacobian(com, q).T @ (-drag * ca.norm_2(air) * air)
    zero = (Q - lhs) / 100
    fk = []
    for _, _, _, a, origin in seg:
        e1, e2 = axes(a)
        fk += [origin[0], origin[1], e1[0], e2[0], e1[1], e2[1]]
    fk = ca.vertcat(*fk)
    fkdot = ca.jtimes(fk, q, qd)
    outs = [zero, ca.jacobian(zero, q), ca.jacobian(zero, qd), ca.jacobian(zero, qdd), ca.jacobian(zero, mom),
            ca.jacobian(zero, grf), fk, ca.jacobian(fk, q), fkdot, ca.jacobian(fkdot, q)]
    return ca.Function("multibody_standin", [p, q, qd, qdd, mom, grf], [ca.densify(o) for o in outs])


def contact_standin() -> ca.Function:
    """contact.al, in its own names: (kxx, kxy, kyy, b, c, x, y, LambdaX, LambdaY), fk{6},
    fkdot{6}, xc{4}, xcdot{2} -> f and d(f)/d(fk, fkdot, xc, xcdot)."""
    par = ca.SX.sym("par", 9)
    kxx, kxy, kyy, B, c, x0, y0, lx, ly = (par[i] for i in range(9))
    fk, fkdot, xc, xcdot = ca.SX.sym("fk", 6), ca.SX.sym("fkdot", 6), ca.SX.sym("xc", 4), ca.SX.sym("xcdot", 2)
    _, xc2, xc3, xc4 = (xc[i] for i in range(4))
    scale1 = 10
    d1 = c * xc4 * (scale1 * xcdot[0] - 1) - xc3
    d2 = c * xc4 * (scale1 * xcdot[0] + 1) - xc3
    Ffriction = ca.sqrt(d1 * d1 + lx) - ca.sqrt(d2 * d2 + lx) - 2 * xc3
    scale2 = 200
    d = ca.sqrt(xc4 * xc4 + scale2 * scale2 * xc2 * xc2 + ly)
    Fnormal = xc4 + scale2 * xc2 - d
    R = ca.vertcat(ca.horzcat(fk[2], fk[3]), ca.horzcat(fk[4], fk[5]))
    Rdot = ca.vertcat(ca.horzcat(fkdot[2], fkdot[3]), ca.horzcat(fkdot[4], fkdot[5]))
    pvec, pdot = fk[0:2], fkdot[0:2]
    pg, pgdot, Fg = xc[0:2], xcdot, xc[2:4]
    K = ca.vertcat(ca.horzcat(kxx, kxy), ca.horzcat(kxy, kyy))
    Fl = R.T @ Fg
    ploc = R.T @ (pg - pvec)
    v = R.T @ (pgdot - pdot) + Rdot.T @ (pg - pvec)
    xdef = ploc - ca.vertcat(x0, y0)
    F = K @ xdef + B * v
    f = ca.vertcat(Ffriction, Fnormal, Fl - F)
    outs = [f, ca.jacobian(f, fk), ca.jacobian(f, fkdot), ca.jacobian(f, xc), ca.jacobian(f, xcdot)]
    return ca.Function("contact_standin", [par, fk, fkdot, xc, xcdot], [ca.densify(o) for o in outs])


def parameter_matrix(path) -> np.ndarray:
    """The sheet as MATLAB's ``xlsread`` gives it: the numeric cells from the first row and
    column holding a number to the last, text cells NaN; returned in column order (gait2dc.c
    indexes it column-major)."""
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))

    def num(cell):
        try:
            return float(cell)
        except ValueError:
            return math.nan

    table = np.array([[num(c) for c in r] for r in rows])
    has = ~np.isnan(table)
    r0, r1 = np.where(has.any(1))[0][[0, -1]]
    c0, c1 = np.where(has.any(0))[0][[0, -1]]
    return np.asfortranarray(table[r0:r1 + 1, c0:c1 + 1])


class Gait2dc:
    """gait2dc.c compiled with the stand-ins, called as MATLAB would call the MEX function."""

    def __init__(self, build_dir):
        cc = shutil.which("cc")
        if cc is None:
            pytest.skip("no C compiler (cc)")
        src = build_dir
        (src / "mex.h").write_text(MEX_H)
        shutil.copy(GAIT2DC, src / "gait2dc.c")
        shutil.copy(GAIT2DC.with_name("gait2dc.h"), src / "gait2dc.h")
        gen = ca.CodeGenerator("standins.c", {"with_header": True})
        mb, ct = multibody_standin(), contact_standin()
        gen.add(mb)
        gen.add(ct)
        gen.generate(str(src) + "/")
        sizes = "".join(f"#define {tag}_SZ_{k.upper()} {getattr(fn, 'sz_' + k)()}\n"
                        for tag, fn in (("mb", mb), ("ct", ct)) for k in ("arg", "res", "iw", "w"))
        (src / "glue.c").write_text(sizes + GLUE_C)
        (src / "harness.c").write_text(HARNESS_C)
        lib = src / "gait2dc.so"
        subprocess.run([cc, "-O1", "-shared", "-fPIC", "-w", "-o", str(lib), "gait2dc.c", "glue.c",
                        "standins.c", "harness.c", "-lm"], cwd=src, check=True, capture_output=True)
        self.lib = ctypes.CDLL(str(lib))
        for name in ("h_double", "h_string"):
            getattr(self.lib, name).restype = ctypes.c_void_p
        self.lib.h_double.argtypes = [ctypes.c_size_t, ctypes.c_size_t, ctypes.POINTER(ctypes.c_double)]
        self.lib.h_string.argtypes = [ctypes.c_char_p]
        self.lib.h_call.argtypes = [ctypes.c_int, ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p,
                                    ctypes.c_char_p, ctypes.c_int]
        for name in ("mxGetPr", "mxGetIr", "mxGetJc"):
            getattr(self.lib, name).restype = ctypes.c_void_p
            getattr(self.lib, name).argtypes = [ctypes.c_void_p]
        for name in ("mxGetM", "mxGetN"):
            getattr(self.lib, name).restype = ctypes.c_size_t
            getattr(self.lib, name).argtypes = [ctypes.c_void_p]
        self.lib.h_sparse.argtypes = [ctypes.c_void_p]

    def _double(self, a):
        a = np.asfortranarray(np.atleast_2d(np.asarray(a, float).T).T if np.ndim(a) == 1 else a, float)
        return self.lib.h_double(a.shape[0], a.shape[1], a.ctypes.data_as(ctypes.POINTER(ctypes.c_double)))

    def _read(self, ptr):
        m, n = self.lib.mxGetM(ptr), self.lib.mxGetN(ptr)
        pr = self.lib.mxGetPr(ptr)
        if not self.lib.h_sparse(ptr):
            return np.ctypeslib.as_array(ctypes.cast(pr, ctypes.POINTER(ctypes.c_double)), (m * n,)).reshape(
                (m, n), order="F").copy()
        jc = np.ctypeslib.as_array(ctypes.cast(self.lib.mxGetJc(ptr), ctypes.POINTER(ctypes.c_size_t)), (n + 1,))
        nnz = int(jc[-1])
        out = np.zeros((m, n))
        if nnz:
            ir = np.ctypeslib.as_array(ctypes.cast(self.lib.mxGetIr(ptr), ctypes.POINTER(ctypes.c_size_t)), (nnz,))
            val = np.ctypeslib.as_array(ctypes.cast(pr, ctypes.POINTER(ctypes.c_double)), (nnz,))
            for j in range(n):
                for k in range(int(jc[j]), int(jc[j + 1])):
                    out[ir[k], j] += val[k]
        return out

    def __call__(self, command: str, *args, nlhs: int = 1):
        prhs = [self.lib.h_string(command.encode())] + [self._double(a) for a in args]
        pin = (ctypes.c_void_p * len(prhs))(*prhs)
        pout = (ctypes.c_void_p * max(nlhs, 1))()
        err = ctypes.create_string_buffer(512)
        if self.lib.h_call(nlhs, pout, len(prhs), pin, err, 512):
            raise RuntimeError(f"gait2dc: {err.value.decode()}")
        return [self._read(pout[i]) for i in range(nlhs)]


# -- the comparison ---------------------------------------------------------------------------
def _layout(problem):
    """gait2dc's state index -> ours: q, qd, then the 16 Lce, the 16 activations, the contact
    states (the same order in both)."""
    n, m = problem.n_dof, problem.n_muscles
    ours = list(range(2 * n))
    ours += [2 * n + 2 * i for i in range(m)] + [2 * n + 2 * i + 1 for i in range(m)]
    ours += list(range(2 * n + 2 * m, problem.n_states))
    return np.array(ours)


def _row_scale(problem):
    """gait2dc's rows are ours times this: its kinematic rows are qd - qdot, its equations of
    motion (Fr + Fr*)/100, the rest as ours."""
    s = np.ones(problem.n_states)
    s[:problem.n_dof] = -1.0
    s[problem.n_dof:2 * problem.n_dof] = -0.01
    return s


def random_point(problem, rng):
    """A state, its derivative and excitations anywhere in the model's range: both branches of
    the force-velocity curve, feet in and out of contact, forces of either sign."""
    n, m = problem.n_dof, problem.n_muscles
    lo, hi = np.array(problem.coordinate_bounds).T
    q = rng.uniform(lo, hi)
    x = np.concatenate([q, rng.uniform(-3, 3, n), np.column_stack([rng.uniform(0.5, 1.6, m),
                                                                  rng.uniform(0, 1, m)]).ravel(),
                        np.column_stack([rng.uniform(-0.5, 0.5, 4), rng.uniform(-0.02, 0.05, 4),
                                         rng.uniform(-0.5, 0.5, 4), rng.uniform(-0.1, 1.5, 4)]).ravel()])
    return x, rng.uniform(-5, 5, problem.n_states), rng.uniform(0, 1, m)


def _relative(a, b):
    return float(np.max(np.abs(a - b) / (1.0 + np.abs(b))))


@pytest.fixture(scope="module")
def gait2dc(tmp_path_factory):
    model = Gait2dc(tmp_path_factory.mktemp("gait2dc"))
    return model


@needs_data("gait2d", "gait2dc.c")
@pytest.mark.parametrize("air_drag", [False, True], ids=["no_drag", "air_drag"])
def test_residual_and_jacobians_equal_gait2dc_c(gait2dc, air_drag):
    """f(x, xdot, u), df/dx, df/dxdot and df/du of our implicit form equal gait2dc.c's own at
    40 random points to 1e-10 (relative, or absolute below 1), with the sheet read as
    gait2dc.c reads it (the parameter matrix from the CSV, air drag zeroed there when ours is
    off); the sparsity patterns hold gait2dc's nonzeros."""
    from mskbench.formulations.forms.builders import build_implicit
    from mskbench.formulations.problems import gait2d

    problem = gait2d.build(air_drag=air_drag)
    form = build_implicit(problem)
    par = parameter_matrix(DATA / "gait2d" / "gait2dc_par.csv")
    if not air_drag:
        par[np.where(par[:, 0] == 1)[0][0] + 2, 1] = 0.0  # the sheet's "Air drag" cell
    x0, = gait2dc("Initialize", par)
    assert x0.shape == (problem.n_states, 1)
    perm, scale = _layout(problem), _row_scale(problem)
    rng = np.random.default_rng(2011)
    worst = {"f": 0.0, "df_dx": 0.0, "df_dxdot": 0.0, "df_du": 0.0}
    for _ in range(40):
        x, xdot, u = random_point(problem, rng)
        f_c, dfdx_c, dfdxdot_c, dfdu_c = gait2dc("Dynamics", x[perm], xdot[perm], u, nlhs=4)
        f, dfdx, dfdxdot, dfdu = (np.asarray(v, float) for v in form.residual_jacobians(x, xdot, u))
        ours = {"f": scale * f[perm],
                # gait2dc returns the transposes: (df/dx)' with its states and rows permuted
                "df_dx": (scale[:, None] * dfdx[perm][:, perm]).T,
                "df_dxdot": (scale[:, None] * dfdxdot[perm][:, perm]).T,
                "df_du": (scale[:, None] * dfdu[perm]).T}
        theirs = {"f": f_c.ravel(), "df_dx": dfdx_c, "df_dxdot": dfdxdot_c, "df_du": dfdu_c}
        for k in worst:
            worst[k] = max(worst[k], _relative(ours[k], theirs[k]))
    print(worst)
    assert all(v <= 1e-10 for v in worst.values()), worst
    # every nonzero gait2dc returns is in our structural pattern
    for key, theirs in (("df_dx", dfdx_c), ("df_dxdot", dfdxdot_c)):
        pattern = np.zeros((problem.n_states, problem.n_states), bool)
        sp = form.sparsity[key]
        rows, cols = sp.get_triplet()
        pattern[rows, cols] = True
        assert not np.any((theirs != 0) & ~pattern[perm][:, perm].T), key


# -- the forms among themselves ---------------------------------------------------------------
def _solved_forces(problem):
    x = ca.SX.sym("x", problem.n_states)
    q, qd, _ = problem.split(x)
    c = problem.contact_slice
    _, forces, _ = problem.contact.explicit(problem.skeleton, q, qd, x[c])
    return ca.Function("forces", [x], [ca.vertcat(*forces)])


def test_explicit_form_satisfies_the_implicit_residual():
    """At states whose force states are the ones the contact's conditions give (points from
    1 nm to 10 cm above the ground, sticking and sliding), the explicit form's xdot makes
    every implicit residual vanish: the skeleton's rows to 1e-12 of the body weight's
    moment, the muscles' and contact's to 1e-10; the friction solve converges everywhere."""
    from mskbench.formulations.forms.builders import build_explicit, build_implicit
    from mskbench.formulations.problems import gait2d

    problem = gait2d.build()
    fe, fi = build_explicit(problem), build_implicit(problem)
    forces = _solved_forces(problem)
    c = problem.contact_slice
    rng = np.random.default_rng(7)
    worst = np.zeros(3)
    for _ in range(25):
        x, _, u = random_point(problem, rng)
        xc = x[c].reshape(4, 4)
        xc[:, 1] = 10 ** rng.uniform(-9, -1, 4)
        x[c] = xc.ravel()
        xc[:, 2:] = np.asarray(forces(x)).reshape(4, 2)
        x[c] = xc.ravel()
        xdot, unconverged = fe.state_derivative_checked(x, u)
        assert unconverged == 0
        r = np.abs(fi.residual_value(x, xdot, u))
        worst = np.maximum(worst, [r[:18].max(), r[18:50].max(), r[50:].max()])
    print(worst)
    assert worst[0] <= 1e-12 * 735.75 * 10 and worst[1] <= 1e-10 and worst[2] <= 1e-10, worst


def test_prosthesis_removes_the_right_ankle_muscles_and_adds_the_spring():
    """The prosthesis model: 13 muscles (no right gastrocnemius, soleus, tibialis anterior),
    60 states, and the right ankle's passive moment -5000 q inside its range (plus the range
    moments' smoothing, under 2 N m there: gait2dc's soft limits leak into the range)."""
    from mskbench.formulations.problems import gait2d

    p = gait2d.build(prosthesis=True)
    assert p.n_muscles == 13 and p.n_states == 60
    assert not {"R.Gastroc", "R.Soleus", "R.TibialisAnt"} & set(p.muscle_names)
    q, qd = ca.SX.sym("q", 9), ca.SX.sym("qd", 9)
    tau = ca.Function("tau", [q, qd], [ca.vertcat(*p.passive_torque(q, qd))])
    for angle in (-0.2, 0.1, 0.3):
        t = np.asarray(tau([0, 1, 0, 0, 0, angle, 0, 0, angle], np.zeros(9))).ravel()
        assert abs(t[5] + 5000 * angle) < 2.0   # right: the spring
        assert abs(t[8]) < 2.0                  # left: inside its range, only the smoothing


# -- paper 000's tracking problem: its data and set-up ----------------------------------------
def test_winter_data_and_the_symmetry_map():
    """Winter's table as the problem reads it (50 samples, SDs floored at 2 deg and 2 % BW,
    1.325 m/s, 1.1396 s), the left-right map an involution that swaps every side-specific
    state, and a mirrored, shifted state meeting the half-cycle boundary exactly."""
    from mskbench.formulations.ocp import gait_tracking as G

    w = G.winter()
    assert w.percent.shape == (50,) and (w.speed, w.duration) == (1.325, 1.1396)
    assert min(w.sd["knee_angle_r"]) >= math.radians(2) - 1e-15 and min(w.sd["GRF_x_r"]) >= 0.02 - 1e-15
    # the left leg's data is the right's half a cycle later (Winter's table, within 0.15 rad and 0.15 BW)
    m0, _ = w.at(np.linspace(0, 0.48, 25))
    m1, _ = w.at(np.linspace(0.5, 0.98, 25))
    assert np.max(np.abs(m0[5:8] - m1[0:3])) < 0.15 and np.max(np.abs(m0[8:10] - m1[3:5])) < 0.15
    ocp = G.tracking_problem()
    model = ocp.metadata["model"]
    S = ocp.metadata["symmetry"]
    assert np.allclose(S @ S, np.eye(model.n_states))
    names = model.state_names
    for i, n in enumerate(names):
        j = int(np.argmax(S[i]))
        assert (names[j] == n) == (not any(k in n for k in ("_r", "_l", "R.", "L.", "Rheel", "Lheel", "Rtoe", "Ltoe")))
    x0 = np.random.default_rng(3).normal(size=model.n_states)
    x1 = S @ x0 + ocp.metadata["speed"] * ocp.tf * ocp.metadata["forward"]
    assert np.allclose(np.asarray(ocp.boundary(x0, x1, ocp.tf)).ravel(), 0.0)
    with pytest.raises(ValueError, match="no mirror"):
        G.symmetry_matrix(G.gait2d.build(prosthesis=True))


def _tracking_file(path, edit=lambda rows: rows):
    from mskbench.formulations.ocp import gait_tracking as G

    w = G.winter()
    header = ["percent_cycle"] + [f"{s}_{k}" for s in G.SIGNALS for k in ("mean", "sd")]
    rows = [header] + [[str(p)] + [str(v) for s in G.SIGNALS for v in (w.mean[s][i], w.sd[s][i])]
                       for i, p in enumerate(w.percent)]
    path.write_text("\n".join(",".join(r) for r in edit(rows)))
    return path


@pytest.mark.parametrize("edit, message", [
    (lambda rows: [r[:-1] for r in rows], "missing column 'GRF_y_l_sd'"),
    (lambda rows: rows[:1] + [[rows[1][0], "abc"] + rows[1][2:]] + rows[2:], "row 2, column 'hip_flexion_r_mean': 'abc'"),
    (lambda rows: rows[:1] + [["nan"] + rows[1][1:]] + rows[2:], "row 2, column 'percent_cycle': nan is not finite"),
    (lambda rows: rows[:1] + rows[2:3] + rows[1:2], "'percent_cycle' must increase"),
    (lambda rows: rows[:2], "at least 2 sample rows"),
    (lambda rows: rows[:1] + [rows[1][:2] + ["-0.1"] + rows[1][3:]] + rows[2:], "negative standard deviation"),
])
def test_a_malformed_tracking_file_is_refused_naming_file_and_column(tmp_path, edit, message):
    """A tracking file (the documented CSV) is read; one broken in any of six ways is refused
    in one line naming the file and the column or row."""
    from mskbench.formulations.ocp import gait_tracking as G

    read = G.read_tracking(_tracking_file(tmp_path / "good.csv"))
    assert np.allclose(read.mean["knee_angle_l"], G.winter().mean["knee_angle_l"])
    bad = _tracking_file(tmp_path / "bad.csv", edit)
    with pytest.raises(G.TrackingFileError) as err:
        G.read_tracking(bad)
    text = str(err.value)
    assert str(bad) in text and message in text and "\n" not in text


def test_the_gait_study_tracks_a_file_given_on_the_command_line(tmp_path, capsys):
    """``mskbench run --tracking FILE`` gives the gait studies that file (checked first: a
    malformed one is refused in one line naming it and its column, nothing run or written);
    the study's problem tracks it, and its settings are checked when it is made."""
    from mskbench.bench.cli import main
    from mskbench.bench.commands.run import _on_tracking
    from mskbench.bench.harness.options import UsageError
    from mskbench.bench.harness.suites import get_suite
    from mskbench.bench.studies.gait import GaitTrackingStudy
    from mskbench.formulations.ocp import gait_tracking as G

    # twice Winter's knee angles: a file of our own, not the built-in table
    good = _tracking_file(tmp_path / "good.csv", lambda rows: rows[:1] + [
        [v if j != 1 + 2 * G.SIGNALS.index("knee_angle_r") else str(2 * float(v)) for j, v in enumerate(r)]
        for r in rows[1:]])
    bad = _tracking_file(tmp_path / "bad.csv", lambda rows: [r[:-1] for r in rows])
    out = tmp_path / "out"
    code = main(["run", "--suite", "nightly", "--problem", "gait2d_tracking", "--tracking", str(bad),
                 "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and str(bad) in err and "'GRF_y_l_sd'" in err and "\n" not in err, err
    assert not out.exists()
    code = main(["run", "--suite", "quick", "--problem", "kick", "--tracking", str(good), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "--tracking applies to the gait tracking studies" in err and not out.exists()

    items = _on_tracking(get_suite("nightly"), str(good))
    gait = [s for s in items if isinstance(s, GaitTrackingStudy)]
    assert gait and all(s.tracking == str(good) for s in gait)
    ocp = gait[0]._problem(False, "implicit")
    k = G.SIGNALS.index("knee_angle_r")
    theirs, winter = ocp.data_at(np.array([0.1, 0.3]))[k], G.tracking_problem().data_at(np.array([0.1, 0.3]))[k]
    assert ocp.metadata["tracking"].source == str(good) and np.allclose(theirs, 2 * winter)
    with pytest.raises(UsageError, match="--tracking: tracking file"):
        _on_tracking(get_suite("nightly"), str(bad))
    with pytest.raises(ValueError, match="duration must be a positive number"):
        GaitTrackingStudy(duration=-1.0)
    with pytest.raises(ValueError, match="speed must be None or a finite number"):
        GaitTrackingStudy(speed=float("nan"))
    with pytest.raises(G.TrackingFileError, match="GRF_y_l_sd"):
        GaitTrackingStudy(tracking=str(bad))



def test_a_free_duration_is_a_setting_of_the_gait_studies(capsys, tmp_path):
    """``mskbench run --free-duration LO,HI`` frees the gait studies' cycle duration (checked
    first: a malformed or empty range is refused in one line naming the option, nothing run);
    the problem's final time is then a variable within half the range (the half cycle) whose
    data stay in phase: at the fixed duration's guess they equal the fixed problem's."""
    from mskbench.bench.cli import main
    from mskbench.bench.commands.run import _on_free_duration, free_duration_arg
    from mskbench.bench.harness.options import UsageError
    from mskbench.bench.harness.suites import get_suite
    from mskbench.bench.studies.gait import GaitTrackingStudy
    from mskbench.formulations.ocp import gait_tracking as G

    out = tmp_path / "out"
    for bad in ("1.5,0.9", "abc", "0,1", "1.0"):
        code = main(["run", "--suite", "nightly", "--problem", "gait2d_tracking", "--free-duration", bad,
                     "--out", str(out)])
        err = capsys.readouterr().err.strip()
        assert code == 2 and "--free-duration: expected LO,HI" in err and "\n" not in err, err
    assert not out.exists()
    assert main(["run", "--suite", "quick", "--problem", "kick", "--free-duration", "0.9,1.5", "--out", str(out)]) == 2
    assert "--free-duration applies to the gait tracking studies" in capsys.readouterr().err
    with pytest.raises(UsageError, match="applies to the gait tracking studies"):
        _on_free_duration([s for s in get_suite("quick") if not isinstance(s, GaitTrackingStudy)], (0.9, 1.5))
    gait = [s for s in _on_free_duration(get_suite("nightly"), free_duration_arg("0.9,1.5"))
            if isinstance(s, GaitTrackingStudy)]
    assert gait and all(s.free_duration == (0.9, 1.5) for s in gait)
    ocp, fixed = gait[0]._problem(False, "implicit"), G.tracking_problem()
    assert ocp.free_final_time == (0.45, 0.75) and ocp.data_clock == "phase" and ocp.average_cost
    t = np.linspace(0, fixed.tf, 7)
    assert np.array_equal(ocp.data_at(t), fixed.data_at(t))
    # in phase: a window twice as long takes the same data at twice the times
    assert np.array_equal(ocp.data_at(2 * t, tf=2 * fixed.tf), fixed.data_at(t))
    with pytest.raises(ValueError, match="free_duration must be None or"):
        GaitTrackingStudy(free_duration=(1.5, 0.9))
    with pytest.raises(ValueError, match="free_duration must be"):
        G.tracking_problem(free_duration=(-1, 2))


@pytest.mark.nightly
def test_the_gait_study_with_a_free_duration_chooses_one_within_its_bounds():
    """Paper 000's option: the cycle's duration free within 0.8-1.6 s at Winter's speed, 10
    intervals per half cycle from the data (measured: 976 iterations, 35 s alone; the cycle 1.036
    s, J 1.785): the solve converges, its case (under its own id) records the duration and
    stride it chose beside the data's, and the cost is still its two terms. (At 25 intervals
    it chose 0.974 s, J 1.6634; fixed-duration solves at 0.93, 0.974 and 1.02 s reached
    1.6753, 1.6635 and 1.6769: the free optimum is the fixed ones' minimum;
    docs/results/2026-12-24-gait2d.md.)"""
    from mskbench.bench.studies.gait import GaitTrackingStudy

    study = GaitTrackingStudy(scenarios=("able_bodied",), meshes=(10,), starts=("data",), replays=(),
                              free_duration=(0.8, 1.6), time_limit=600.0)
    (rows, _), = list(study.run(log=print))
    values = {r.metric: r.value for r in rows}
    assert rows[0].status == "ok", rows[0].message
    assert rows[0].case_id == "gait2d_tracking/free_duration/implicit/backward_euler/N=10/able_bodied/data"
    assert rows[0].params["free_duration_s"] == [0.8, 1.6]
    assert 0.8 < values["cycle_duration_s"] < 1.6 and values["data_duration_s"] == pytest.approx(1.1396)
    assert values["stride_length_m"] == pytest.approx(1.325 * values["cycle_duration_s"])
    assert values["objective"] == pytest.approx(values["tracking"] + values["effort"], rel=1e-6)
    assert 0.5 < values["objective"] < 4.0

@pytest.mark.nightly
def test_a_speed_the_model_cannot_reach_is_a_recorded_result_not_a_crash():
    """Walking at 6 m/s (Winter's is 1.325) within the same bounds: the solve does not
    converge in its time limit and the study records the case with IPOPT's status; the
    midpoint rule's hot start from that backward Euler solve is a failed case saying why."""
    from mskbench.bench.studies.gait import GaitTrackingStudy

    with pytest.raises(ValueError, match="give schemes with 'backward_euler' and another start first"):
        GaitTrackingStudy(schemes=("midpoint",), starts=("data", "backward_euler"))
    study = GaitTrackingStudy(scenarios=("able_bodied",), schemes=("midpoint", "backward_euler"), meshes=(10,),
                              starts=("data", "backward_euler"), speed=6.0, time_limit=5.0,
                              replays=("local",), speed_delta=0.01)
    assert study.n_cases == 6  # 3 solves (backward Euler's solution is no start of its own), each a sensitivity
    cases = {}
    for rs, _ in study.run(log=lambda *a: None):
        for r in rs:
            cases.setdefault(r.case_id, {})[r.metric] = r
    base = "gait2d_tracking/implicit/{}/N=10/able_bodied/{}"
    assert list(cases) == [base.format("backward_euler", "data"), base.format("midpoint", "data"),
                           base.format("midpoint", "backward_euler")]  # backward Euler solved first
    for cid in list(cases)[:2]:
        by = cases[cid]
        assert by["converged"].value == 0.0 and by["converged"].status in ("timeout", "not_converged")
        assert by["converged"].message in ("Maximum_WallTime_Exceeded", "Maximum_CpuTime_Exceeded",
                                           "Infeasible_Problem_Detected", "Restoration_Failed"), by["converged"]
        assert by["converged"].params["speed_m_s"] == 6.0 and math.isfinite(by["objective"].value)
        assert not any(m.startswith("replay_") for m in by)  # nothing replayed or re-solved from it
    hot = cases[base.format("midpoint", "backward_euler")]["converged"]
    assert hot.status == "failed" and "the backward_euler solve it starts from" in hot.message


@pytest.mark.nightly
def test_paper000_gait_experiment_able_bodied_tracks_winter(tmp_path):
    """Paper 000's experiment on the able-bodied model at a coarse mesh (25 intervals per half
    cycle, backward Euler, from the data): it converges, to a cost of the paper's size (2.04
    there; 1.83 = 0.56 tracking + 1.28 effort measured here), split into its terms, with the
    signals on average within one SD of Winter's mean; its rows carry the paper's numbers
    and the report's gait section shows the solve and the Fig. 6 analogue. (The prosthesis
    solve, 1191 iterations and 16 CPU minutes at 100 intervals, runs in the nightly suite;
    docs/results/2026-12-24-gait2d.md.)"""
    from mskbench.bench.harness.executor import study_kind
    from mskbench.bench.results.store import ResultsStore
    from mskbench.bench.studies import GaitTrackingStudy
    from mskbench.reports import render_report

    study = GaitTrackingStudy(scenarios=("able_bodied",), meshes=(25,), starts=("data",), time_limit=900.0,
                              speed_delta=0.01)
    assert study.n_cases == 2
    batches = list(study.run(log=print))
    assert len(batches) == 2
    (rows, series), (sens, _) = batches
    # dJ*/dv from the periodicity's multipliers against central differences of the cost
    # re-solved at v +- 0.01 m/s (measured here: 3.476 and 3.432, 1.3 % apart)
    s = {r.metric: r.value for r in sens}
    assert sens[0].status == "ok", sens[0].message
    assert s["dJdv_fd"] == pytest.approx((s["objective_plus"] - s["objective_minus"]) / 0.02)
    assert 0.5 < s["dJdv_fd"] < 20 and abs(s["dJdv_relative_difference"]) < 0.05
    values = {r.metric: r.value for r in rows}
    assert rows[0].status == "ok", rows[0].message
    assert values["objective"] == pytest.approx(values["tracking"] + values["effort"], rel=1e-6)
    assert 0.5 < values["objective"] < 4.0 and values["paper_objective"] == 2.04
    assert values["mean_abs_z"] < 1.0 and values["within_half_sd"] > 0.3
    assert values["ankle_rom_r_deg"] > 10 and values["hip_rom_r_deg"] > 25
    assert values["replay_local_certified"] == 1.0
    assert 0.05 < values["replay_local_median_deg"] < 3.0 and values["replay_local_max_deg"] < 6.0
    assert np.asarray(series[(rows[0].case_id, "replay_local_deg")]).shape == (25,)
    signals = next(v for k, v in series.items() if k[1] == "signals")
    assert np.asarray(signals).shape == (10, 25)
    with ResultsStore(tmp_path / "r.sqlite") as store:
        run = store.begin_run("nightly", git_commit=None, machine={}, versions={})
        for r in rows:
            r.kind = study_kind(study)
        store.add_case(run, rows, series)
        for r in sens:
            r.kind = study_kind(study)
        store.add_case(run, sens, {})
        html = render_report(store, run)
    sec = html[html.index("id='gait'"):]
    assert "Sensitivity of the optimal cost to the walking speed" in sec
    assert sec.count("2.04 = 0.49 + 1.55") == 1 and "Fig. 6 analogue" in sec and "<img" in sec
    assert "Dynamic consistency" in sec


def test_every_start_of_the_gait_study_is_a_guess_of_the_problems_size():
    """The study's starts (the data, standing, zeros, seeded random) and the prosthesis's hot
    start from an able-bodied trajectory: each the problem's size, finite, the standing one
    with its contact equations met, the random ones reproducible and distinct."""
    from mskbench.bench.studies.gait import _start_guess, _without_ankle_muscles
    from mskbench.formulations.forms.builders import build_implicit
    from mskbench.formulations.ocp import gait_tracking as G

    able, pro = G.tracking_problem(), G.tracking_problem(prosthesis=True)
    for start in ("data", "stored", "standing", "zeros", "random1", "random2"):
        g = _start_guess(able, start)
        x, u = g.states_at(np.linspace(0, able.tf, 7)), g.controls_at(np.linspace(0, able.tf, 7))
        assert x.shape == (66, 7) and u.shape == (16, 7) and np.all(np.isfinite(x)), start
    assert np.allclose(_start_guess(able, "random1").x, _start_guess(able, "random1").x)
    assert not np.allclose(_start_guess(able, "random1").x, _start_guess(able, "random2").x)
    model = able.metadata["model"]
    stand = G.standing_state(model)
    r = build_implicit(model).residual_value(stand, np.zeros(66), np.full(16, 0.01))
    assert np.max(np.abs(r[model.contact_slice])) < 1e-6   # each point carries BW/4, consistently
    with pytest.raises(ValueError, match="unknown start"):
        _start_guess(able, "sideways")

    class Half:  # an able-bodied "solution": the data guess on the nodes
        tx, X, U = G.data_guess(able, np.linspace(0, able.tf, 11))
        tu = tx

    guess = _without_ankle_muscles(able, pro, Half)
    assert guess.x.shape == (60, 21) and guess.u.shape == (13, 21)
    assert guess.t[-1] == pytest.approx(2 * able.tf)
    # the second half is the first one mirrored and moved forward by v T/2
    names = list(pro.state_names)
    k_r, k_l = names.index("q_hip_flexion_r"), names.index("q_hip_flexion_l")
    assert guess.x[k_r, 10:].tolist() == pytest.approx(guess.x[k_l, 0:11].tolist())


def test_the_stored_solution_still_solves_its_problem():
    """The shipped hot start (gait_tracking.STORED_SOLUTION) is a solution of today's problem:
    on its own mesh (backward Euler, 25 intervals) it meets the constraints to IPOPT's
    acceptable level and its objective is the one stored, so a change to the model or the
    problem that leaves it stale fails here (write it again with write_stored_solution())."""
    from mskbench.formulations.collocation import transcribe
    from mskbench.formulations.ocp import gait_tracking as G

    ocp, d = G.tracking_problem(), G.stored_solution()
    assert d["state_names"] == list(ocp.state_names) and d["control_names"] == list(ocp.control_names)
    tr = transcribe(ocp, d["scheme"], d["n_intervals"])
    h = ocp.tf / d["n_intervals"]
    assert np.allclose(d["tx"], h * np.arange(d["n_intervals"] + 1)) and np.allclose(d["tu"], d["tx"][1:])
    w = tr.pack({"X": d["X"], "U": d["U"], "XD": np.diff(d["X"], axis=1) / h})   # backward Euler's slopes
    f, g = (np.asarray(v).ravel() for v in ca.Function("fg", [tr.nlp["x"]], [tr.nlp["f"], tr.nlp["g"]])(w))
    violation = np.maximum(np.maximum(tr.lbg - g, g - tr.ubg), 0)
    assert np.max(violation) < 1e-6 and np.all(w >= tr.lbw - 1e-9) and np.all(w <= tr.ubw + 1e-9)
    assert f[0] == pytest.approx(d["objective"], rel=1e-8)


def test_the_stored_start_stretches_onto_another_window_and_the_full_cycle(tmp_path):
    """The stored half cycle as a guess: on another duration and speed its times and forward
    translation scale; for the prosthesis's full cycle the second half is its mirror image; a
    broken file is refused naming it."""
    from mskbench.formulations.ocp import gait_tracking as G

    d = G.stored_solution()
    able = G.tracking_problem(duration=2.0, speed=1.0)
    g = G.stored_guess(able)
    k = list(able.state_names).index("q_pelvis_tx")
    assert g.t[-1] == pytest.approx(1.0) and g.tf == pytest.approx(1.0)
    assert g.x[k, -1] == pytest.approx(d["X"][k, -1] * (1.0 * 1.0) / (d["speed_m_s"] * d["tx"][-1]))
    pro = G.tracking_problem(prosthesis=True)
    gp = G.stored_guess(pro)
    assert gp.x.shape[0] == pro.n_states and gp.u.shape[0] == pro.n_controls
    assert gp.t[-1] == pytest.approx(pro.tf)
    names = list(pro.state_names)
    r, left = names.index("q_knee_angle_r"), names.index("q_knee_angle_l")
    half = gp.t.size // 2
    assert gp.x[r, half:].tolist() == pytest.approx(gp.x[left, :half + 1].tolist())
    bad = tmp_path / "stored.json"
    bad.write_text('{"tx": [0, 1]}')
    with pytest.raises(ValueError, match="stored.json: not a stored gait2d solution"):
        G.stored_guess(able, bad)


def test_the_quick_suite_solves_gait_from_a_hot_and_a_standing_start():
    """The quick suite's small gait version (issue 40): paper 000's able-bodied problem at 10
    intervals, backward Euler, from the stored 25-interval solution and from standing, exact
    Hessian, at most 150 iterations; no replay (79 s at this mesh, measured)."""
    from mskbench.bench.harness.suites import quick
    from mskbench.bench.studies import GaitTrackingStudy

    (st,) = [s for s in quick() if isinstance(s, GaitTrackingStudy)]
    assert st.meshes == (10,) and st.starts == ("stored", "standing") and st.scenarios == ("able_bodied",)
    assert st.ipopt_options["hessian_approximation"] == "exact" and st.ipopt_options["max_iter"] == 150
    assert st.replays == () and st.n_cases == 2 and st.repeats == 3
    with pytest.raises(ValueError, match="starts \\['sideways'\\] unknown"):
        GaitTrackingStudy(starts=("sideways",))
    with pytest.raises(ValueError, match="ipopt must be IPOPT options"):
        GaitTrackingStudy(ipopt=[1, 2])


def test_mesh_convergence_compares_each_coarser_solve_with_the_finest(tmp_path):
    """The mesh-convergence cases: a coarse trajectory against a fine one carrying a known
    offset (1 deg on the right knee, 2 mm on the pelvis height) gives exactly that offset,
    RMS the offset's share; the study's cases carry the objectives and render as the report's
    mesh table."""
    from types import SimpleNamespace

    from mskbench.bench.harness.executor import study_kind
    from mskbench.bench.results.store import ResultsStore
    from mskbench.bench.studies import GaitTrackingStudy
    from mskbench.bench.studies.gait import mesh_difference
    from mskbench.formulations.ocp import gait_tracking as G
    from mskbench.reports import render_report

    ocp = G.tracking_problem()
    model = ocp.metadata["model"]

    def traj(n, knee=0.0, height=0.0):
        t = np.linspace(0, ocp.tf, n + 1)
        X = np.vstack([np.sin((i + 1) * t / ocp.tf) for i in range(model.n_states)])
        X[model.state_names.index("q_knee_angle_r")] += knee
        X[model.state_names.index("q_pelvis_ty")] += height
        return SimpleNamespace(tx=t, X=X, objective=2.0 + 1.0 / n, success=True)

    coarse, fine = traj(10), traj(400, knee=np.radians(1.0), height=0.002)
    d = mesh_difference(model, coarse, fine)
    assert d["trajectory_difference_deg"] == pytest.approx(1.0, abs=1e-3)
    assert d["trajectory_rms_deg"] == pytest.approx(1.0 / np.sqrt(7), abs=1e-3)   # one of 7 rotations
    assert d["trajectory_difference_mm"] == pytest.approx(2.0, abs=1e-3)
    assert mesh_difference(model, fine, fine)["trajectory_difference_deg"] == 0.0

    study = GaitTrackingStudy(scenarios=("able_bodied",), meshes=(10, 400), starts=("data",))
    assert study.n_cases == 3
    batches = list(study._mesh_convergence("backward_euler", "implicit",
                                           {("able_bodied", "data"): (ocp, {10: coarse, 400: fine})}, print))
    assert len(batches) == 1
    rows, _ = batches[0]
    values = {r.metric: r.value for r in rows}
    assert rows[0].case_id.endswith("mesh_convergence/able_bodied/data/N=10")
    assert values["objective_difference"] == pytest.approx((2.1 - 2.0025) / 2.0025)
    assert values["trajectory_difference_deg"] == pytest.approx(1.0, abs=1e-3)
    with ResultsStore(tmp_path / "r.sqlite") as store:
        run = store.begin_run("nightly", git_commit=None, machine={}, versions={})
        for r in rows:
            r.kind = study_kind(study)
        store.add_case(run, rows, {})
        html = render_report(store, run)
    sec = html[html.index("id='gait'"):]
    assert "Mesh convergence" in sec and "+4.9" in sec


# -- the MuJoCo form -------------------------------------------------------------------------
def _grounded_point(problem, rng):
    """A random state (:func:`random_point`) with every contact point above the ground (the
    explicit form's contact has no value below it) and excitations."""
    x, _, u = random_point(problem, rng)
    c = problem.contact_slice
    xc = x[c].reshape(4, 4)
    xc[:, 1] = 10 ** rng.uniform(-8, -1, 4)
    x[c] = xc.ravel()
    return x, u


def test_matched_mujoco_form_moves_as_the_explicit_form(backend="vm"):
    """MuJoCo's own multibody dynamics (its CRBA and RNE on the generated MJCF) with our
    muscles and contact through the callbacks: at random states its joint accelerations and
    actuator-state derivatives (muscles and contact states) equal the explicit form's
    (recursive Newton-Euler on our tree) to 1e-9 relative. (The compiled callbacks are the
    same C for every problem, checked on the kick in test_mujoco_form.py.)"""
    import mujoco
    from mskbench.formulations import cached_form, get_problem

    problem = get_problem("gait2d")
    fe, fm = cached_form("gait2d", "explicit"), cached_form("gait2d", "mujoco", "matched")
    assert fm.model.na == problem.n_states - 2 * problem.n_dof and fm.model.ngeom == 0
    fm.install(backend)
    try:
        rng = np.random.default_rng(11)
        worst = 0.0
        for _ in range(6):
            x, u = _grounded_point(problem, rng)
            fm.set_state(x)
            fm.set_excitation(u)
            mujoco.mj_forward(fm.model, fm.data)
            xdot = np.asarray(fe.state_derivative(x, u)).ravel()
            mine = np.concatenate([fm.data.qacc, fm.data.act_dot])
            worst = max(worst, _relative(mine, xdot[problem.n_dof:]))
    finally:
        fm.uninstall()
    print(f"matched ({backend}): largest relative difference {worst:.2e}")
    assert worst <= 1e-9


def test_native_mujoco_form_has_floor_contact_at_the_contact_points():
    """The native variant: a floor plane and one sphere per contact point, its centre the
    radius above the point in the foot frame (the lowest point at the contact point when the
    foot is flat), at every posture; MuJoCo's muscles on exact fixed tendons of the sheet's
    moment arms. The landing from 5 mm runs through touchdown in MuJoCo's own contact, the
    toes first as in the reference's contact (t = 8 ms there)."""
    import mujoco
    from mskbench.formulations import cached_form, get_problem
    from mskbench.formulations.mujoco.builtin import CONTACT_RADIUS

    problem = get_problem("gait2d")
    f = cached_form("gait2d", "mujoco", "native")
    assert all(fit["kind"].startswith("fixed (exact") for fit in f.path_fit.values())
    assert any("MuJoCo's own" in n for n in f.model_notes)
    q = ca.SX.sym("q", problem.n_dof)
    Rs, ps = problem.skeleton.poses(q)
    centre = ca.Function("c", [q], [ca.horzcat(*[ps[p.body][:2] + Rs[p.body][:2, :2] @ ca.DM([p.x, p.y + CONTACT_RADIUS])
                                                 for p in problem.contact.points])])
    rng = np.random.default_rng(5)
    lo, hi = np.array(problem.coordinate_bounds).T
    for _ in range(5):
        qq = rng.uniform(lo, hi)
        f.data.qpos[:] = qq
        mujoco.mj_kinematics(f.model, f.data)
        ids = [mujoco.mj_name2id(f.model, mujoco.mjtObj.mjOBJ_GEOM, p.name) for p in problem.contact.points]
        np.testing.assert_allclose(f.data.geom_xpos[ids][:, :2], np.asarray(centre(qq)).T, atol=1e-12)
    sc = problem.scenario("landing")
    f.install("vm")
    try:
        f.set_state(np.array(sc.initial_state))
        f.set_excitation(sc.excitation(0.0))
        f.model.opt.timestep = 1e-4
        first = None
        for k in range(300):
            mujoco.mj_step(f.model, f.data)
            if f.data.ncon and first is None:
                first = (k + 1) * 1e-4, {mujoco.mj_id2name(f.model, mujoco.mjtObj.mjOBJ_GEOM, f.data.contact[i].geom2)
                                         for i in range(f.data.ncon)}
    finally:
        f.uninstall()
    print("native touchdown", first)
    assert first is not None and 0.004 < first[0] < 0.012 and first[1] <= {"Rtoe", "Ltoe"}
    assert np.all(np.isfinite(f.data.qpos)) and not f.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number


def test_matched_mujoco_form_reproduces_the_reference_until_touchdown():
    """The landing's flight (its first 7 ms; the toes touch down at 8 ms): MuJoCo's RK4 at
    10 us on the certified reference to 1e-6 deg, its Euler first-order (every MuJoCo
    integrator advances actuator states, here the contact states too, by explicit Euler).
    Past touchdown the contact is stiff far beyond any explicit step (the normal force
    lambda / (400 y) holds the toe nanometres above the ground): a recorded
    ``not_converged`` at t = 8 ms, not a crash."""
    from dataclasses import replace

    from mskbench.bench.methods import simulate
    from mskbench.bench.sweeps import angle_errors_deg
    from mskbench.formulations import cached_form, get_problem
    from mskbench.reference import certified_reference

    problem = get_problem("gait2d")
    flight = replace(problem.scenario("landing"), duration=0.007)
    ref = certified_reference(flight, explicit=cached_form("gait2d", "explicit"),
                              implicit=cached_form("gait2d", "implicit"))
    assert ref.certified, ref.message
    fm = cached_form("gait2d", "mujoco", "matched")
    rk4 = simulate(fm, "mujoco_rk4", flight, 1e-5, backend="vm")  # (compiling the callbacks: 8 s)
    assert rk4.status == "ok" and angle_errors_deg(rk4, ref)[0] < 1e-6
    errs = [angle_errors_deg(simulate(fm, "mujoco_euler", flight, h, backend="vm"), ref)[0] for h in (1e-4, 1e-5)]
    assert 8 < errs[0] / errs[1] < 12, errs
    landed = simulate(fm, "mujoco_euler", replace(flight, duration=0.02), 1e-5, backend="vm")
    assert landed.status == "not_converged" and 0.0075 < landed.t[-1] < 0.0095, (landed.status, landed.message)
