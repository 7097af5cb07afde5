/* flight_loop.c -- a fixed-rate position loop calling an exported controller database.
 *
 * The loop a flight controller runs at 100 Hz: read the state estimate, form the run-time
 * parameters theta in deviation coordinates about it, query, hand the acceleration command to
 * the attitude controller. Here the vehicle is the model's own double integrator and a tick
 * does not wait, so the example runs anywhere; on a target, replace the platform_* functions
 * by the flight stack's timer, state estimate and attitude setpoint (docs/export.md).
 *
 * Build, for an outer-loop database exported under the default name epc_db:
 *   epc export DB.h5 -o gen --precision float
 *   cc -std=c99 -O2 -Igen flight_loop.c gen/epc_db.c gen/epc_db_data.c -lm -o flight_loop
 *   ./flight_loop [TICKS]
 */
#include <stdio.h>
#include <stdlib.h>

#include "epc_db.h"

#if EPC_DB_NX != 6 || EPC_DB_NU != 3
#error "flight_loop.c flies outer-loop databases (state [p; v], input a)"
#endif

typedef epc_db_real real;

#define PERIOD ((real)0.01) /* control period [s] */

/* Everything the loop keeps lives in static storage: no heap, and the workspace (several
 * kilobytes) is not on the stack. */
static epc_db_workspace ws;
static epc_db_params theta;

/* ---- the platform: a simulated vehicle (the model's double integrator at the control period) */
static real state[6];

static void platform_wait_for_tick(void) { /* a timer interrupt or an RTOS delay on a target */
}

static void platform_read_state(real x[6]) {
  int i;
  for (i = 0; i < 6; ++i) x[i] = state[i];
}

static void platform_command_acceleration(const real a[3]) {
  int i;
  for (i = 0; i < 3; ++i) {
    state[i] += PERIOD * state[3 + i] + (real)0.5 * PERIOD * PERIOD * a[i];
    state[3 + i] += PERIOD * a[i];
  }
}

/* ---- the mission: hover setpoints, one every 4 s */
static void setpoint(real t, real p[3]) {
  static const real points[4][3] = {{1, 0, 1}, {1, 2, 1.5f}, {-1, 1, 0.5f}, {0, 0, 1}};
  const int k = ((int)(t / (real)4)) % 4;
  p[0] = points[k][0];
  p[1] = points[k][1];
  p[2] = points[k][2];
}

int main(int argc, char** argv) {
  const long ticks = argc > 1 ? atol(argv[1]) : 1400;
  const epc_db_options options = epc_db_default_options();
  long answered[4] = {0, 0, 0, 0};
  int worst_checks = 0, worst_fallback = 0;
  real x[6], u[3], p_ref[3];
  long tick;
  int k, i;

  epc_db_workspace_init(&ws);
  epc_db_nominal_params(&theta);
  for (tick = 0; tick < ticks; ++tick) {
    const real t = (real)tick * PERIOD;
    epc_db_result r;
    platform_wait_for_tick();
    platform_read_state(x);
    /* theta about the current state: c and gx from the model, then the reference horizon
     * r_k = reference(t + k dt) - x and the feedforward uref (zero for a hover setpoint). */
    epc_db_state_terms(x, &theta);
    for (k = 0; k < EPC_DB_N; ++k) {
      setpoint(t + (real)(k + 1) * (real)EPC_DB_DT, p_ref);
      for (i = 0; i < 3; ++i) {
        theta.r[6 * k + i] = p_ref[i] - x[i];
        theta.r[6 * k + 3 + i] = -x[3 + i];
        theta.uref[3 * k + i] = 0;
      }
    }
    r = epc_db_query(&ws, &theta, &options, u);
    platform_command_acceleration(u);
    ++answered[r.status];
    if (r.candidates_checked > worst_checks) worst_checks = r.candidates_checked;
    if (r.fallback_iterations > worst_fallback) worst_fallback = r.fallback_iterations;
  }
  platform_read_state(x);
  setpoint((real)ticks * PERIOD, p_ref);
  printf(
      "flight_loop: %ld ticks: %ld database, %ld fallback, %ld last resort, %ld rejected; "
      "at most %d checks and %d fallback steps in a tick; position (%.3f %.3f %.3f), "
      "setpoint (%.3f %.3f %.3f)\n",
      ticks, answered[0], answered[1], answered[2], answered[3], worst_checks, worst_fallback,
      (double)x[0], (double)x[1], (double)x[2], (double)p_ref[0], (double)p_ref[1],
      (double)p_ref[2]);
  return answered[2] + answered[3] == 0 ? 0 : 1;
}
