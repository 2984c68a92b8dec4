/* The two-wheeled robot's closed loop (Fukao et al. 2000, eqs. 41-55) in a scalar RK4 loop written by hand
 * a second time, by someone who had not read handwritten_loop.c and set out to make it as fast as they
 * could: the benchmarks' stronger hand-written baseline. Same contract as handwritten_simulate (state order
 * x y phi theta_r theta_l nu1 nu2 x_r y_r phi_r a1 a2 th11 th12 th21 th22 p1 p2 p3, the reference at
 * every half step), its final state within about 1e-12 of the generated loop's (benchmarks/run.py
 * checks it). What makes it about twice as fast as handwritten_loop.c:
 * - internally a linear change of coordinates, which RK4 commutes with: theta_r + theta_l and
 *   theta_r - theta_l, sigma = nu1 + nu2 and delta = nu1 - nu2, pp = p1 + p2 and pm = p1 - p2; then
 *   M_bar = [[A, B], [B, A]] decouples into two divisions by constants, and sigma', delta' are short
 *   polynomials in sigma and delta whose coefficients depend on the pose, reference and estimates;
 * - everything that depends on the parameters alone computed once per run;
 * - cos and sin of phi and phi_r at the RK4 stages from their start-of-step values rotated by the
 *   stage's small increment (Taylor series of sin h and cos h, exact sin and cos when |h| >= 1e-2);
 *   sin and cos of phi exactly at every RESYNC-th step (1: every step), of phi_r whenever it changed.
 * A loop shaped for this one robot by hand; the generated code computes the closed loop as derived. */
#include <math.h>
#include <string.h>

#ifndef RESYNC
#define RESYNC 1
#endif

enum { PX, PY, PPHI, TS, TD, SG, DL, XR, YR, PHR, A1, A2, T11, T12, T21, T22, PP, PM, P3, NX };

typedef struct {
  double hr, rb, K1, K2, K3, kd, g1, g2K2, g2K2sq, idel, del, lam, lamK2, iK2, gam, p3rb, iApB, iAmB, K1hr, m2g;
} pre_t;

static inline void rot(double c, double s, double h, double ang, double* c2, double* s2) {
  if (fabs(h) < 1e-2) {
    double h2 = h * h;
    double sh = h - h * h2 * (1.0 / 6.0) * (1.0 - h2 * (1.0 / 20.0));
    double ch = 1.0 - h2 * 0.5 * (1.0 - h2 * (1.0 / 12.0) * (1.0 - h2 * (1.0 / 30.0)));
    *c2 = c * ch - s * sh;
    *s2 = s * ch + c * sh;
  } else {
    *c2 = cos(ang);
    *s2 = sin(ang);
  }
}

