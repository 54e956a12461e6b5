/* A CasADi-generated function as the compiled step loops and MuJoCo callbacks call it.
 *
 * CasADi's code generator emits, for a Function f,
 *     int f(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem)
 * (casadi_real = double, casadi_int = long long). An msk_kernel bundles that entry point
 * with its work arrays (allocated by Python, formulations/kernels.py, with the sizes the
 * generated f_work() reports). Excitation schedules are evaluated exactly as
 * formulations.scenario.ExcitationSchedule.__call__ does, so compiled and interpreted runs
 * see the same controls bit for bit.
 */
#ifndef MSK_KERNEL_H
#define MSK_KERNEL_H

typedef long long msk_int;
typedef int (*msk_kernel_fn)(const double** arg, double** res, msk_int* iw, double* w, int mem);

typedef struct {
    msk_kernel_fn fn;
    const double** arg;  /* sz_arg pointers */
    double** res;        /* sz_res pointers */
    msk_int* iw;         /* sz_iw */
    double* w;           /* sz_w */
} msk_kernel;

/* A piecewise-linear excitation schedule: n_breaks times, values row-major (n_breaks x m). */
typedef struct {
    int n_breaks, m;
    const double* times;
    const double* values;
} msk_schedule;

static inline int msk_call(const msk_kernel* k, const double** in, int n_in, double** out, int n_out) {
    for (int i = 0; i < n_in; i++) k->arg[i] = in[i];
    for (int i = 0; i < n_out; i++) k->res[i] = out[i];
    return k->fn(k->arg, k->res, k->iw, k->w, 0);
}

/* u(t): held before the first and after the last breakpoint, linear in between
 * (the same operations as ExcitationSchedule.__call__). */
static inline void msk_excitation(const msk_schedule* s, double t, double* u) {
    const double* tt = s->times;
    const double* v = s->values;
    int nb = s->n_breaks, m = s->m;
    if (t <= tt[0]) {
        for (int i = 0; i < m; i++) u[i] = v[i];
        return;
    }
    if (t >= tt[nb - 1]) {
        for (int i = 0; i < m; i++) u[i] = v[(nb - 1) * m + i];
        return;
    }
    int k = 0;
    while (k + 1 < nb && tt[k + 1] <= t) k++;  /* searchsorted(tt, t, side="right") - 1 */
    double w = (t - tt[k]) / (tt[k + 1] - tt[k]);
    for (int i = 0; i < m; i++) u[i] = v[k * m + i] + w * (v[(k + 1) * m + i] - v[k * m + i]);
}

#endif
