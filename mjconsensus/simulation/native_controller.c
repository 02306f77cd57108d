/* Compiled twin of mjconsensus.simulation.controller.ConsensusController, and a stepping loop.
 *
 * Built on first use by mjconsensus/simulation/native.py against the MuJoCo headers and library
 * that ship with the `mujoco` Python package, and loaded with ctypes. The formulas are those of
 * theory/robot.py and theory/protocols.py, term for term, arm i with its own nominal I, J, k, MgL:
 *
 *   x    = (q1, dq1, -(MgL sin q1 + k (q1 - q2)) / I, -(MgL dq1 cos q1 + k (dq1 - dq2)) / I)
 *   u_i  = K1 . x_i - sum_j L_ij (K2 . x_j)              (L sparse, CSR, one per graph)
 *   tau  = (I J / k) (u - (MgL/I) sin q1 (dq1^2 + (MgL/I) cos q1 + k/I)
 *                     - (k/I) (q1 - q2) (k/I + k/J + (MgL/I) cos q1))
 *
 * and what docs/robots.md adds, as simulation/control_plan.py describes it: with an observer
 * x_i is the estimate s_i (four activations of the arm's observer actuators), the joints for the
 * torque are recovered from it, y_i is the link-angle sensor, and the observer actuators' ctrl is
 *
 *   ds_i/dt = A s_i + K3 (s_i1 - y_i) + B u_i       (A shift, B = e4, C = e1)
 *
 * which MuJoCo integrates with the arms (act_dot = ctrl). Samples every `period` steps (noise
 * and losses come as rows of pre-drawn numbers, one row per sample), a network of per-edge
 * messages with a delay, an actuation delay, encoder quantisation.
 *
 * mjcb_control has no user pointer, so the callback reads one process-global context, set
 * by mjc_set_context (the callback itself is process-global too).
 */
#include <math.h>
#include <stddef.h>
#include <string.h>

#include <mujoco/mujoco.h>

#include "mjc_ctx.h" /* mjc_ctx and the F_* flags, generated from native_fields.FIELDS */

static mjc_ctx* g_ctx = NULL;

void mjc_set_context(mjc_ctx* c) { g_ctx = c; }

int mjc_ctx_size(void) { return (int)sizeof(mjc_ctx); }

/* ---- the stages, named as in simulation/stages.py ---------------------------------------- */

/* measure: an encoder's reading, noise added (then quantised). */
static double measure_noise(double v, const double* noise, double std) { return noise ? v + std * *noise : v; }
static double measure_quantise(double v, double step) { return step > 0 ? step * nearbyint(v / step) : v; }

/* Per arm into work[MJC_WORK i + W_*] (native_fields.WORK_COLUMNS): x = (q1, dq1, x3, x4), the
 * rotor's q2, dq2 (the torque uses the joints), K2 . x, K1 . x, the measured link angle. */
static void measure(mjc_ctx* c, const mjModel* m, mjData* d, int first, long long sample) {
  const int n = c->n;
  const double* noise = c->noise ? c->noise + (size_t)(sample - c->noise_base) * n * c->nch : NULL;
  const double* K1 = c->K1;
  const double* K2 = c->K2;
  const double std = c->noise_std, step = c->angle_step;
  if ((c->flags & F_OBSERVER) && !first) mj_sensorPos(m, d); /* RK4's later stages skip sensors */
  for (int i = 0; i < n; i++) {
    const double I = c->I[i], k = c->k[i], mgl = c->mgl[i];
    double* wi = c->work + MJC_WORK * (size_t)i;
    double q1, dq1, q2, dq2, x3, x4, y;
    if (c->flags & F_OBSERVER) {
      y = measure_quantise(measure_noise(d->sensordata[c->sensor[i]], noise ? noise + i : NULL, std), step);
      const double* s = d->act + c->obs_act[i];
      q1 = s[0], dq1 = s[1], x3 = s[2], x4 = s[3];
      q2 = q1 + (I * x3 + mgl * sin(q1)) / k;
      dq2 = dq1 + (I * x4 + mgl * dq1 * cos(q1)) / k;
    } else {
      const double* ni = noise ? noise + 4 * (size_t)i : NULL;
      q1 = measure_noise(d->qpos[c->link_qpos[i]], ni, std);
      dq1 = measure_noise(d->qvel[c->link_dof[i]], ni ? ni + 1 : NULL, std);
      q2 = measure_noise(d->qpos[c->rotor_qpos[i]], ni ? ni + 2 : NULL, std);
      dq2 = measure_noise(d->qvel[c->rotor_dof[i]], ni ? ni + 3 : NULL, std);
      q1 = measure_quantise(q1, step), q2 = measure_quantise(q2, step);
      x3 = -(mgl * sin(q1) + k * (q1 - q2)) / I;
      x4 = -(mgl * dq1 * cos(q1) + k * (dq1 - dq2)) / I;
      y = q1;
    }
    wi[W_Q_LINK] = q1, wi[W_DQ_LINK] = dq1, wi[W_X3] = x3, wi[W_X4] = x4;
    wi[W_Q_ROTOR] = q2, wi[W_DQ_ROTOR] = dq2;
    wi[W_K2X] = q1 * K2[0] + dq1 * K2[1] + x3 * K2[2] + x4 * K2[3];
    wi[W_K1X] = q1 * K1[0] + dq1 * K1[1] + x3 * K1[2] + x4 * K1[3];
    wi[W_Y] = y;
  }
}