static inline void rhs(const pre_t* restrict P, const double* restrict X, double c, double s, double cr,
                       double sr, const double* restrict u, double* restrict k) {
  const double sg = X[SG], dl = X[DL], a1 = X[A1], a2 = X[A2];
  const double vr = u[0], wr = u[1], vd = u[2], wd = u[3];
  const double dx = X[XR] - X[PX], dy = X[YR] - X[PY];
  const double e1 = c * dx + s * dy, e2 = c * dy - s * dx;
  const double cd = c * cr + s * sr, sd = s * cr - c * sr;
  const double sdK = sd * P->iK2;
  const double al = P->K1 * e1 + vr * cd;
  const double be = (wr - P->K3 * sd) + P->K2 * vr * e2;
  const double U = a1 * al, W = a2 * be;
  const double a1d = P->g1 * al * e1;
  const double bsd = be * sd;
  double a2d = -P->g2K2 * bsd;
  if (!(P->del < a2)) {
    double t = 1.0 - a2 * P->idel;
    a2d += t * t * (1.0 + P->g2K2sq * bsd * bsd);
  }
  /* d(alpha)/dt = C0 + Cd delta + Cs sigma, d(beta)/dt = D0 + Dd delta */
  const double C0 = (P->K1 * vr + vd) * cd + vr * sd * wr;
  const double Cd = P->rb * (P->K1 * e2 - vr * sd);
  const double D0 = (wd + P->K3 * cd * wr) + P->K2 * (vd * e2 - vr * vr * sd);
  const double Dd = -P->rb * (P->K3 * cd + P->K2 * vr * e1);
  const double pp = X[PP], pm = X[PM], p3 = X[P3];
  /* Pp = P0 + Pd delta + Ps sigma, Q = Q0 + Qd delta */
  const double P0 = a1d * al + a1 * C0, Pd = a1 * Cd, Ps = -a1 * P->K1hr;
  const double Q0 = a2d * be + a2 * D0, Qd = a2 * Dd;
  const double t11 = X[T11], t12 = X[T12], t21 = X[T21], t22 = X[T22];
  /* f1 + f2 and f1 - f2 (f = tau - V_bar nu) */
  const double Es = 2.0 * (P->kd * U + pp * P0) + (t11 + t21) * e1 + (t22 - t12) * sdK;
  const double as = 2.0 * pp * Ps - P->kd;
  const double bs = 2.0 * (pp * Pd - p3 * P->rb * W);
  const double Ed = 2.0 * (P->kd * W + pm * Q0) + (t11 - t21) * e1 - (t12 + t22) * sdK;
  const double bd = 2.0 * (pm * Qd + p3 * P->rb * U) - P->kd;
  const double Fs = (Es + as * sg) + dl * (bs + P->p3rb * dl);
  const double Fd = (Ed + bd * dl) - P->p3rb * dl * sg;
  const double phid = P->rb * dl, hs = P->hr * sg;
  const double Pp = (P0 + Pd * dl) + Ps * sg, Q = Q0 + Qd * dl;
  const double zs = sg - 2.0 * U, zd = dl - 2.0 * W;
  const double z1 = 0.5 * (zs + zd), z2 = 0.5 * (zs - zd);
  k[PX] = hs * c;
  k[PY] = hs * s;
  k[PPHI] = phid;
  k[TS] = sg;
  k[TD] = dl;
  k[SG] = Fs * P->iApB;
  k[DL] = Fd * P->iAmB;
  k[XR] = vr * cr;
  k[YR] = vr * sr;
  k[PHR] = wr;
  k[A1] = a1d;
  k[A2] = a2d;
  k[T11] = -P->lam * z1 * e1;
  k[T12] = P->lamK2 * z1 * sd;
  k[T21] = -P->lam * z2 * e1;
  k[T22] = -P->lamK2 * z2 * sd;
  k[PP] = P->m2g * Pp * zs;
  k[PM] = P->m2g * Q * zd;
  k[P3] = P->gam * phid * (W * zs - U * zd);
}

static inline void store(const double* X, double* o) {
  o[0] = X[PX]; o[1] = X[PY]; o[2] = X[PPHI];
  o[3] = 0.5 * (X[TS] + X[TD]); o[4] = 0.5 * (X[TS] - X[TD]);
  o[5] = 0.5 * (X[SG] + X[DL]); o[6] = 0.5 * (X[SG] - X[DL]);
  for (int i = 7; i < 16; ++i) o[i] = X[i];
  o[16] = 0.5 * (X[PP] + X[PM]); o[17] = 0.5 * (X[PP] - X[PM]); o[18] = X[P3];
}

