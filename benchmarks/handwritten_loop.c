/* The two-wheeled robot's closed loop and a fixed-step RK4 loop written by hand in C: the
 * benchmarks' "practical limit" for the generated simulation loop. Same equations, state order and
 * reference sampling (2 n_steps + 1 rows, at every half step) as diffdrive_simulate. */
#include <math.h>

#define NX 19

static void rhs(const double* x, const double* ref, const double* p, double* f) {
  const double X = x[0], Y = x[1], phi = x[2], nu1 = x[5], nu2 = x[6], xr = x[7], yr = x[8], phr = x[9];
  const double a1 = x[10], a2 = x[11], t11 = x[12], t12 = x[13], t21 = x[14], t22 = x[15];
  const double p1h = x[16], p2h = x[17], p3h = x[18];
  const double v_r = ref[0], w_r = ref[1], v_r_dot = ref[2], w_r_dot = ref[3];
  const double b = p[0], d = p[1], r = p[2], m_c = p[3], m_w = p[4], I_c = p[5], I_w = p[6], I_m = p[7];
  const double K1 = p[8], K2 = p[9], K3 = p[10], kd = p[11], g1 = p[12], g2 = p[13], gam = p[14], lam = p[15];
  const double delta = p[16];
  const double c = cos(phi), s = sin(phi);
  const double v = r / 2 * (nu1 + nu2), w = r / (2 * b) * (nu1 - nu2);
  const double xd = v * c, yd = v * s, phid = w;
  const double xrd = v_r * cos(phr), yrd = v_r * sin(phr), phrd = w_r;
  const double dx = xr - X, dy = yr - Y;
  const double e1 = c * dx + s * dy, e2 = -s * dx + c * dy, e3 = phr - phi;
  const double e1d = phid * e2 + c * (xrd - xd) + s * (yrd - yd);
  const double e2d = -phid * e1 - s * (xrd - xd) + c * (yrd - yd);
  const double e3d = phrd - phid;
  const double c3 = cos(e3), s3 = sin(e3);
  const double vf = v_r * c3 + K1 * e1, wf = w_r + v_r * K2 * e2 + K3 * s3;
  const double f0 = g2 * wf * s3 / K2;
  const double proj = a2 > delta ? 0.0 : (1 - a2 / delta) * (1 - a2 / delta) * (f0 * f0 + 1);
  const double a1d = g1 * e1 * vf, a2d = f0 + proj;
  const double nu1c = a1 * vf + a2 * wf, nu2c = a1 * vf - a2 * wf;
  const double vfd = v_r_dot * c3 - v_r * s3 * e3d + K1 * e1d;
  const double wfd = w_r_dot + v_r_dot * K2 * e2 + v_r * K2 * e2d + K3 * c3 * e3d;
  const double nu1cd = a1d * vf + a2d * wf + a1 * vfd + a2 * wfd;
  const double nu2cd = a1d * vf - a2d * wf + a1 * vfd - a2 * wfd;
  const double Vx = -e1 * c + e2 * s, Vy = -e1 * s - e2 * c, Vphi = -s3 / K2, lin = Vx * c + Vy * s;
  const double n1t = nu1 - nu1c, n2t = nu2 - nu2c;
  const double tau_r = -kd * n1t + nu1cd * p1h + nu2cd * p2h + phid * nu2c * p3h - (t11 * lin + t12 * Vphi);
  const double tau_l = -kd * n2t + nu2cd * p1h + nu1cd * p2h - phid * nu1c * p3h - (t21 * lin - t22 * Vphi);
  const double m = m_c + 2 * m_w, I = m_c * d * d + 2 * m_w * b * b + I_c + 2 * I_m, k = r * r / (4 * b * b);
  const double M11 = k * (m * b * b + I) + I_w, M12 = k * (m * b * b - I);
  const double vb = r * r / (2 * b) * m_c * d * phid;
  const double rhs1 = tau_r - vb * nu2, rhs2 = tau_l + vb * nu1, det = M11 * M11 - M12 * M12;
  f[0] = xd; f[1] = yd; f[2] = phid; f[3] = nu1; f[4] = nu2;
  f[5] = (M11 * rhs1 - M12 * rhs2) / det;
  f[6] = (M11 * rhs2 - M12 * rhs1) / det;
  f[7] = xrd; f[8] = yrd; f[9] = phrd; f[10] = a1d; f[11] = a2d;
  f[12] = lam * lin * n1t; f[13] = lam * Vphi * n1t; f[14] = lam * lin * n2t; f[15] = -lam * Vphi * n2t;
  f[16] = -gam * (nu1cd * n1t + nu2cd * n2t);
  f[17] = -gam * (nu2cd * n1t + nu1cd * n2t);
  f[18] = -gam * (phid * nu2c * n1t - phid * nu1c * n2t);
}

void handwritten_rhs(const double* x, const double* ref, const double* p, double* f) { rhs(x, ref, p, f); }

