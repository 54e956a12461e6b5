/* MuJoCo's integrators stepped in C (bench/methods/mujoco.py, compiled backend).
 *
 * Per step, as MuJoCoIntegrator does in Python: hold the excitation u(t) in ctrl over the
 * step, call mj_step, read divergence from MuJoCo's warnings (it resets the state rather
 * than producing NaNs), and copy the state's coordinates and rates (qpos and qvel at the
 * addresses qidx, vidx: every joint for a built-in problem, the independent coordinates
 * of an imported one) and act into the problem's state layout (states MuJoCo does not
 * have keep their previous values). Return codes as in driver.c:
 * 0 ok, 1 unstable, 4 an inner solve in our muscle callbacks did not converge.
 */
#include <math.h>
#include <string.h>
#include <time.h>

#include <mujoco/mujoco.h>

#include "msk_kernel.h"

typedef struct {
    int n_states, n_controls, na, n_q, n_v;
    const int* qidx;         /* n_q: qpos address of each position in the state */
    const int* vidx;         /* n_v: qvel address of each velocity (they follow the positions) */
    const int* act_slots;    /* na: where each MuJoCo act sits in the state vector */
    const int* excite;       /* n_controls: the actuator whose ctrl carries each excitation */
    msk_schedule schedule;
    const int* inner_failures;  /* the callbacks' failure counter, or NULL */
    double divergence_limit;
    double* u;               /* n_controls */
} msk_mj_problem;

static int warnings(const mjData* d) {
    return d->warning[mjWARN_BADQACC].number + d->warning[mjWARN_BADQPOS].number
         + d->warning[mjWARN_BADQVEL].number;
}

int msk_mj_run(mjModel* m, mjData* d, const msk_mj_problem* P, double h, long k0, long n_steps,
               double* x, double* x_out, long long* counters, long* done) {
    int nq = P->n_q, nv = P->n_v, n = P->n_states;
    *done = 0;
    m->opt.timestep = h;
    for (long j = 0; j < n_steps; j++) {
        long k = k0 + j + 1;
        double t = (double)(k - 1) * h;
        msk_excitation(&P->schedule, t, P->u);
        for (int i = 0; i < P->n_controls; i++) d->ctrl[P->excite[i]] = P->u[i];
        int before = warnings(d);
        int fails = P->inner_failures ? *P->inner_failures : 0;
        mj_step(m, d);
        counters[0]++;
        if (warnings(d) != before) return 1;
        for (int i = 0; i < nq; i++) x[i] = d->qpos[P->qidx[i]];
        for (int i = 0; i < nv; i++) x[nq + i] = d->qvel[P->vidx[i]];
        for (int i = 0; i < P->na; i++) x[P->act_slots[i]] = d->act[i];
        for (int i = 0; i < n; i++)
            if (!isfinite(x[i]) || fabs(x[i]) > P->divergence_limit) return 1;
        if (P->inner_failures && *P->inner_failures != fails) return 4;
        memcpy(x_out + j * n, x, sizeof(double) * n);
        *done = j + 1;
    }
    return 0;
}

/* CPU seconds per mj_step alone, from the state (qpos, qvel, act) given, reps steps. */
double msk_mj_time_step(mjModel* m, mjData* d, double h, long reps) {
    struct timespec a, b;
    m->opt.timestep = h;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &a);
    for (long r = 0; r < reps; r++) mj_step(m, d);
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &b);
    return ((b.tv_sec - a.tv_sec) + 1e-9 * (b.tv_nsec - a.tv_nsec)) / (double)reps;
}

/* The monotonic clock (read in user space, ~20 ns, where the process CPU clock is a system
 * call of ~0.3 us: MuJoCo reads its timer about 30 times per step). */
static double wall_us(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return 1e6 * t.tv_sec + 1e-3 * t.tv_nsec;
}

/* MuJoCo's own timers over reps steps of mj_step (mjcb_time set to the monotonic clock
 * for the duration, then restored): s per step of out[0..6] = mjTIMER_STEP, FORWARD,
 * POSITION, VELOCITY, ACTUATION, CONSTRAINT, ADVANCE. mj_fwdAcceleration has no timer of
 * its own: it is in FORWARD less the four parts. */
void msk_mj_time_split(mjModel* m, mjData* d, double h, long reps, double* out) {
    static const int which[7] = {mjTIMER_STEP, mjTIMER_FORWARD, mjTIMER_POSITION, mjTIMER_VELOCITY,
                                 mjTIMER_ACTUATION, mjTIMER_CONSTRAINT, mjTIMER_ADVANCE};
    mjfTime saved = mjcb_time;
    mjcb_time = wall_us;
    for (int i = 0; i < mjNTIMER; i++) {
        d->timer[i].duration = 0;
        d->timer[i].number = 0;
    }
    m->opt.timestep = h;
    for (long r = 0; r < reps; r++) mj_step(m, d);
    for (int k = 0; k < 7; k++) out[k] = 1e-6 * d->timer[which[k]].duration / (double)reps;
    mjcb_time = saved;
}