long expert_simulate(const double* x0, const double* ref, const double* p, double dt, long n_steps, long stride,
                 double* out) {
  if (n_steps < 0 || stride < 1 || !out || !x0 || !ref || !p) return 1;
  pre_t P;
  const double b = p[0], d = p[1], r = p[2], mc = p[3], mw = p[4], Ic = p[5], Iw = p[6], Im = p[7];
  const double r2 = r * r;
  const double J = (Ic + 2.0 * Im + d * d * mc) * r2 / (4.0 * b * b);
  const double A = Iw + mw * r2 + 0.25 * mc * r2 + J, B = 0.25 * mc * r2 - J;
  P.hr = 0.5 * r; P.rb = r / (2.0 * b);
  P.K1 = p[8]; P.K2 = p[9]; P.K3 = p[10]; P.kd = p[11]; P.g1 = p[12];
  P.g2K2 = p[13] / p[9]; P.g2K2sq = P.g2K2 * P.g2K2; P.gam = p[14]; P.m2g = -2.0 * p[14];
  P.lam = p[15]; P.lamK2 = p[15] / p[9];
  P.del = p[16]; P.idel = 1.0 / p[16]; P.iK2 = 1.0 / p[9];
  P.p3rb = (d * mc * r2 / (2.0 * b)) * P.rb;
  P.iApB = 1.0 / (A + B); P.iAmB = 1.0 / (A - B);
  P.K1hr = P.K1 * P.hr;
  const double h2 = 0.5 * dt, h6 = dt / 6.0, h3 = dt / 3.0;
  double X[NX], Y[NX], k[NX], acc[NX];
  memcpy(X, x0, sizeof X);
  X[TS] = x0[3] + x0[4]; X[TD] = x0[3] - x0[4];
  X[SG] = x0[5] + x0[6]; X[DL] = x0[5] - x0[6];
  X[PP] = x0[16] + x0[17]; X[PM] = x0[16] - x0[17];
  memcpy(out, x0, NX * sizeof(double));
  double* o = out + NX;
  double key = X[PHR], cr0 = cos(X[PHR]), sr0 = sin(X[PHR]);
  double c0 = cos(X[PPHI]), s0 = sin(X[PPHI]);
  long next = stride;
  int sync = RESYNC;
  for (long step = 0; step < n_steps; ++step) {
    const double* u0 = ref + 8 * step;
    const double* um = u0 + 4;
    const double* u1 = u0 + 8;
    double c, s, cr, sr;
    if (--sync == 0) { sync = RESYNC; c0 = cos(X[PPHI]); s0 = sin(X[PPHI]); }
    if (X[PHR] != key) { key = X[PHR]; cr0 = cos(key); sr0 = sin(key); }
    rhs(&P, X, c0, s0, cr0, sr0, u0, k);
    for (int i = 0; i < NX; ++i) { acc[i] = k[i]; Y[i] = X[i] + h2 * k[i]; }
    rot(c0, s0, h2 * k[PPHI], Y[PPHI], &c, &s);
    if (Y[PHR] == key) { cr = cr0; sr = sr0; } else rot(cr0, sr0, h2 * k[PHR], Y[PHR], &cr, &sr);
    rhs(&P, Y, c, s, cr, sr, um, k);
    for (int i = 0; i < NX; ++i) { acc[i] += 2.0 * k[i]; Y[i] = X[i] + h2 * k[i]; }
    rot(c0, s0, h2 * k[PPHI], Y[PPHI], &c, &s);
    if (Y[PHR] == key) { cr = cr0; sr = sr0; } else rot(cr0, sr0, h2 * k[PHR], Y[PHR], &cr, &sr);
    rhs(&P, Y, c, s, cr, sr, um, k);
    for (int i = 0; i < NX; ++i) { acc[i] += 2.0 * k[i]; Y[i] = X[i] + dt * k[i]; }
    rot(c0, s0, dt * k[PPHI], Y[PPHI], &c, &s);
    if (Y[PHR] == key) { cr = cr0; sr = sr0; } else rot(cr0, sr0, dt * k[PHR], Y[PHR], &cr, &sr);
    rhs(&P, Y, c, s, cr, sr, u1, k);
    for (int i = 0; i < NX; ++i) acc[i] += k[i];
    const double hphi = h6 * acc[PPHI];
    for (int i = 0; i < NX; ++i) X[i] += h6 * acc[i];
#if RESYNC > 1
    if (sync != 1) { double cn, sn; rot(c0, s0, hphi, X[PPHI], &cn, &sn); c0 = cn; s0 = sn; }
#else
    (void)hphi; (void)h3;
#endif
    if (step + 1 == next) {
      next += stride;
      store(X, o);
      double chk = 0.0;
      for (int i = 0; i < NX; ++i) chk += o[i] * 0.0;
      o += NX;
      if (chk != chk) return -(step + 1);
    }
  }
  return 0;
}
