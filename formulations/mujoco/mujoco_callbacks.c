/* Our muscle model inside MuJoCo, in C (formulations/mujoco_form.py, compiled backend).
 *
 * mjcb_passive adds the generalised forces of our muscles and passive elements to
 * qfrc_passive; mjcb_act_dyn returns each muscle state's derivative (matched variant).
 * Both come from one CasADi-generated kernel (the form's "forces" function):
 *   matched: (x = [qpos, qvel, act], u = ctrl[excite]) -> (tau, muscle-state xdot, n_unconverged)
 *   native:  ([qpos, qvel]) -> tau (the problem's passive joint torques)
 * evaluated once per distinct (state, control): MuJoCo calls the passive callback before
 * actuation in every forward pass, and act_dyn once per actuator. The callbacks are global
 * to MuJoCo (as its mjcb_* pointers are); msk_cb_install sets them for one form.
 */
#include <string.h>

#include <mujoco/mujoco.h>

#include "msk_kernel.h"

typedef struct {
    msk_kernel forces;
    int matched;
    int n_dof, n_inputs, n_controls, n_muscle_states;
    const int* excite;   /* n_controls */
    double* in;          /* n_inputs: the kernel's state input */
    double* u;           /* n_controls */
    double* tau;         /* n_dof */
    double* xdot;        /* n_muscle_states */
    double* last;        /* n_inputs + n_controls: inputs of the last evaluation */
    int valid;
} msk_cb_context;

static msk_cb_context* ctx = 0;
/* Incremented whenever an inner solve (fiber velocity) reports no convergence. */
int msk_cb_failures = 0;

static void gather(const mjModel* m, const mjData* d) {
    int nq = m->nq, nv = m->nv;
    for (int i = 0; i < nq; i++) ctx->in[i] = d->qpos[i];
    for (int i = 0; i < nv; i++) ctx->in[nq + i] = d->qvel[i];
    if (ctx->matched) {
        for (int i = 0; i < m->na; i++) ctx->in[nq + nv + i] = d->act[i];
        for (int i = 0; i < ctx->n_controls; i++) ctx->u[i] = d->ctrl[ctx->excite[i]];
    }
}

static void evaluate(const mjModel* m, const mjData* d) {
    gather(m, d);
    int ni = ctx->n_inputs, nc = ctx->matched ? ctx->n_controls : 0;
    if (ctx->valid && memcmp(ctx->last, ctx->in, sizeof(double) * ni) == 0
        && memcmp(ctx->last + ni, ctx->u, sizeof(double) * nc) == 0)
        return;
    if (ctx->matched) {
        double bad = 0.0;
        const double* in[2] = {ctx->in, ctx->u};
        double* out[3] = {ctx->tau, ctx->xdot, &bad};
        msk_call(&ctx->forces, in, 2, out, 3);
        if (bad != 0.0) msk_cb_failures++;
    } else {
        const double* in[1] = {ctx->in};
        double* out[1] = {ctx->tau};
        msk_call(&ctx->forces, in, 1, out, 1);
    }
    memcpy(ctx->last, ctx->in, sizeof(double) * ni);
    memcpy(ctx->last + ni, ctx->u, sizeof(double) * nc);
    ctx->valid = 1;
}

static void passive(const mjModel* m, mjData* d) {
    evaluate(m, d);
    for (int i = 0; i < ctx->n_dof; i++) d->qfrc_passive[i] += ctx->tau[i];
}

static mjtNum act_dyn(const mjModel* m, const mjData* d, int id) {
    evaluate(m, d);
    return ctx->xdot[id];
}

void msk_cb_install(msk_cb_context* c) {
    ctx = c;
    ctx->valid = 0;
    mjcb_passive = passive;
    mjcb_act_dyn = c->matched ? act_dyn : 0;
}

void msk_cb_uninstall(void) {
    mjcb_passive = 0;
    mjcb_act_dyn = 0;
    ctx = 0;
}
