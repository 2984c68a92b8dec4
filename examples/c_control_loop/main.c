/* A fixed-rate control loop on the generated diffdrive library (no Python).
 *
 * Every tick (100 Hz) the library's controller object (diffdrive_controller_step) reads the measured
 * q and q_dot, computes the torque of Theorem III.1 (eq. 13, here eq. 52) and advances what it owns
 * -- the reference robot q_r (eq. 33) and the estimates a_hat, theta_hat, p_hat (eqs. 14-16, here
 * 46-47, 53-55) -- by one explicit Euler step of the generated laws. It never sees the true parameters.
 *
 * On a robot, read_sensors() and apply_torque() talk to the hardware and wait_for_next_tick() sleeps
 * until the timer fires. Here the "robot" is the generated plant (eqs. 4-5, diffdrive_plant_rhs)
 * with the true parameters, integrated by RK4 at 1 ms with the torque held over the tick.
 *
 * The values are the paper's experiment (Section IV-D, as fixed in nhcodegen's fukao2000 scenario):
 * the robot starts 0.5 m beside the reference, with the estimates between 0.1 and 4 times the truth.
 *
 * Usage: control_loop [t_end]   (default 60 s); prints t, e1, e2, e3, |e| every 0.5 s.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "diffdrive.h"

typedef diffdrive_real real;

#define TICK 0.01          /* controller period, s (100 Hz) */
#define PLANT_SUBSTEPS 10  /* the simulated robot: RK4 at TICK / 10 = 1 ms */
#define PRINT_EVERY 50     /* ticks between printed lines (0.5 s) */
#define PI 3.14159265358979323846

/* the sizes this program is written for: a different diffdrive.h stops the build here */
typedef char check_sizes[(DIFFDRIVE_N_Q == 5 && DIFFDRIVE_N_NU == 2 && DIFFDRIVE_N_TAU == 2 &&
                          DIFFDRIVE_N_PHYSICAL == 8 && DIFFDRIVE_N_DESIGN == 9 && DIFFDRIVE_N_A == 2 &&
                          DIFFDRIVE_N_THETA == 4 && DIFFDRIVE_N_P == 3 && DIFFDRIVE_N_ESTIMATE == 9) ? 1 : -1];

/* PHYSICAL_NAMES: b, d, r, m_c, m_w, I_c, I_w, I_m -- the real robot's, unknown to the controller */
static const real physical_true[DIFFDRIVE_N_PHYSICAL] = {0.75, 0.3, 0.15, 30.0, 1.0, 15.625, 0.005, 0.0025};
/* DESIGN_NAMES: K1, K2, K3, k_d, gamma1, gamma2, gamma, lambda, delta */
static const real design[DIFFDRIVE_N_DESIGN] = {5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 0.5};

/* The paper's reference inputs (Section IV-D) and their exact time derivatives. */
static void reference(double t, real u_r[2], real u_r_dot[2]) {
  double v = 0.5, vd = 0.0, w = 0.0, wd = 0.0;
  if (t < 5.0) {
    v = 0.25 * (1.0 - cos(PI * t / 5.0));
    vd = 0.25 * PI / 5.0 * sin(PI * t / 5.0);
  } else if (t < 20.0) {
  } else if (t < 25.0 || (t >= 35.0 && t < 40.0)) {
    v = 0.25 * (1.0 + cos(PI * t / 5.0));
    vd = -0.25 * PI / 5.0 * sin(PI * t / 5.0);
  } else if (t < 35.0) {
    double sign = t < 30.0 ? -1.0 : 1.0;
    v = 0.15 * PI * (1.0 - cos(2.0 * PI * t / 5.0));
    vd = 0.15 * PI * 2.0 * PI / 5.0 * sin(2.0 * PI * t / 5.0);
    w = sign * v / 1.5;
    wd = sign * vd / 1.5;
  }
  u_r[0] = (real)v;
  u_r[1] = (real)w;
  u_r_dot[0] = (real)vd;
  u_r_dot[1] = (real)wd;
}

/* ---- the simulated robot (stands in for the hardware) ---- */
typedef struct {
  real state[DIFFDRIVE_N_Q + DIFFDRIVE_N_NU]; /* (q, nu) */
  real tau[DIFFDRIVE_N_TAU];                  /* the torque being applied */
} robot_t;

