/* Step loops of the compiled backend (bench/methods/compiled.py).
 *
 * One function, msk_run, advances a simulation by a block of fixed steps without
 * returning to Python. It implements the three method families of bench/methods as
 * tableau-driven code, with exactly the operations of their Python (VM) implementations:
 *
 *   family 1, explicit Runge-Kutta (explicit.py):  X_i = x + h sum_j a_ij k_j,
 *       k_i = F(X_i, u(t + c_i h)),  x+ = x + h sum_i b_i k_i;
 *   family 2, DIRK with Newton on the implicit form (dirk.py): for each stage the
 *       stage derivative K_i solves f(X_i, K_i, u_i) = 0, X_i = x + h sum_j a_ij K_j,
 *       by Newton with the iteration matrix h a_ii df/dx + df/dxdot (from the jacobians
 *       kernel, assembled here); x+ = x + h sum b_i K_i;
 *   family 3, Rosenbrock on the index-1 DAE embedding (rosenbrock.py), one LU of
 *       h gamma df/dx + df/dxdot per step.
 *
 * The model's functions are CasADi-generated kernels (formulations/kernels.py) called
 * through msk_kernel. Iteration matrices are assembled as non-zeros in their own pattern
 * and factorised by one of two linear solvers (msk_linsol): dense LU, LAPACK's
 * dgetrf/dgetrs, the very routines scipy's lu_factor/lu_solve call (function pointers from
 * scipy.linalg.cython_lapack); or sparse QR, CasADi's Householder QR with a fill-reducing
 * column order, whose code CasADi generates into the form's kernel library (its symbolic
 * analysis, Sparsity.qr_sparse, is passed in); or block elimination (schur_factor, the
 * steps of bench/methods/schur.py: muscle blocks, then the coordinates' diagonal, then
 * LAPACK's LU of the n_dof x n_dof system in the velocities). Outcomes are return codes, never aborts:
 *   0 ok, 1 unstable (non-finite or |x| > limit), 2 Newton did not converge,
 *   3 singular iteration matrix, 4 an inner solve of the rhs (fiber velocity) did not converge.
 * Counters (per kernel kind) accumulate into counters[]: see COUNTER_* below and
 * bench/methods/base.py's StepCounters, which has the same order.
 */
#include <math.h>
#include <string.h>
#include <time.h>

#include "msk_kernel.h"

typedef void (*dgetrf_fn)(int* m, int* n, double* a, int* lda, int* ipiv, int* info);
typedef void (*dgetrs_fn)(char* trans, int* n, int* nrhs, double* a, int* lda, int* ipiv,
                          double* b, int* ldb, int* info);

enum { KERNEL_RHS, KERNEL_JACOBIANS, KERNEL_RESIDUAL, N_KERNELS };
enum { COUNTER_RHS, COUNTER_JACOBIANS, COUNTER_RESIDUAL, COUNTER_FACTOR, COUNTER_SOLVE,
       COUNTER_NEWTON_ITERATIONS, N_COUNTERS };
enum { ST_OK = 0, ST_UNSTABLE = 1, ST_NEWTON = 2, ST_SINGULAR = 3, ST_INNER = 4 };
enum { FAMILY_ERK = 1, FAMILY_DIRK = 2, FAMILY_ROSENBROCK = 3 };

typedef struct {  /* CasADi's compressed-column pattern of a matrix output */
    int nrow, ncol;
    const msk_int* colind;  /* ncol + 1 */
    const msk_int* row;     /* nnz */
    const msk_int* dense;   /* nnz: position of each non-zero in the column-major dense matrix */
} msk_sparsity;

typedef void (*qr_fn)(const msk_int* sp_a, const double* nz_a, double* x, const msk_int* sp_v,
                      double* nz_v, const msk_int* sp_r, double* nz_r, double* beta,
                      const msk_int* prinv, const msk_int* pc);
