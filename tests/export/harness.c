/* Replays recorded ticks through an export named epcx (epc export --name epcx) and writes what
 * each query answered, for the tests to compare with the C++ runtime (tests/export/).
 *
 *   host:   harness TICKS RESULTS            (stdio)
 *   target: EPC_HARNESS_SEMIHOSTING defined: reads EPC_HARNESS_TICKS and writes
 *           EPC_HARNESS_RESULTS through ARM semihosting (qemu-system-arm -semihosting), and
 *           counts each query with a platform cycle counter (cortex_m4/startup.c).
 *
 * Tick file: 8 uint32 (magic "EPCT", version 1, sizeof(real), ticks, parameters per tick, nu,
 * max_candidates (low 16 bits; bit 16: the soft fallback on a miss, else the exact solve), the
 * candidate and cold budgets as two int16 (low, high)), then per tick a uint32
 * of flags (bit 0: reset the workspace first) and the parameters r, c, uref, gx, gu as reals.
 * Result file: 8 uint32 (magic "EPCR", version 1, sizeof(real), ticks, nu, blocks, calibration:
 * counter ticks of a 20000-instruction loop and of an empty measurement), then per tick u0 (nu
 * reals), 6 + blocks int32 (status, candidates_checked, blocks_hit, fallback_iterations,
 * clamped_bounds, rejected_field, the controller of each block or -1) and the uint32 counter ticks
 * of the query, and a trailer of 3 uint32 (magic "EPCS", the deepest stack use in bytes (0 on the
 * host), the checks a guarded export decided in double over the run). */
#include <stdint.h>

#include "epcx.h"

#define PARAMS (EPCX_N * EPCX_NX + EPCX_NX + EPCX_N * EPCX_NU + EPCX_MX + EPCX_MU)
#define INTS (6 + EPCX_NBLOCKS)

#ifdef EPC_HARNESS_SEMIHOSTING
int32_t semihost_open(const char* path, int32_t write);
int32_t semihost_read(int32_t handle, void* buffer, uint32_t bytes);
int32_t semihost_write(int32_t handle, const void* buffer, uint32_t bytes);
void semihost_close(int32_t handle);
void semihost_print(const char* text);
uint32_t cycle_counter(void);
uint32_t calibration_loop(void);
uint32_t stack_high_water(void);
#define IO_HANDLE int32_t
#define IO_OPEN(path, write) semihost_open(path, write)
#define IO_OK(h) ((h) >= 0)
#define IO_READ(h, buf, n) (semihost_read(h, buf, n) == 0)
#define IO_WRITE(h, buf, n) (semihost_write(h, buf, n) == 0)
#define IO_CLOSE(h) semihost_close(h)
#define PRINT(s) semihost_print(s)
#else
#include <stdio.h>
#define IO_HANDLE FILE*
#define IO_OPEN(path, write) fopen(path, (write) ? "wb" : "rb")
#define IO_OK(h) ((h) != NULL)
#define IO_READ(h, buf, n) (fread(buf, 1, n, h) == (size_t)(n))
#define IO_WRITE(h, buf, n) (fwrite(buf, 1, n, h) == (size_t)(n))
#define IO_CLOSE(h) fclose(h)
#define PRINT(s) fputs(s, stderr)
static uint32_t cycle_counter(void) {
  return 0u;
}
static uint32_t calibration_loop(void) {
  return 0u;
}
static uint32_t stack_high_water(void) {
  return 0u;
}
#endif

/* The harness's own state lives in static storage, as a flight controller would keep it. */
static epcx_workspace ws;
static epcx_real values[PARAMS];