static void robot_advance(robot_t* robot, real dt) {
  enum { N = DIFFDRIVE_N_Q + DIFFDRIVE_N_NU };
  real k[4][N], tmp[N];
  int s, i;
  for (s = 0; s < PLANT_SUBSTEPS; ++s) {
    diffdrive_plant_rhs(robot->state, robot->tau, physical_true, k[0]);
    for (i = 0; i < N; ++i) tmp[i] = robot->state[i] + dt / 2 * k[0][i];
    diffdrive_plant_rhs(tmp, robot->tau, physical_true, k[1]);
    for (i = 0; i < N; ++i) tmp[i] = robot->state[i] + dt / 2 * k[1][i];
    diffdrive_plant_rhs(tmp, robot->tau, physical_true, k[2]);
    for (i = 0; i < N; ++i) tmp[i] = robot->state[i] + dt * k[2][i];
    diffdrive_plant_rhs(tmp, robot->tau, physical_true, k[3]);
    for (i = 0; i < N; ++i) robot->state[i] += dt / 6 * (k[0][i] + 2 * k[1][i] + 2 * k[2][i] + k[3][i]);
  }
}

/* The sensors: q (odometry / localization) and q_dot = S(q) nu (the wheel encoders' rates). */
static void read_sensors(const robot_t* robot, real q[DIFFDRIVE_N_Q], real q_dot[DIFFDRIVE_N_Q]) {
  real S[DIFFDRIVE_N_Q * DIFFDRIVE_N_NU];
  int i, j;
  for (i = 0; i < DIFFDRIVE_N_Q; ++i) q[i] = robot->state[i];
  diffdrive_S(q, physical_true, S);
  for (i = 0; i < DIFFDRIVE_N_Q; ++i) {
    q_dot[i] = 0;
    for (j = 0; j < DIFFDRIVE_N_NU; ++j) q_dot[i] += S[i * DIFFDRIVE_N_NU + j] * robot->state[DIFFDRIVE_N_Q + j];
  }
}

static void apply_torque(robot_t* robot, const real tau[DIFFDRIVE_N_TAU]) {
  robot->tau[0] = tau[0];
  robot->tau[1] = tau[1];
}

static void wait_for_next_tick(robot_t* robot) { robot_advance(robot, (real)(TICK / PLANT_SUBSTEPS)); }

int main(int argc, char** argv) {
  double t_end = argc > 1 ? atof(argv[1]) : 60.0;
  long n_ticks = (long)(t_end / TICK + 0.5), k;
  /* the robot 0.5 m to the right of the reference, at rest */
  robot_t robot = {{0.0, -0.5, 0.0, 0.0, 0.0, 0.0, 0.0}, {0.0, 0.0}};
  /* the controller's initial state: q_r (x_r, y_r, phi_r), a_hat, theta_hat, p_hat */
  static const real x0[3 + DIFFDRIVE_N_ESTIMATE] = {0.0, 0.0, 0.0, 3.3333333333333335, 2.5,
                                                    0.15, 0.2, 0.15, 0.2, 0.037955, -0.0582, 0.27};
  diffdrive_controller ctrl;
  real measurement[2 * DIFFDRIVE_N_Q], u_r[2], u_r_dot[2], tau[DIFFDRIVE_N_TAU], e[3];
  real* q = measurement;
  real* q_dot = measurement + DIFFDRIVE_N_Q;
  if (!(t_end > 0.0)) {
    fprintf(stderr, "control_loop: error: t_end must be a positive number of seconds, got '%s'\n", argv[1]);
    return 2;
  }
  diffdrive_controller_init(&ctrl, design, x0);
  printf("# t e1 e2 e3 |e|\n");
  for (k = 0; k <= n_ticks; ++k) {
    double t = k * TICK;
    read_sensors(&robot, q, q_dot);
    if (k % PRINT_EVERY == 0 || k == n_ticks) {
      diffdrive_errors(q, ctrl.q_r, design, e);
      printf("%.2f %.6f %.6f %.6f %.6f\n", t, (double)e[0], (double)e[1], (double)e[2],
             sqrt((double)(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])));
    }
    if (k == n_ticks) break;
    reference(t, u_r, u_r_dot);
    if (diffdrive_controller_step(&ctrl, measurement, u_r, u_r_dot, (real)TICK, tau) != 0) {
      fprintf(stderr, "control_loop: error: the controller's torque or state became non-finite\n");
      return 1;
    }
    apply_torque(&robot, tau);
    wait_for_next_tick(&robot);
  }
  if (robot.state[0] != robot.state[0]) {
    fprintf(stderr, "control_loop: error: the state became non-finite\n");
    return 1;
  }
  return 0;
}