typedef void (*qr_solve_fn)(double* x, msk_int nrhs, msk_int tr, const msk_int* sp_v,
                            const double* v, const msk_int* sp_r, const double* r,
                            const double* beta, const msk_int* prinv, const msk_int* pc,
                            double* w);

enum { LINSOL_DENSE = 0, LINSOL_SPARSE = 1, LINSOL_SCHUR = 2 };

/* Block elimination (bench/methods/schur.py's SchurStructure): positions (pos) index the
 * non-zeros of G; columns of H are [q, v]; per-block lists are CSR-like (ptr[k]..ptr[k+1]). */
typedef struct {
    int n_dof, n_blocks, n_qv, n_h;
    const int* blk_start;               /* n_blocks + 1: first state of each block (absolute) */
    const int* D_pos;                   /* n_dof */
    const int *qv_row, *qv_col, *qv_pos;     /* n_qv */
    const int *h_row, *h_col, *h_pos;        /* n_h */
    const int *ss_ptr, *ss_r, *ss_c, *ss_pos;
    const int *sx_ptr, *sx_r, *sx_ci, *sx_pos;  /* sx_ci: index among the block's columns */
    const int *tc_ptr, *tc_col;         /* each block's columns of [q, v] */
    const int *vs_ptr, *vs_r, *vs_c, *vs_pos;
    const int *bk_off, *t_off;          /* offsets of each block's LU and T */
    double *H, *S, *Bk, *T, *vs_val, *qv_val, *D, *tmp;
    int *Bpiv, *Spiv;
} msk_schur;

typedef struct {
    int kind;                   /* LINSOL_DENSE, LINSOL_SPARSE or LINSOL_SCHUR */
    double* lu;                 /* dense: n x n factors */
    qr_fn qr;                   /* sparse: CasADi's generated QR ... */
    qr_solve_fn qr_solve;
    const msk_int *sp_G, *sp_v, *sp_r, *prinv, *pc;  /* compressed patterns, analysis */
    double *v, *r, *beta, *w;   /* Householder vectors, R, betas, work (extended rows) */
    msk_schur* schur;           /* schur: structure and storage */
} msk_linsol;

typedef struct {
    int n, m;
    msk_kernel kernels[N_KERNELS];
    msk_sparsity G, A, B, C;   /* iteration matrix (union of A's and B's patterns); jacobians'
                                  df/dx, df/dxdot, df/du */
    const msk_int* A_to_G;     /* position of each non-zero of A (of B) among G's */
    const msk_int* B_to_G;
    msk_schedule schedule;
    dgetrf_fn dgetrf;
    dgetrs_fn dgetrs;
    msk_linsol linsol;
    double divergence_limit;
    double* work;              /* msk_work_size(n, m, stages) doubles */
    int* ipiv;                 /* n */
} msk_problem;

typedef struct {
    int family, stages;
    const double* a;        /* stages x stages, row-major */
    const double* b;        /* weights (Rosenbrock: m_i) */
    const double* c;        /* nodes (Rosenbrock: alpha_i) */
    const double* cr;       /* Rosenbrock c_ij, row-major */
    const double* gamma_i;  /* Rosenbrock gamma_i */
    double gamma;
    int interpolate_controls;  /* DIRK: u_i = (1 - c_i) u(t) + c_i u(t + h) */
    int max_newton;
    double newton_tol;
    double linearize_at;    /* one-stage Rosenbrock: f and Jacobians at u(t + c h), no F_t
                             * term, c this fraction; < 0: at u(t) with the F_t term */
} msk_method;

/* Doubles of workspace msk_run and msk_time_kernel need, with nnz = nnz(G) + nnz(A) +
 * nnz(B) + nnz(C) <= 3 n^2 + n m: the largest of ERK s n + n + m, DIRK s n + 4 n + nnz + 3 m,
 * Rosenbrock 2 s n + 7 n + nnz + 4 m, timing 2 n + nnz; plus the new state (n). */
long msk_work_size(int n, int m, int stages, long nnz) {
    return (long)(2 * stages + 10) * n + nnz + 6L * m;
}