/* The measurement of `sample` between steps (before its step is taken), into work: what a Python
 * controller observes (mjc_measure) is what the callback then measures at the step's first stage. */
void mjc_measure(const mjModel* m, mjData* d, mjc_ctx* c, long long sample) {
  if (c->flags & F_OBSERVER) mj_sensorPos(m, d); /* sensordata is the last step's first stage's */
  measure(c, m, d, 1, sample);
}

/* transmit: send K2 x_j on each edge active now (transmit_delay: into the ring, delivered
 * net_delay samples later, on the edges of the graph active when it was sent), unless lost
 * (transmit_loss: the receiver keeps its last message). */
static int transmit_loss(const mjc_ctx* c, const unsigned char* lost, int e) {
  (void)c;
  return lost && lost[e];
}

static void transmit_delay(mjc_ctx* c, long long sample) {
  const int n = c->n, ring = c->net_delay + 1;
  double* now = c->hist + (size_t)(sample % ring) * n;
  for (int i = 0; i < n; i++) now[i] = c->work[MJC_WORK * (size_t)i + W_K2X];
  c->hist_graph[sample % ring] = c->graph;
  const long long sent_at = sample - c->net_delay;
  if (sent_at < 0) return;
  const double* sent = c->hist + (size_t)(sent_at % ring) * n;
  const int* ptr = c->indptr + (size_t)c->hist_graph[sent_at % ring] * (n + 1);
  const unsigned char* lost = c->lost ? c->lost + (size_t)(sample - c->lost_base) * c->nedge : NULL;
  for (int p = ptr[0]; p < ptr[n]; p++) {
    const int e = c->edge[p];
    if (e < 0) continue; /* the diagonal */
    c->sent++;
    if (transmit_loss(c, lost, e)) {
      c->nlost++;
      continue;
    }
    c->last[e] = sent[c->indices[p]];
  }
}

/* The protocol u_i = K1 . x_i - sum_j a_ij (K2 . x_i - m_ij) over the active graph, m_ij the message
 * from j (ideal network: K2 . x_j now). */
static double protocol(const mjc_ctx* c, int i) {
  const double* w = c->work;
  const double* wi = w + MJC_WORK * (size_t)i;
  const int* ptr = c->indptr + (size_t)c->graph * (c->n + 1);
  const int ideal = c->flags & F_IDEAL_NET;
  double lx = 0.0; /* sum_j a_ij (K2 . x_i - m_ij), in column order (as mc.controllers.Consensus sums) */
  for (int p = ptr[i]; p < ptr[i + 1]; p++) {
    const int e = c->edge[p];
    if (e < 0) continue; /* the diagonal */
    const double m_ij = ideal ? w[MJC_WORK * (size_t)c->indices[p] + W_K2X] : c->last[e];
    if (isnan(m_ij)) continue; /* an edge with no message yet */
    lx += -c->data[p] * (wi[W_K2X] - m_ij);
  }
  return wi[W_K1X] - lx;
}