static int32_t run(const char* ticks_path, const char* results_path) {
  uint32_t header[8];
  uint32_t out_header[8];
  uint32_t t, ticks, rechecks = 0u;
  int32_t rc = 0;
  epcx_options options = epcx_default_options();
  IO_HANDLE in = IO_OPEN(ticks_path, 0);
  IO_HANDLE out;
  if (!IO_OK(in)) {
    PRINT("harness: cannot open the tick file\n");
    return 1;
  }
  if (!IO_READ(in, header, sizeof header) || header[0] != 0x54435045u || header[1] != 1u ||
      header[2] != sizeof(epcx_real) || header[4] != PARAMS || header[5] != EPCX_NU) {
    PRINT("harness: the tick file does not match this export\n");
    IO_CLOSE(in);
    return 1;
  }
  ticks = header[3];
  options.max_candidates = (int32_t)(header[6] & 0xFFFFu);
  options.miss = (header[6] >> 16) & 1u ? EPCX_MISS_SOFT_FALLBACK : EPCX_MISS_SOLVE;
  options.candidate_budget = (int32_t)(int16_t)(header[7] & 0xFFFFu);
  options.cold_budget = (int32_t)(int16_t)(header[7] >> 16);
  out = IO_OPEN(results_path, 1);
  if (!IO_OK(out)) {
    PRINT("harness: cannot open the result file\n");
    IO_CLOSE(in);
    return 1;
  }
  out_header[0] = 0x52435045u;
  out_header[1] = 1u;
  out_header[2] = sizeof(epcx_real);
  out_header[3] = ticks;
  out_header[4] = EPCX_NU;
  out_header[5] = EPCX_NBLOCKS;
  out_header[6] = calibration_loop();
  {
    const uint32_t a = cycle_counter();
    const uint32_t b = cycle_counter();
    out_header[7] = (a - b) & 0xFFFFFFu;
  }
  if (!IO_WRITE(out, out_header, sizeof out_header)) rc = 1;
  epcx_workspace_init(&ws);
  for (t = 0; t < ticks && rc == 0; ++t) {
    uint32_t flags, before, after, count;
    int32_t ints[INTS];
    epcx_params p;
    epcx_real u0[EPCX_NU];
    epcx_result r;
    int32_t i, k = 0;
    if (!IO_READ(in, &flags, sizeof flags) || !IO_READ(in, values, sizeof values)) {
      rc = 1;
      break;
    }
    for (i = 0; i < EPCX_N * EPCX_NX; ++i) p.r[i] = values[k++];
    for (i = 0; i < EPCX_NX; ++i) p.c[i] = values[k++];
    for (i = 0; i < EPCX_N * EPCX_NU; ++i) p.uref[i] = values[k++];
    for (i = 0; i < EPCX_MX; ++i) p.gx[i] = values[k++];
    for (i = 0; i < EPCX_MU; ++i) p.gu[i] = values[k++];
    if (flags & 1u) epcx_reset(&ws);
    before = cycle_counter();
    r = epcx_query(&ws, &p, &options, u0);
    after = cycle_counter();
    rechecks += (uint32_t)r.rechecks;
    count = (before - after) & 0xFFFFFFu; /* SysTick counts down, 24 bits */
    ints[0] = r.status;
    ints[1] = r.candidates_checked;
    ints[2] = r.blocks_hit;
    ints[3] = r.fallback_iterations;
    ints[4] = r.clamped_bounds;
    ints[5] = r.rejected_field;
    for (i = 0; i < EPCX_NBLOCKS; ++i) ints[6 + i] = ws.used[i];
    if (!IO_WRITE(out, u0, sizeof u0) || !IO_WRITE(out, ints, sizeof ints) ||
        !IO_WRITE(out, &count, sizeof count))
      rc = 1;
  }
  {
    /* Trailer: the deepest stack use of the run (target only; 0 on the host), the rechecks. */
    const uint32_t trailer[3] = {0x53435045u, stack_high_water(), rechecks};
    if (rc == 0 && !IO_WRITE(out, trailer, sizeof trailer)) rc = 1;
  }
  IO_CLOSE(in);
  IO_CLOSE(out);
  if (rc != 0) PRINT("harness: a read or write failed\n");
  return rc;
}

#ifdef EPC_HARNESS_SEMIHOSTING
int main(void) {
  return (int)run(EPC_HARNESS_TICKS, EPC_HARNESS_RESULTS);
}
#else
int main(int argc, char** argv) {
  if (argc != 3) {
    PRINT("usage: harness TICKS RESULTS\n");
    return 2;
  }
  return (int)run(argv[1], argv[2]);
}
#endif