static int finite_and_bounded(const double* x, int n, double limit) {
    for (int i = 0; i < n; i++)
        if (!isfinite(x[i]) || fabs(x[i]) > limit) return 0;
    return 1;
}

static void scatter(const msk_sparsity* s, const double* nz, double alpha, double* dense) {
    const msk_int nnz = s->colind[s->ncol];
    for (msk_int k = 0; k < nnz; k++) dense[s->dense[k]] += alpha * nz[k];
}

static void sparse_matvec(const msk_sparsity* s, const double* nz, const double* v, double* out) {
    for (int i = 0; i < s->nrow; i++) out[i] = 0.0;
    for (int j = 0; j < s->ncol; j++)
        for (msk_int k = s->colind[j]; k < s->colind[j + 1]; k++)
            out[s->row[k]] += nz[k] * v[j];
}

/* LU with partial pivoting of a small b x b column-major matrix; 0 if singular. */
static int small_lu(double* a, int b, int* piv) {
    for (int k = 0; k < b; k++) {
        int p = k;
        for (int i = k + 1; i < b; i++)
            if (fabs(a[k * b + i]) > fabs(a[k * b + p])) p = i;
        piv[k] = p;
        if (a[k * b + p] == 0.0 || !isfinite(a[k * b + p])) return 0;
        if (p != k)
            for (int j = 0; j < b; j++) {
                double t = a[j * b + k]; a[j * b + k] = a[j * b + p]; a[j * b + p] = t;
            }
        for (int i = k + 1; i < b; i++) {
            a[k * b + i] /= a[k * b + k];
            for (int j = k + 1; j < b; j++) a[j * b + i] -= a[k * b + i] * a[j * b + k];
        }
    }
    return 1;
}

static void small_solve(const double* a, int b, const int* piv, double* x) {
    for (int k = 0; k < b; k++) {
        int p = piv[k];
        if (p != k) { double t = x[k]; x[k] = x[p]; x[p] = t; }
        for (int i = k + 1; i < b; i++) x[i] -= a[k * b + i] * x[k];
    }
    for (int k = b - 1; k >= 0; k--) {
        x[k] /= a[k * b + k];
        for (int i = 0; i < k; i++) x[i] -= a[k * b + i] * x[k];
    }
}

/* Block elimination of G (see bench/methods/schur.py); 0 if a pivot is zero or not finite. */
static int schur_factor(const msk_problem* P, const msk_schur* Z, const double* Gnz) {
    int n = Z->n_dof, info = 0;
    memset(Z->H, 0, sizeof(double) * n * 2 * n);
    for (int k = 0; k < Z->n_h; k++) Z->H[Z->h_col[k] * n + Z->h_row[k]] += Gnz[Z->h_pos[k]];
    for (int k = 0; k < Z->n_blocks; k++) {
        int b = Z->blk_start[k + 1] - Z->blk_start[k];
        int m = Z->tc_ptr[k + 1] - Z->tc_ptr[k];
        double* Bk = Z->Bk + Z->bk_off[k];
        double* T = Z->T + Z->t_off[k];
        int* piv = Z->Bpiv + (Z->blk_start[k] - Z->blk_start[0]);
        memset(Bk, 0, sizeof(double) * b * b);
        for (int e = Z->ss_ptr[k]; e < Z->ss_ptr[k + 1]; e++) Bk[Z->ss_c[e] * b + Z->ss_r[e]] += Gnz[Z->ss_pos[e]];
        if (!small_lu(Bk, b, piv)) return 0;
        memset(T, 0, sizeof(double) * b * m);
        for (int e = Z->sx_ptr[k]; e < Z->sx_ptr[k + 1]; e++) T[Z->sx_ci[e] * b + Z->sx_r[e]] += Gnz[Z->sx_pos[e]];
        for (int c = 0; c < m; c++) small_solve(Bk, b, piv, T + c * b);   /* T = G_ss^-1 G_s[q,v] */
        const int* cols = Z->tc_col + Z->tc_ptr[k];
        for (int e = Z->vs_ptr[k]; e < Z->vs_ptr[k + 1]; e++) {       /* H -= G_vs T */
            double g = Z->vs_val[e] = Gnz[Z->vs_pos[e]];
            int r = Z->vs_r[e], l = Z->vs_c[e];
            for (int c = 0; c < m; c++) Z->H[cols[c] * n + r] -= g * T[c * b + l];
        }
    }
    for (int i = 0; i < n; i++) {
        Z->D[i] = Gnz[Z->D_pos[i]];
        if (Z->D[i] == 0.0 || !isfinite(Z->D[i])) return 0;
    }
    memcpy(Z->S, Z->H + n * n, sizeof(double) * n * n);              /* S = H_v - H_q D^-1 G_qv */
    for (int e = 0; e < Z->n_qv; e++) {
        double g = Z->qv_val[e] = Gnz[Z->qv_pos[e]];
        const double* hq = Z->H + Z->qv_row[e] * n;
        double* sc = Z->S + Z->qv_col[e] * n;
        double f = g / Z->D[Z->qv_row[e]];
        for (int r = 0; r < n; r++) sc[r] -= hq[r] * f;
    }
    if (n > 0) P->dgetrf(&n, &n, Z->S, &n, Z->Spiv, &info);
    if (info != 0) return 0;
    for (int i = 0; i < n; i++)
        if (!isfinite(Z->S[i * n + i])) return 0;
    return 1;
}

