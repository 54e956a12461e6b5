/* The compiled calibration workload (bench/sweeps/calibration.py): the kind of work a
 * compiled step loop does, fixed. Per call: `steps` steps of a small stiff-ish nonlinear
 * ODE (16 states: exp, tanh and divisions as in the muscle models), each with one dense
 * 16x16 LU factorisation and solve (as an implicit method's Newton step), and `hops` hops
 * of a pointer chase through `chase` (a random cycle over a 2 MB buffer, held in the
 * caches: its speed falls when another process evicts them, as a memory-bound job beside
 * a run does). Returns a value that depends on every
 * step, so that nothing is optimised away. */
#include <math.h>
#include <stddef.h>
#include <stdint.h>

#define N 16

static void rhs(const double *x, double *f) {
    for (int i = 0; i < N; i++) {
        double xm = x[(i + N - 1) % N], xp = x[(i + 1) % N];
        f[i] = -x[i] + tanh(xp - xm) + 0.1 * exp(-x[i] * x[i]) / (1.0 + xm * xm);
    }
}

static void lu_solve(double *A, double *b) {
    int piv[N];
    for (int k = 0; k < N; k++) {
        int p = k;
        for (int i = k + 1; i < N; i++)
            if (fabs(A[i * N + k]) > fabs(A[p * N + k])) p = i;
        piv[k] = p;
        if (p != k) {
            for (int j = 0; j < N; j++) { double t = A[k * N + j]; A[k * N + j] = A[p * N + j]; A[p * N + j] = t; }
            double t = b[k]; b[k] = b[p]; b[p] = t;
        }
        for (int i = k + 1; i < N; i++) {
            double l = A[i * N + k] / A[k * N + k];
            for (int j = k; j < N; j++) A[i * N + j] -= l * A[k * N + j];
            b[i] -= l * b[k];
        }
    }
    for (int i = N - 1; i >= 0; i--) {
        double s = b[i];
        for (int j = i + 1; j < N; j++) s -= A[i * N + j] * b[j];
        b[i] = s / A[i * N + i];
    }
    (void)piv;
}

double msk_calibration(int steps, const int64_t *chase, int hops) {
    double x[N], f[N], A[N * N], acc = 0.0;
    const double h = 0.01;
    for (int i = 0; i < N; i++) x[i] = 0.1 * (i + 1);
    for (int s = 0; s < steps; s++) {
        rhs(x, f);
        for (int i = 0; i < N; i++)
            for (int j = 0; j < N; j++)
                A[i * N + j] = (i == j ? 1.0 + h : 0.0) - h * 0.1 * cos(x[i] - x[j]) / (1.0 + i + j);
        lu_solve(A, f);
        for (int i = 0; i < N; i++) x[i] += h * f[i];
        acc += x[s % N];
    }
    int64_t at = 0;
    for (int k = 0; k < hops; k++) at = chase[at];
    return acc + (double)at;
}
