/* The controller object's refusals and its float summation (tests/codegen/test_c_build.py builds this in
 * both precisions): prints the return codes of bad calls, then q_r after 60 s at 1 kHz on a circle
 * (v_r = 0.4 m/s, w_r = 0.2 rad/s, from the origin heading along x), which is exactly
 * (2 sin(12), 2 (1 - cos(12))); a float build's plain sum drifted 1 cm from it, a compensated one does not. */
#include <math.h>
#include <stdio.h>

#include "diffdrive.h"

int main(void) {
  diffdrive_controller ctl;
  diffdrive_real design[DIFFDRIVE_N_DESIGN] = {5, 5, 5, 5, 5, 5, 5, 5, 0.5};
  diffdrive_real x0[DIFFDRIVE_N_STATE - DIFFDRIVE_N_PLANT_STATE] = {0};
  diffdrive_real meas[2 * DIFFDRIVE_N_Q] = {0};
  diffdrive_real u_r[2] = {(diffdrive_real)0.4, (diffdrive_real)0.2}, u_r_dot[2] = {0, 0}, tau[DIFFDRIVE_N_TAU];
  diffdrive_real state[DIFFDRIVE_N_PLANT_STATE] = {0}, physical[DIFFDRIVE_N_PHYSICAL] = {0};
  long k;
  x0[3] = (diffdrive_real)6.7; /* a_hat: the true values, away from the projection */
  x0[4] = 5;
  printf("%d %d\n", diffdrive_controller_init(NULL, design, x0), diffdrive_controller_init(&ctl, NULL, x0));
  diffdrive_controller_init(&ctl, design, x0);
  printf("%d %d %d %d", diffdrive_controller_step(NULL, meas, u_r, u_r_dot, (diffdrive_real)0.001, tau),
         diffdrive_controller_step(&ctl, meas, u_r, u_r_dot, 0, tau),
         diffdrive_controller_step(&ctl, meas, u_r, u_r_dot, (diffdrive_real)-0.001, tau),
         diffdrive_controller_step(&ctl, NULL, u_r, u_r_dot, (diffdrive_real)0.001, tau));
  ctl.leakage = -1;
  printf(" %d", diffdrive_controller_step(&ctl, meas, u_r, u_r_dot, (diffdrive_real)0.001, tau));
  ctl.leakage = 0;
  printf(" %ld\n", diffdrive_plant_advance(NULL, tau, physical, (diffdrive_real)0.001, 1, state));
  ctl.adaptation = 0; /* the estimates held: only q_r moves, by the reference kinematics */
  for (k = 0; k < 60000; ++k) diffdrive_controller_step(&ctl, meas, u_r, u_r_dot, (diffdrive_real)0.001, tau);
  printf("%.9g %.9g\n", (double)ctl.q_r[0] - 2 * sin(12.0), (double)ctl.q_r[1] - 2 * (1 - cos(12.0)));
  return 0;
}