static void schur_solve(const msk_problem* P, const msk_schur* Z, double* x) {
    int n = Z->n_dof, one = 1, info = 0;
    char trans = 'N';
    double* r = Z->tmp;
    memcpy(r, x + n, sizeof(double) * n);
    for (int k = 0; k < Z->n_blocks; k++) {
        int s0 = Z->blk_start[k], b = Z->blk_start[k + 1] - s0;
        small_solve(Z->Bk + Z->bk_off[k], b, Z->Bpiv + (s0 - Z->blk_start[0]), x + s0);   /* w */
        for (int e = Z->vs_ptr[k]; e < Z->vs_ptr[k + 1]; e++) r[Z->vs_r[e]] -= Z->vs_val[e] * x[s0 + Z->vs_c[e]];
    }
    for (int i = 0; i < n; i++) {
        double t = x[i] / Z->D[i];
        const double* hq = Z->H + i * n;
        for (int j = 0; j < n; j++) r[j] -= hq[j] * t;
    }
    if (n > 0) P->dgetrs(&trans, &n, &one, Z->S, &n, Z->Spiv, r, &n, &info);
    memcpy(x + n, r, sizeof(double) * n);
    for (int e = 0; e < Z->n_qv; e++) x[Z->qv_row[e]] -= Z->qv_val[e] * r[Z->qv_col[e]];
    for (int i = 0; i < n; i++) x[i] /= Z->D[i];
    for (int k = 0; k < Z->n_blocks; k++) {
        int s0 = Z->blk_start[k], b = Z->blk_start[k + 1] - s0;
        const double* T = Z->T + Z->t_off[k];
        const int* cols = Z->tc_col + Z->tc_ptr[k];
        for (int c = 0; c < Z->tc_ptr[k + 1] - Z->tc_ptr[k]; c++) {
            double xc = x[cols[c]];
            for (int l = 0; l < b; l++) x[s0 + l] -= T[c * b + l] * xc;
        }
    }
}

/* Factorise the iteration matrix given by its non-zeros Gnz (pattern P->G); 0 if singular:
 * a zero or non-finite pivot (LU) or diagonal of R (QR), as newton.lu_factor in Python
 * (non-finite entries elsewhere reach the solution, and the step is then unstable). */
