/* Runs the generated closed loop of the two-wheeled robot for 2 s from C alone (no Python):
 * used by the tests to build under strict warnings, as float, and with the sanitizers. */
#include <math.h>
#include <stdio.h>

#include "diffdrive.h"

#define NSTEPS 2000

int main(void) {
  static diffdrive_real ref[(2 * NSTEPS + 1) * DIFFDRIVE_N_REF];
  static diffdrive_real out[(NSTEPS / 100 + 1) * DIFFDRIVE_N_STATE];
  const diffdrive_real params[DIFFDRIVE_N_PARAM] = {0.75, 0.3, 0.15, 30.0, 1.0, 15.625, 0.005, 0.0025,
                                                    5, 5, 5, 5, 5, 5, 5, 5, 0.5};
  diffdrive_real x0[DIFFDRIVE_N_STATE] = {0};
  diffdrive_real tau[2];
  long k, rc;
  int i;
  x0[1] = -0.5;
  x0[10] = 3.3333333333333335; x0[11] = 2.5;
  x0[12] = 0.15; x0[13] = 0.2; x0[14] = 0.15; x0[15] = 0.2;
  x0[16] = 0.037955; x0[17] = -0.0582; x0[18] = 0.27;
  for (k = 0; k <= 2 * NSTEPS; ++k) {
    double t = k * 0.0005;
    ref[k * 4 + 0] = 0.25 * (1 - cos(M_PI * t / 5));
    ref[k * 4 + 1] = 0;
    ref[k * 4 + 2] = 0.25 * M_PI / 5 * sin(M_PI * t / 5);
    ref[k * 4 + 3] = 0;
  }
  rc = diffdrive_simulate(x0, ref, params, 0.001, NSTEPS, 100, NULL, out);
  if (rc != 0) { printf("simulate failed: %ld\n", rc); return 1; }
  for (i = 0; i < DIFFDRIVE_N_STATE; ++i) {
    if (!isfinite(out[(NSTEPS / 100) * DIFFDRIVE_N_STATE + i])) { printf("non-finite state %d\n", i); return 1; }
  }
  {
    const diffdrive_real* x = out + (NSTEPS / 100) * DIFFDRIVE_N_STATE;
    diffdrive_tau(x, x, x + 5, x + 7, x + 10, x + 12, x + 16, ref, ref + 2, params + 8, tau);
  }
  printf("ok x=%.6f y=%.6f tau_r=%.6f\n", (double)out[(NSTEPS / 100) * DIFFDRIVE_N_STATE],
         (double)out[(NSTEPS / 100) * DIFFDRIVE_N_STATE + 1], (double)tau[0]);
  return 0;
}