/* The feedback-linearising torque for u, and the u a torque realises (its inverse). */
static double linearise(const mjc_ctx* c, int i, double u) {
  const double* wi = c->work + MJC_WORK * (size_t)i;
  const double I = c->I[i], J = c->J[i], k = c->k[i], mgl = c->mgl[i];
  const double g_i = mgl / I, kI = k / I, kJ = k / J, gain = I * J / k;
  double q1 = wi[W_Q_LINK], dq1 = wi[W_DQ_LINK], q2 = wi[W_Q_ROTOR], s = sin(q1), co = cos(q1);
  return gain * (u - g_i * s * (dq1 * dq1 + g_i * co + kI) - kI * (q1 - q2) * (kI + kJ + g_i * co));
}

static double linearised_input(const mjc_ctx* c, int i, double tau) {
  const double* wi = c->work + MJC_WORK * (size_t)i;
  const double I = c->I[i], J = c->J[i], k = c->k[i], mgl = c->mgl[i];
  const double g_i = mgl / I, kI = k / I, kJ = k / J, gain = I * J / k;
  double q1 = wi[W_Q_LINK], dq1 = wi[W_DQ_LINK], q2 = wi[W_Q_ROTOR], s = sin(q1), co = cos(q1);
  return tau / gain + g_i * s * (dq1 * dq1 + g_i * co + kI) + kI * (q1 - q2) * (kI + kJ + g_i * co);
}

/* actuate_delay: what a sample computed is applied act_delay samples later (a ring);
 * actuate_hold: tau_app/u_app stay as they are between samples. */
static void actuate_delay(mjc_ctx* c, long long sample, int i, double tau, double u) {
  if (c->flags & F_CONTINUOUS) {
    c->tau_app[i] = tau, c->u_app[i] = u;
    return;
  }
  double* slot = c->fifo + (size_t)(sample % (c->act_delay + 1)) * 2 * c->n;
  slot[i] = tau, slot[c->n + i] = u;
}

static void actuate_hold(mjc_ctx* c, long long sample) {
  if ((c->flags & F_CONTINUOUS) || sample < c->act_delay) return;
  const int n = c->n;
  const double* slot = c->fifo + (size_t)((sample - c->act_delay) % (c->act_delay + 1)) * 2 * n;
  memcpy(c->tau_app, slot, sizeof(double) * n);
  memcpy(c->u_app, slot + n, sizeof(double) * n);
}

/* actuate_saturate: what MuJoCo's ctrlrange lets through (a NaN stays NaN). */
static double actuate_saturate(double tau, double sat) {
  double applied = fmin(fmax(tau, -sat), sat);
  return isnan(tau) ? tau : applied;
}

static void evaluate(mjc_ctx* c, const mjModel* m, mjData* d, int first, long long sample) {
  const int n = c->n;
  const int external = c->flags & F_EXTERNAL, torque_level = c->flags & F_TORQUE;
  measure(c, m, d, first, sample);
  if (!(c->flags & (F_IDEAL_NET | F_EXTERNAL)) && first) transmit_delay(c, sample);
  double peak = c->max_abs_torque;
  for (int i = 0; i < n; i++) {
    double u, tau;
    if (external && torque_level) {
      tau = c->action[i];
      u = linearised_input(c, i, tau);
    } else {
      u = external ? c->action[i] : protocol(c, i);
      tau = linearise(c, i, u);
    }
    double a = fabs(tau);
    if (!(a <= peak) && !isnan(peak)) peak = a; /* a NaN torque sticks */
    c->y[i] = c->work[MJC_WORK * (size_t)i + W_Y];
    actuate_delay(c, sample, i, tau, u);
  }
  c->max_abs_torque = peak;
  actuate_hold(c, sample);
}

/* The ideal torques (joints measured exactly, ideal network) for the state in qpos/qvel, written
 * to ctrl[actuator[i]]; for tests. The controller's state is left as it was: evaluate() writes the
 * torque, u and y it holds into the caller's scratch (3 n) instead, and max_abs_torque is restored. */