static int linsol_factor(const msk_problem* P, const double* Gnz, long long* counters) {
    const msk_linsol* L = &P->linsol;
    int n = P->n, info = 0;
    counters[COUNTER_FACTOR]++;
    if (L->kind == LINSOL_SCHUR) return schur_factor(P, L->schur, Gnz);
    if (L->kind == LINSOL_SPARSE) {
        const msk_int* r_colind = L->sp_r + 2;
        L->qr(L->sp_G, Gnz, L->w, L->sp_v, L->v, L->sp_r, L->r, L->beta, L->prinv, L->pc);
        for (int c = 0; c < n; c++) {
            double d = L->r[r_colind[c + 1] - 1];
            if (d == 0.0 || !isfinite(d)) return 0;
        }
        return 1;
    }
    memset(L->lu, 0, sizeof(double) * n * n);
    scatter(&P->G, Gnz, 1.0, L->lu);
    P->dgetrf(&n, &n, L->lu, &n, P->ipiv, &info);
    if (info != 0) return 0;
    for (int i = 0; i < n; i++)
        if (!isfinite(L->lu[i * n + i])) return 0;
    return 1;
}

/* b <- G^-1 b with the last factorisation. */
static void linsol_solve(const msk_problem* P, double* b, long long* counters) {
    const msk_linsol* L = &P->linsol;
    counters[COUNTER_SOLVE]++;
    if (L->kind == LINSOL_SCHUR) {
        schur_solve(P, L->schur, b);
        return;
    }
    if (L->kind == LINSOL_SPARSE) {
        L->qr_solve(b, 1, 0, L->sp_v, L->v, L->sp_r, L->r, L->beta, L->prinv, L->pc, L->w);
        return;
    }
    int n = P->n, one = 1, info = 0;
    char trans = 'N';
    P->dgetrs(&trans, &n, &one, L->lu, &n, P->ipiv, b, &n, &info);
}

/* G = c_x df/dx + df/dxdot in G's pattern (the operations of c_x * A + B in numpy). */
static void iteration_matrix(const msk_problem* P, double cx, const double* Anz, const double* Bnz,
                             double* Gnz) {
    msk_int nG = P->G.colind[P->G.ncol], nA = P->A.colind[P->A.ncol], nB = P->B.colind[P->B.ncol];
    for (msk_int k = 0; k < nG; k++) Gnz[k] = 0.0;
    for (msk_int k = 0; k < nA; k++) Gnz[P->A_to_G[k]] += cx * Anz[k];
    for (msk_int k = 0; k < nB; k++) Gnz[P->B_to_G[k]] += Bnz[k];
}

/* -- family 1: explicit Runge-Kutta --------------------------------------------------- */
static int erk_step(const msk_problem* P, const msk_method* M, double t, double h,
                    const double* x, double* xn, double* w, long long* counters) {
    int n = P->n, s = M->stages, inner_failed = 0;
    double* k = w;            /* s x n */
    double* X = k + s * n;    /* n */
    double* u = X + n;        /* m */
    double bad = 0.0;
    for (int i = 0; i < s; i++) {
        for (int e = 0; e < n; e++) {
            double acc = 0.0;
            for (int j = 0; j < i; j++)
                if (M->a[i * s + j] != 0.0) acc += M->a[i * s + j] * k[j * n + e];
            X[e] = x[e] + h * acc;
        }
        msk_excitation(&P->schedule, t + M->c[i] * h, u);
        const double* in[2] = {X, u};
        double* out[2] = {k + i * n, &bad};
        msk_call(&P->kernels[KERNEL_RHS], in, 2, out, 2);
        counters[COUNTER_RHS]++;
        if (bad != 0.0) inner_failed = 1;
    }
    for (int e = 0; e < n; e++) {
        double acc = 0.0;
        for (int i = 0; i < s; i++)
            if (M->b[i] != 0.0) acc += M->b[i] * k[i * n + e];
        xn[e] = x[e] + h * acc;
    }
    if (!finite_and_bounded(xn, n, P->divergence_limit)) return ST_UNSTABLE;
    return inner_failed ? ST_INNER : ST_OK;
}