long handwritten_simulate(const double* x0, const double* ref, const double* p, double dt, long n_steps, long stride,
                          double* out) {
  double x[NX], k1[NX], k2[NX], k3[NX], k4[NX], tmp[NX];
  long k, row = 0;
  int i;
  for (i = 0; i < NX; ++i) x[i] = out[i] = x0[i];
  for (k = 0; k < n_steps; ++k) {
    const double* r = ref + 8 * k;
    rhs(x, r, p, k1);
    for (i = 0; i < NX; ++i) tmp[i] = x[i] + dt / 2 * k1[i];
    rhs(tmp, r + 4, p, k2);
    for (i = 0; i < NX; ++i) tmp[i] = x[i] + dt / 2 * k2[i];
    rhs(tmp, r + 4, p, k3);
    for (i = 0; i < NX; ++i) tmp[i] = x[i] + dt * k3[i];
    rhs(tmp, r + 8, p, k4);
    for (i = 0; i < NX; ++i) x[i] += dt / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
    if ((k + 1) % stride == 0) {
      ++row;
      for (i = 0; i < NX; ++i) out[row * NX + i] = x[i];
    }
  }
  return 0;
}

/* The whole experiment by hand, the baseline of `nhcodegen.simulate("fukao2000", backend="c")`: the
 * paper's reference (Section IV-D, only the active piece computed) at every half step, the RK4 loop,
 * the state stored every `stride` steps, and the metrics computed in the same pass: per segment
 * [0, 25), [25, 35), [35, t_end] the RMS and max |.| of e1, e2, e3 (eq. 34), V2 of (17) (first, last,
 * largest increase between samples, largest increase where a2_hat stays above delta), min a2_hat and
 * the samples where the projection (47) acts. metrics[24]: rms[3][3], max[3][3] (segment-major),
 * V2 first, last, max increase, max increase inactive, a2 min, active samples. */
static void paper_ref(double t, double* r) {
  const double pi = 3.141592653589793, R = 1.5;
  double v, vd, w = 0, wd = 0;
  if (t < 5) { v = 0.25 * (1 - cos(pi * t / 5)); vd = 0.05 * pi * sin(pi * t / 5); }
  else if (t < 20) { v = 0.5; vd = 0; }
  else if (t < 25) { v = 0.25 * (1 + cos(pi * t / 5)); vd = -0.05 * pi * sin(pi * t / 5); }
  else if (t < 35) {
    v = 0.15 * pi * (1 - cos(2 * pi * t / 5)); vd = 0.06 * pi * pi * sin(2 * pi * t / 5);
    w = t < 30 ? -v / R : v / R; wd = t < 30 ? -vd / R : vd / R;
  }
  else if (t < 40) { v = 0.25 * (1 + cos(pi * t / 5)); vd = -0.05 * pi * sin(pi * t / 5); }
  else { v = 0.5; vd = 0; }
  r[0] = v; r[1] = w; r[2] = vd; r[3] = wd;
}

static double lyapunov(const double* x, const double* ref, const double* p, double* e) {
  const double phi = x[2], c = cos(phi), s = sin(phi), dx = x[7] - x[0], dy = x[8] - x[1];
  const double b = p[0], d = p[1], r = p[2], m_c = p[3], m_w = p[4], I_c = p[5], I_w = p[6], I_m = p[7];
  const double K1 = p[8], K2 = p[9], K3 = p[10], g1 = p[12], g2 = p[13], gam = p[14], lam = p[15];
  const double e1 = c * dx + s * dy, e2 = -s * dx + c * dy, e3 = x[9] - phi;
  const double vf = ref[0] * cos(e3) + K1 * e1, wf = ref[1] + ref[0] * K2 * e2 + K3 * sin(e3);
  const double a1 = 1 / r, a2 = b / r, n1 = x[5] - (x[10] * vf + x[11] * wf), n2 = x[6] - (x[10] * vf - x[11] * wf);
  const double m = m_c + 2 * m_w, I = m_c * d * d + 2 * m_w * b * b + I_c + 2 * I_m, k = r * r / (4 * b * b);
  const double p1 = k * (m * b * b + I) + I_w, p2 = k * (m * b * b - I), p3 = r * r / (2 * b) * m_c * d;
  const double t1 = r / 2, t2 = r / (2 * b);
  const double dp1 = x[16] - p1, dp2 = x[17] - p2, dp3 = x[18] - p3;
  const double dt11 = x[12] - t1, dt12 = x[13] - t2, dt21 = x[14] - t1, dt22 = x[15] - t2;
  e[0] = e1; e[1] = e2; e[2] = e3;
  return (e1 * e1 + e2 * e2) / 2 + (1 - cos(e3)) / K2 + (x[10] - a1) * (x[10] - a1) / (2 * g1 * a1)
         + (x[11] - a2) * (x[11] - a2) / (2 * g2 * a2) + (p1 * n1 * n1 + 2 * p2 * n1 * n2 + p1 * n2 * n2) / 2
         + (dp1 * dp1 + dp2 * dp2 + dp3 * dp3) / (2 * gam)
         + (dt11 * dt11 + dt12 * dt12 + dt21 * dt21 + dt22 * dt22) / (2 * lam);
}

