/* The non-finite checks of the generated library hold when it is built with -ffast-math: a NaN
 * in the measurement makes diffdrive_controller_step return 1, and a NaN state makes
 * diffdrive_simulate return -1 (tests/codegen/test_c_build.py builds this at -O2 -ffast-math). */
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "diffdrive.h"

/* a quiet NaN made from its bits: under -ffast-math the compiler may fold 0 / 0 (x / x = 1) */
static diffdrive_real nan_bits(void) {
  diffdrive_real v;
#if DIFFDRIVE_REAL_IS_FLOAT
  const uint32_t u = UINT32_C(0x7fc00000);
#else
  const uint64_t u = UINT64_C(0x7ff8000000000000);
#endif
  memcpy(&v, &u, sizeof v);
  return v;
}

int main(void) {
  diffdrive_controller ctl;
  diffdrive_real design[DIFFDRIVE_N_DESIGN] = {5, 5, 5, 5, 5, 5, 5, 5, 0.5};
  diffdrive_real x0[DIFFDRIVE_N_STATE] = {0};
  diffdrive_real meas[2 * DIFFDRIVE_N_Q] = {0};
  diffdrive_real u_r[2] = {0.5, 0}, u_r_dot[2] = {0, 0}, tau[DIFFDRIVE_N_TAU];
  diffdrive_real ref[3 * DIFFDRIVE_N_REF] = {0}, params[DIFFDRIVE_N_PARAM] = {0}, out[2 * DIFFDRIVE_N_STATE];
  int ok_rc, nan_rc;
  long sim_rc;
  x0[DIFFDRIVE_N_PLANT_STATE + 3] = 6.7; /* a_hat: the true values, away from the projection */
  x0[DIFFDRIVE_N_PLANT_STATE + 4] = 5.0;
  diffdrive_controller_init(&ctl, design, x0 + DIFFDRIVE_N_PLANT_STATE);
  ok_rc = diffdrive_controller_step(&ctl, meas, u_r, u_r_dot, (diffdrive_real)0.001, tau);
  meas[0] = nan_bits();
  nan_rc = diffdrive_controller_step(&ctl, meas, u_r, u_r_dot, (diffdrive_real)0.001, tau);
  memset(x0, 0, sizeof x0);
  x0[0] = nan_bits();
  sim_rc = diffdrive_simulate(x0, ref, params, (diffdrive_real)0.001, 1, 1, NULL, out);
  printf("%d %d %ld\n", ok_rc, nan_rc, sim_rc);
  return 0;
}