/* -- family 2: DIRK with Newton --------------------------------------------------------- */
static int dirk_step(const msk_problem* P, const msk_method* M, double t, double h,
                     const double* x, double* xn, double* carry, double* w, long long* counters) {
    int n = P->n, m = P->m, s = M->stages;
    double* K = w;                /* s x n stage derivatives */
    double* base = K + s * n;     /* n */
    double* X = base + n;         /* n */
    double* f = X + n;            /* n */
    double* dK = f + n;           /* n */
    double* Gnz = dK + n;         /* nnz(G) */
    double* Anz = Gnz + P->G.colind[P->G.ncol];
    double* Bnz = Anz + P->A.colind[P->A.ncol];
    double* Cnz = Bnz + P->B.colind[P->B.ncol];
    double* u0 = Cnz + P->C.colind[P->C.ncol];  /* m */
    double* u1 = u0 + m;
    double* ui = u1 + m;
    msk_excitation(&P->schedule, t, u0);
    msk_excitation(&P->schedule, t + h, u1);
    for (int i = 0; i < s; i++) {
        double aii = M->a[i * s + i], ci = M->c[i];
        for (int e = 0; e < n; e++) {
            double acc = 0.0;
            for (int j = 0; j < i; j++)
                if (M->a[i * s + j] != 0.0) acc += M->a[i * s + j] * K[j * n + e];
            base[e] = x[e] + h * acc;
        }
        if (M->interpolate_controls)
            for (int q = 0; q < m; q++) ui[q] = (1.0 - ci) * u0[q] + ci * u1[q];
        else
            msk_excitation(&P->schedule, t + ci * h, ui);
        double* Ki = K + i * n;
        const double* guess = i == 0 ? carry : K + (i - 1) * n;
        memcpy(Ki, guess, sizeof(double) * n);
        double cx = h * aii, scale = aii != 0.0 ? h * aii : h;
        int converged = 0;
        for (int it = 1; it <= M->max_newton; it++) {
            for (int e = 0; e < n; e++) X[e] = base[e] + cx * Ki[e];
            const double* in[3] = {X, Ki, ui};
            double* out[4] = {f, Anz, Bnz, Cnz};
            msk_call(&P->kernels[KERNEL_JACOBIANS], in, 3, out, 4);
            counters[COUNTER_JACOBIANS]++;
            counters[COUNTER_NEWTON_ITERATIONS]++;
            iteration_matrix(P, cx, Anz, Bnz, Gnz);
            if (!linsol_factor(P, Gnz, counters)) return ST_SINGULAR;
            for (int e = 0; e < n; e++) dK[e] = -f[e];
            linsol_solve(P, dK, counters);
            double delta = 0.0;
            for (int e = 0; e < n; e++) {
                Ki[e] += dK[e];
                double xe = base[e] + cx * Ki[e];
                double d = fabs(scale * dK[e]) / (1.0 + fabs(xe));
                if (d > delta) delta = d;
            }
            if (!finite_and_bounded(Ki, n, INFINITY)) {
                for (int e = 0; e < n; e++) xn[e] = NAN;
                return ST_UNSTABLE;
            }
            if (delta < M->newton_tol) {
                converged = 1;
                break;
            }
        }
        if (!converged) return ST_NEWTON;
    }
    for (int e = 0; e < n; e++) {
        double acc = 0.0;
        for (int i = 0; i < s; i++)
            if (M->b[i] != 0.0) acc += M->b[i] * K[i * n + e];
        xn[e] = x[e] + h * acc;
    }
    memcpy(carry, K + (s - 1) * n, sizeof(double) * n);
    if (!finite_and_bounded(xn, n, P->divergence_limit)) return ST_UNSTABLE;
    return ST_OK;
}