void mjc_torque(mjc_ctx* c, const double* qpos, const double* qvel, double* ctrl, double* scratch) {
  const int n = c->n;
  mjData d;
  memset(&d, 0, sizeof(d));
  d.qpos = (double*)qpos, d.qvel = (double*)qvel;
  const int flags = c->flags;
  const double* noise = c->noise;
  double *tau_app = c->tau_app, *u_app = c->u_app, *y = c->y;
  const double asked = c->max_abs_torque;
  c->flags = F_CONTINUOUS | F_IDEAL_NET, c->noise = NULL;
  c->tau_app = scratch, c->u_app = scratch + n, c->y = scratch + 2 * (size_t)n;
  evaluate(c, NULL, &d, 1, 0);
  for (int i = 0; i < n; i++) ctrl[c->actuator[i]] = c->tau_app[i];
  c->flags = flags, c->noise = noise;
  c->tau_app = tau_app, c->u_app = u_app, c->y = y;
  c->max_abs_torque = asked;
}

/* The mjcb_control callback. */
void mjc_control(const mjModel* m, mjData* d) {
  mjc_ctx* c = g_ctx;
  if (c == NULL) return;
  c->ncall++;
  const int first = c->stage == 0, n = c->n;
  c->stage++;
  if ((c->flags & F_CONTINUOUS) || (first && c->step % c->period == 0)) evaluate(c, m, d, first, c->step / c->period);
  const double sat = c->saturation;
  double peak = c->peak_applied;
  int rec = first && c->tau_out && c->step < c->nrow;
  double* row_tau = rec ? c->tau_out + (size_t)c->step * n : NULL;
  for (int i = 0; i < n; i++) {
    double tau = c->tau_app[i];
    d->ctrl[c->actuator[i]] = tau;
    double applied = actuate_saturate(tau, sat);
    double a = fabs(applied);
    if (!(a <= peak) && !isnan(peak)) peak = a;
    if (rec) row_tau[i] = applied;
  }
  c->peak_applied = peak;
  if (c->flags & F_OBSERVER) {
    const double* K3 = c->K3;
    for (int i = 0; i < n; i++) {
      const double* s = d->act + c->obs_act[i];
      double* ds = d->ctrl + c->obs_ctrl[i];
      double innovation = s[0] - c->y[i];
      ds[0] = s[1] + innovation * K3[0];
      ds[1] = s[2] + innovation * K3[1];
      ds[2] = s[3] + innovation * K3[2];
      ds[3] = innovation * K3[3] + c->u_app[i];
    }
  }
  if (rec) {
    memcpy(c->u_out + (size_t)c->step * n, c->u_app, sizeof(double) * n);
    memcpy(c->y_out + (size_t)c->step * n, c->y, sizeof(double) * n);
    c->recorded = c->step + 1;
  }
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
  for (int i = 0; i < m->na; i++)
    if (!isfinite(d->act[i])) return MJC_NONFINITE_STATE;
  if (!isfinite(c->max_abs_torque)) return MJC_NONFINITE_TORQUE;
  if (torque_limit >= 0 && c->max_abs_torque > torque_limit) return MJC_TORQUE_LIMIT;
  return MJC_OK;
}

/* Take up to nstep steps with the installed callback, from step c->step on, checking after
 * every step. Copies qpos/qvel/act after step s to qpos_out + s*nq, ... (if not NULL).
 * *done = steps completed and recorded; returns MJC_OK or why it stopped (the failing
 * step is not recorded, and what it applied and sent is taken back from peak_applied and the
 * message counts; the torque it asked for stays in max_abs_torque). torque_limit < 0 means none. */
int mjc_run(const mjModel* m, mjData* d, mjc_ctx* c, int nstep, double* qpos_out, double* qvel_out,
            double* act_out, double torque_limit, int* done) {
  const int nq = m->nq, nv = m->nv, na = m->na;
  *done = 0;
  for (int s = 0; s < nstep; s++) {
    const double peak0 = c->peak_applied;
    const long long sent0 = c->sent, lost0 = c->nlost;
    c->stage = 0;
    mj_step(m, d);
    int why = check(m, d, c, torque_limit);
    if (why != MJC_OK) {
      c->peak_applied = peak0, c->sent = sent0, c->nlost = lost0;
      return why;
    }
    c->step++;
    if (qpos_out) memcpy(qpos_out + (size_t)s * nq, d->qpos, sizeof(double) * nq);
    if (qvel_out) memcpy(qvel_out + (size_t)s * nv, d->qvel, sizeof(double) * nv);
    if (act_out && na) memcpy(act_out + (size_t)s * na, d->act, sizeof(double) * na);
    *done = s + 1;
  }
  return MJC_OK;
}
