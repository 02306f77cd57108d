/* Compiled twin of mjconsensus.mujoco_engine.ConsensusController, and a stepping loop.
 *
 * Built on first use by mjconsensus/native.py against the MuJoCo headers and library that
 * ship with the `mujoco` Python package, and loaded with ctypes. The formulas are those of
 * mjconsensus/robot.py and protocols.py, term for term:
 *
 *   x    = (q1, dq1, -(MgL sin q1 + k (q1 - q2)) / I, -(MgL dq1 cos q1 + k (dq1 - dq2)) / I)
 *   u_i  = K1 . x_i - sum_j L_ij (K2 . x_j)              (L sparse, CSR, one per graph)
 *   tau  = (I J / k) (u - (MgL/I) sin q1 (dq1^2 + (MgL/I) cos q1 + k/I)
 *                     - (k/I) (q1 - q2) (k/I + k/J + (MgL/I) cos q1))
 *
 * mjcb_control has no user pointer, so the callback reads one process-global context, set
 * by mjc_set_context (the callback itself is process-global too).
 */
#include <math.h>
#include <stddef.h>
#include <string.h>

#include <mujoco/mujoco.h>

typedef struct {
  int n;                  /* arms */
  int ngraph;             /* graphs */
  int graph;              /* active graph, 0..ngraph-1; set between steps */
  int pad_;
  const int* link_qpos;   /* (n,) index arrays, arm 1 first */
  const int* link_dof;
  const int* rotor_qpos;
  const int* rotor_dof;
  const int* actuator;
  const int* indptr;      /* (ngraph, n + 1) CSR row pointers into indices/data */
  const int* indices;     /* column indices, all graphs one after another */
  const double* data;     /* Laplacian entries L_ij (diagonal included) */
  double* work;           /* (6 n,) scratch */
  double K1[4];
  double K2[4];
  double I, J, k, mgl;
  double max_abs_torque;  /* largest |tau| since reset; NaN once a torque was NaN */
  long long ncall;        /* callback invocations */
} mjc_ctx;

static mjc_ctx* g_ctx = NULL;

void mjc_set_context(mjc_ctx* c) { g_ctx = c; }

int mjc_ctx_size(void) { return (int)sizeof(mjc_ctx); }

/* Torques for the joint state in qpos/qvel, written to ctrl[actuator[i]]. */
void mjc_torque(mjc_ctx* c, const double* qpos, const double* qvel, double* ctrl) {
  const int n = c->n;
  const double I = c->I, J = c->J, k = c->k, mgl = c->mgl;
  const double* K1 = c->K1;
  const double* K2 = c->K2;
  double* w = c->work;  /* per arm: K2 . x, K1 . x, q1 - q2, sin q1, cos q1, dq1 */
  for (int i = 0; i < n; i++) {
    double q1 = qpos[c->link_qpos[i]], dq1 = qvel[c->link_dof[i]];
    double q2 = qpos[c->rotor_qpos[i]], dq2 = qvel[c->rotor_dof[i]];
    double s = sin(q1), co = cos(q1);
    double x3 = -(mgl * s + k * (q1 - q2)) / I;
    double x4 = -(mgl * dq1 * co + k * (dq1 - dq2)) / I;
    double* wi = w + 6 * (size_t)i;
    wi[0] = q1 * K2[0] + dq1 * K2[1] + x3 * K2[2] + x4 * K2[3];
    wi[1] = q1 * K1[0] + dq1 * K1[1] + x3 * K1[2] + x4 * K1[3];
    wi[2] = q1 - q2;
    wi[3] = s;
    wi[4] = co;
    wi[5] = dq1;
  }
  const int* ptr = c->indptr + (size_t)c->graph * (n + 1);
  const double g_i = mgl / I, kI = k / I, kJ = k / J, gain = I * J / k;
  double peak = c->max_abs_torque;
  for (int i = 0; i < n; i++) {
    const double* wi = w + 6 * (size_t)i;
    double lx = 0.0;
    for (int p = ptr[i]; p < ptr[i + 1]; p++) lx += c->data[p] * w[6 * (size_t)c->indices[p]];
    double u = wi[1] - lx;
    double s = wi[3], co = wi[4], dq1 = wi[5];
    double tau = gain * (u - g_i * s * (dq1 * dq1 + g_i * co + kI) - kI * wi[2] * (kI + kJ + g_i * co));
    ctrl[c->actuator[i]] = tau;
    double a = fabs(tau);
    if (!(a <= peak) && !isnan(peak)) peak = a;  /* a NaN torque sticks */
  }
  c->max_abs_torque = peak;
}

/* The mjcb_control callback: one call into the controller. */
void mjc_control(const mjModel* m, mjData* d) {
  (void)m;
  mjc_ctx* c = g_ctx;
  if (c == NULL) return;
  c->ncall++;
  mjc_torque(c, d->qpos, d->qvel, d->ctrl);
}

/* Why a run stopped (same checks, same order, as mujoco_engine._divergence_reason). */
enum { MJC_OK = 0, MJC_WARNING = 1, MJC_NONFINITE_STATE = 2, MJC_NONFINITE_TORQUE = 3, MJC_TORQUE_LIMIT = 4 };

static int check(const mjModel* m, const mjData* d, const mjc_ctx* c, double torque_limit) {
  static const int bad[] = {mjWARN_BADQPOS, mjWARN_BADQVEL, mjWARN_BADQACC, mjWARN_BADCTRL, mjWARN_INERTIA};
  for (size_t w = 0; w < sizeof(bad) / sizeof(bad[0]); w++)
    if (d->warning[bad[w]].number) return MJC_WARNING;
  for (int i = 0; i < m->nq; i++)
    if (!isfinite(d->qpos[i])) return MJC_NONFINITE_STATE;
  for (int i = 0; i < m->nv; i++)
    if (!isfinite(d->qvel[i])) return MJC_NONFINITE_STATE;
  if (!isfinite(c->max_abs_torque)) return MJC_NONFINITE_TORQUE;
  if (torque_limit >= 0 && c->max_abs_torque > torque_limit) return MJC_TORQUE_LIMIT;
  return MJC_OK;
}

/* Take up to nstep steps with the installed callback, checking after every step.
 * Copies qpos/qvel after step s to qpos_out + s*nq, qvel_out + s*nv (if not NULL).
 * *done = steps completed and recorded; returns MJC_OK or why it stopped (the failing
 * step is not recorded). torque_limit < 0 means none. */
int mjc_run(const mjModel* m, mjData* d, const mjc_ctx* c, int nstep, double* qpos_out, double* qvel_out,
            double torque_limit, int* done) {
  const int nq = m->nq, nv = m->nv;
  *done = 0;
  for (int s = 0; s < nstep; s++) {
    mj_step(m, d);
    int why = check(m, d, c, torque_limit);
    if (why != MJC_OK) return why;
    if (qpos_out) memcpy(qpos_out + (size_t)s * nq, d->qpos, sizeof(double) * nq);
    if (qvel_out) memcpy(qvel_out + (size_t)s * nv, d->qvel, sizeof(double) * nv);
    *done = s + 1;
  }
  return MJC_OK;
}