/* -- family 3: Rosenbrock on the DAE embedding ---------------------------------------- */
static int rosenbrock_step(const msk_problem* P, const msk_method* M, double t, double h,
                           const double* x, double* xn, double* z, double* w, long long* counters) {
    int n = P->n, m = P->m, s = M->stages;
    double* Ux = w;             /* s x n */
    double* Uz = Ux + s * n;    /* s x n */
    double* f0 = Uz + s * n;
    double* Rx = f0 + n;
    double* Rz = Rx + n;
    double* xi = Rz + n;
    double* zi = xi + n;
    double* ht = zi + n;
    double* tmp = ht + n;
    double* Gnz = tmp + n;             /* G, A, B, C non-zeros */
    double* Anz = Gnz + P->G.colind[P->G.ncol];
    double* Bnz = Anz + P->A.colind[P->A.ncol];
    double* Cnz = Bnz + P->B.colind[P->B.ncol];
    double* u0 = Cnz + P->C.colind[P->C.ncol];
    double* u1 = u0 + m;
    double* ui = u1 + m;
    double* du = ui + m;
    int tangent = M->linearize_at < 0.0;  /* u0: where f and its Jacobians are taken */
    msk_excitation(&P->schedule, tangent ? t : t + M->linearize_at * h, u0);
    {
        const double* in[3] = {x, z, u0};
        double* out[4] = {f0, Anz, Bnz, Cnz};
        msk_call(&P->kernels[KERNEL_JACOBIANS], in, 3, out, 4);
        counters[COUNTER_JACOBIANS]++;
    }
    double hg = h * M->gamma;
    iteration_matrix(P, hg, Anz, Bnz, Gnz);
    if (!linsol_factor(P, Gnz, counters)) return ST_SINGULAR;
    if (tangent) {
        msk_excitation(&P->schedule, t + h, u1);
        for (int q = 0; q < m; q++) du[q] = u1[q] - u0[q];
        sparse_matvec(&P->C, Cnz, du, ht);
    } else {
        memset(ht, 0, sizeof(double) * n);
    }
    for (int i = 0; i < s; i++) {
        if (i == 0) {
            memcpy(Rx, z, sizeof(double) * n);
            memcpy(Rz, f0, sizeof(double) * n);
        } else {
            for (int e = 0; e < n; e++) {
                double ax = 0.0, az = 0.0, cx = 0.0;
                for (int j = 0; j < i; j++) {
                    ax += M->a[i * s + j] * Ux[j * n + e];
                    az += M->a[i * s + j] * Uz[j * n + e];
                    cx += M->cr[i * s + j] / h * Ux[j * n + e];
                }
                xi[e] = x[e] + ax;
                zi[e] = z[e] + az;
                Rx[e] = zi[e] + cx;
            }
            msk_excitation(&P->schedule, t + M->c[i] * h, ui);
            const double* in[3] = {xi, zi, ui};
            double* out[1] = {Rz};
            msk_call(&P->kernels[KERNEL_RESIDUAL], in, 3, out, 1);
            counters[COUNTER_RESIDUAL]++;
        }
        for (int e = 0; e < n; e++) Rz[e] = Rz[e] + M->gamma_i[i] * ht[e];
        sparse_matvec(&P->A, Anz, Rx, tmp);
        double* uz = Uz + i * n;
        for (int e = 0; e < n; e++) uz[e] = -(Rz[e] + hg * tmp[e]);
        linsol_solve(P, uz, counters);
        for (int e = 0; e < n; e++) Ux[i * n + e] = hg * (Rx[e] + uz[e]);
    }
    for (int e = 0; e < n; e++) {
        double ax = 0.0, az = 0.0;
        for (int i = 0; i < s; i++) {
            ax += M->b[i] * Ux[i * n + e];
            az += M->b[i] * Uz[i * n + e];
        }
        xn[e] = x[e] + ax;
        z[e] = z[e] + az;
    }
    if (!finite_and_bounded(xn, n, P->divergence_limit)) return ST_UNSTABLE;
    return ST_OK;
}

/* Advance from step k0 (t = k0 h) by up to n_steps steps of size h.
 * x (n) is the state at k0 and is left at the last good state; carry (n) is the method's
 * solver state (Rosenbrock: xdot; DIRK: the last stage derivative). Each good step's state
 * is written to x_out (row-major, n per step). Returns a status code; *done = good steps. */
