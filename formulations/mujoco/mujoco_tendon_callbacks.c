/* Our muscles on MuJoCo's own tendons (formulations/mujoco_mjcf.py, matched variant,
 * compiled backend).
 *
 * Each muscle is a general actuator on its MuJoCo tendon whose force is its bias
 * (mjcb_act_bias: minus our tendon force, a pull shortens the tendon) and whose state is
 * the muscle's activation (mjcb_act_dyn); a compliant muscle has a second, force-free
 * actuator carrying its fiber length. Both come from one CasADi-generated kernel,
 *     (muscle states, excitations, tendon lengths, tendon velocities)
 *         -> (tendon forces, muscle-state derivatives, n_unconverged),
 * evaluated once per distinct input; mjcb_passive adds the problem's joint-limit torques
 *     (q_r, qd_r) -> tau_r   at the independent coordinates' dofs
 * (MuJoCo's own limits are disabled in this variant; its joint damping stays MuJoCo's).
 */
#include <string.h>

#include <mujoco/mujoco.h>

#include "msk_kernel.h"

typedef struct {
    msk_kernel forces, limits;
    int n_muscles, n_states, n_dof;
    const int* tendon;        /* n_muscles: MuJoCo tendon of each muscle */
    const int* state_act;     /* n_states: actuator whose act is each muscle state */
    const int* excite;        /* n_muscles: actuator whose ctrl is each excitation */
    const int* force_of;      /* nu: muscle whose force actuator this is, or -1 */
    const int* state_of;      /* nu: muscle state this actuator carries, or -1 */
    const int* qidx;          /* n_dof: qpos address of each independent coordinate */
    const int* vidx;          /* n_dof: qvel address */
    double *in, *f, *xdot, *tau, *qv, *last;   /* buffers: in = [states, u, L, Ldot] */
    int valid;
} msk_tcb_context;

static msk_tcb_context* ctx = 0;
int msk_tcb_failures = 0;

static void evaluate(const mjModel* m, const mjData* d) {
    int ns = ctx->n_states, nm = ctx->n_muscles, ni = ns + 3 * nm;
    double* in = ctx->in;
    for (int i = 0; i < ns; i++) in[i] = d->act[m->actuator_actadr[ctx->state_act[i]]];
    for (int i = 0; i < nm; i++) {
        in[ns + i] = d->ctrl[ctx->excite[i]];
        in[ns + nm + i] = d->ten_length[ctx->tendon[i]];
        in[ns + 2 * nm + i] = d->ten_velocity[ctx->tendon[i]];
    }
    if (ctx->valid && memcmp(ctx->last, in, sizeof(double) * ni) == 0) return;
    double bad = 0.0;
    const double* args[4] = {in, in + ns, in + ns + nm, in + ns + 2 * nm};
    double* out[3] = {ctx->f, ctx->xdot, &bad};
    msk_call(&ctx->forces, args, 4, out, 3);
    if (bad != 0.0) msk_tcb_failures++;
    memcpy(ctx->last, in, sizeof(double) * ni);
    ctx->valid = 1;
}

static void passive(const mjModel* m, mjData* d) {
    int n = ctx->n_dof;
    for (int i = 0; i < n; i++) {
        ctx->qv[i] = d->qpos[ctx->qidx[i]];
        ctx->qv[n + i] = d->qvel[ctx->vidx[i]];
    }
    const double* args[2] = {ctx->qv, ctx->qv + n};
    double* out[1] = {ctx->tau};
    msk_call(&ctx->limits, args, 2, out, 1);
    for (int i = 0; i < n; i++) d->qfrc_passive[ctx->vidx[i]] += ctx->tau[i];
}

static mjtNum act_dyn(const mjModel* m, const mjData* d, int id) {
    evaluate(m, d);
    int s = ctx->state_of[id];
    return s >= 0 ? ctx->xdot[s] : 0.0;
}

static mjtNum act_bias(const mjModel* m, const mjData* d, int id) {
    evaluate(m, d);
    int k = ctx->force_of[id];
    return k >= 0 ? -ctx->f[k] : 0.0;
}

void msk_tcb_install(msk_tcb_context* c) {
    ctx = c;
    ctx->valid = 0;
    mjcb_passive = passive;
    mjcb_act_dyn = act_dyn;
    mjcb_act_bias = act_bias;
}

void msk_tcb_uninstall(void) {
    mjcb_passive = 0;
    mjcb_act_dyn = 0;
    mjcb_act_bias = 0;
    ctx = 0;
}