/* The metrics of handwritten_run, accumulated sample by sample (see its comment). */
typedef struct {
  double sq[3][3], mx[3][3], V2_prev, V2_first, dmax, dmax_in, a2min;
  long cnt[3], active, rows;
  int prev_inactive;
} metrics_t;

static void metrics_start(metrics_t* M) {
  int i, j;
  for (i = 0; i < 3; ++i) {
    M->cnt[i] = 0;
    for (j = 0; j < 3; ++j) M->sq[i][j] = M->mx[i][j] = 0;
  }
  M->V2_prev = M->V2_first = 0;
  M->dmax = M->dmax_in = -INFINITY;
  M->a2min = INFINITY;
  M->active = M->rows = 0;
  M->prev_inactive = 0;
}

static void metrics_sample(metrics_t* M, const double* x, const double* r, const double* p, double t) {
  double e[3];
  const double V2 = lyapunov(x, r, p, e), delta = p[16];
  const int sg = t < 25.0 ? 0 : (t < 35.0 ? 1 : 2), inactive = x[11] > delta;
  int i;
  for (i = 0; i < 3; ++i) {
    M->sq[sg][i] += e[i] * e[i];
    if (fabs(e[i]) > M->mx[sg][i]) M->mx[sg][i] = fabs(e[i]);
  }
  ++M->cnt[sg];
  if (M->rows > 0) {
    if (V2 - M->V2_prev > M->dmax) M->dmax = V2 - M->V2_prev;
    if (inactive && M->prev_inactive && V2 - M->V2_prev > M->dmax_in) M->dmax_in = V2 - M->V2_prev;
  } else {
    M->V2_first = V2;
  }
  if (x[11] < M->a2min) M->a2min = x[11];
  if (!inactive) ++M->active;
  M->V2_prev = V2;
  M->prev_inactive = inactive;
  ++M->rows;
}

static long metrics_end(const metrics_t* M, double* metrics) {
  int k, i;
  for (k = 0; k < 3; ++k)
    for (i = 0; i < 3; ++i) {
      metrics[3 * k + i] = M->cnt[k] ? sqrt(M->sq[k][i] / M->cnt[k]) : 0;
      metrics[9 + 3 * k + i] = M->mx[k][i];
    }
  metrics[18] = M->V2_first;
  metrics[19] = M->V2_prev;
  metrics[20] = M->dmax;
  metrics[21] = M->dmax_in;
  metrics[22] = M->a2min;
  metrics[23] = (double)M->active;
  return M->rows;
}

long handwritten_run(const double* x0, const double* p, double dt, long n_steps, long stride, double* out,
                     double* metrics) {
  double x[NX], k1[NX], k2[NX], k3[NX], k4[NX], tmp[NX], r0[4], rm[4], r1[4];
  metrics_t M;
  long k, row = 0;
  int i;
  metrics_start(&M);
  for (i = 0; i < NX; ++i) x[i] = out[i] = x0[i];
  paper_ref(0.0, r0);
  for (k = 0; k <= n_steps; ++k) {
    if (k % stride == 0) {
      metrics_sample(&M, x, r0, p, dt * (double)k);
      for (i = 0; i < NX; ++i) out[row * NX + i] = x[i];
      ++row;
    }
    if (k == n_steps) break;
    paper_ref(dt / 2 * (double)(2 * k + 1), rm);
    paper_ref(dt / 2 * (double)(2 * k + 2), r1);
    rhs(x, r0, p, k1);
    for (i = 0; i < NX; ++i) tmp[i] = x[i] + dt / 2 * k1[i];
    rhs(tmp, rm, p, k2);
    for (i = 0; i < NX; ++i) tmp[i] = x[i] + dt / 2 * k2[i];
    rhs(tmp, rm, p, k3);
    for (i = 0; i < NX; ++i) tmp[i] = x[i] + dt * k3[i];
    rhs(tmp, r1, p, k4);
    for (i = 0; i < NX; ++i) x[i] += dt / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
    for (i = 0; i < 4; ++i) r0[i] = r1[i];
  }
  return metrics_end(&M, metrics);
}

/* The same experiment around another hand-written loop with handwritten_simulate's contract (the
 * restructured one, expert_simulate of handwritten_expert.c, linked beside this file): the paper's
 * reference sampled at every half step into ref (2 n_steps + 1 rows of 4; the caller's buffer), the
 * loop, then the same metrics over its stored rows. Returns the rows, or -1 where the loop failed. */
typedef long (*loop_fn)(const double* x0, const double* ref, const double* p, double dt, long n_steps, long stride,
                        double* out);

long handwritten_run_with(loop_fn loop, const double* x0, const double* p, double dt, long n_steps, long stride,
                          double* ref, double* out, double* metrics) {
  metrics_t M;
  long j, row;
  for (j = 0; j <= 2 * n_steps; ++j) paper_ref(dt / 2 * (double)j, ref + 4 * j);
  if (loop(x0, ref, p, dt, n_steps, stride, out) != 0) return -1;
  metrics_start(&M);
  for (row = 0; row * stride <= n_steps; ++row) metrics_sample(&M, out + row * NX, ref + 8 * row * stride, p,
                                                               dt * (double)(row * stride));
  return metrics_end(&M, metrics);
}