int msk_run(const msk_problem* P, const msk_method* M, double h, long k0, long n_steps,
            double* x, double* carry, double* x_out, long long* counters, long* done) {
    int n = P->n, status = ST_OK;
    double* xn = P->work;
    double* w = xn + n;
    *done = 0;
    for (long j = 0; j < n_steps; j++) {
        long k = k0 + j + 1;
        double t = (double)(k - 1) * h;
        if (M->family == FAMILY_ERK)
            status = erk_step(P, M, t, h, x, xn, w, counters);
        else if (M->family == FAMILY_DIRK)
            status = dirk_step(P, M, t, h, x, xn, carry, w, counters);
        else
            status = rosenbrock_step(P, M, t, h, x, xn, carry, w, counters);
        if (status != ST_OK) return status;
        memcpy(x, xn, sizeof(double) * n);
        memcpy(x_out + j * n, xn, sizeof(double) * n);
        *done = j + 1;
    }
    return ST_OK;
}

static double cpu_now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

/* CPU seconds per call of one kernel kind, measured alone over `reps` calls at the point
 * (x, xdot, u) and iteration matrix c_x df/dx + df/dxdot: kind is a COUNTER_* code (rhs,
 * jacobians, residual, factor = linsol_factor of the iteration matrix there, solve = copy
 * + linsol_solve). c_xdot is not used (always 1). */
double msk_time_kernel(const msk_problem* P, int kind, const double* x, const double* xdot,
                       const double* u, double cx, double cxd, long reps) {
    int n = P->n;
    double* f = P->work;
    double* b = f + n;
    double* Gnz = b + n;
    double* out4 = Gnz + (P->G.colind ? P->G.colind[P->G.ncol] : 0);  /* the Jacobians' non-zeros */
    double bad = 0.0;
    long long scratch[N_COUNTERS] = {0};
    const double* in3[3] = {x, xdot, u};
    double* Anz = out4;
    double* Bnz = Anz + (P->A.colind ? P->A.colind[P->A.ncol] : 0);
    double* Cnz = Bnz + (P->B.colind ? P->B.colind[P->B.ncol] : 0);
    double* o4[4] = {f, Anz, Bnz, Cnz};
    (void)cxd;
    if (kind == COUNTER_FACTOR || kind == COUNTER_SOLVE) {
        msk_call(&P->kernels[KERNEL_JACOBIANS], in3, 3, o4, 4);
        iteration_matrix(P, cx, Anz, Bnz, Gnz);
        if (!linsol_factor(P, Gnz, scratch)) return NAN;
    }
    double start = cpu_now();
    for (long r = 0; r < reps; r++) {
        if (kind == COUNTER_RHS) {
            const double* in[2] = {x, u};
            double* out[2] = {f, &bad};
            msk_call(&P->kernels[KERNEL_RHS], in, 2, out, 2);
        } else if (kind == COUNTER_JACOBIANS) {
            msk_call(&P->kernels[KERNEL_JACOBIANS], in3, 3, o4, 4);
        } else if (kind == COUNTER_RESIDUAL) {
            double* out[1] = {f};
            msk_call(&P->kernels[KERNEL_RESIDUAL], in3, 3, out, 1);
        } else if (kind == COUNTER_FACTOR) {
            linsol_factor(P, Gnz, scratch);
        } else if (kind == COUNTER_SOLVE) {
            memcpy(b, f, sizeof(double) * n);
            linsol_solve(P, b, scratch);
        }
    }
    return (cpu_now() - start) / (double)reps;
}

/* CPU seconds per call of one kernel alone, inputs and outputs given (the roofline
 * measurement of bench/methods/roofline.py). */
double msk_time_function(const msk_kernel* k, const double** in, int n_in, double** out, int n_out,
                         long reps) {
    struct timespec a, b;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &a);
    for (long r = 0; r < reps; r++) msk_call(k, in, n_in, out, n_out);
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &b);
    return ((b.tv_sec - a.tv_sec) + 1e-9 * (b.tv_nsec - a.tv_nsec)) / (double)reps;
}
