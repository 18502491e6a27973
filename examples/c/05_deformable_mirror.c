/* 05: a deformable mirror through the C API (pihyst/pihyst.h): 3,368 actuators, each with its
 * own model, compensated one frame at a time by a pihyst_bank. The C++ version is
 * examples/cpp/05_deformable_mirror.cpp, the Python one examples/python/05_deformable_mirror.py:
 * the same models and strokes (splitmix64, seed 3368), the same printed numbers (test
 * Examples.DeformableMirrorVersionsAgree).
 * The models: the identified Section III-D model (configs/models/tan2009-sec3d.toml) with a
 * per-actuator spread of +-10 % in the weights of plays 2-11, each given to the bank as a
 * model file's text. The set-points: three sinusoids of random period 15-300 frames and
 * phase per actuator, in 35-85 % of its reachable stroke. Each frame: pihyst_bank_step
 * (timed), then every actuator moves with the input applied; an actuator is the model run
 * forward here (eq 1-5 of docs/math.md: plays, their weighted sum, the dead zones).
 * Printed: the per-frame latency percentiles and the open-loop hysteresis error with the
 * bank and without it (z mapped linearly onto the input range). `--frames N`: N frames
 * instead of 2,000 (the tests). Build: cc 05_deformable_mirror.c $(pkg-config --cflags --libs pihyst) -lm */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <pihyst/pihyst.h>

enum { C = 3368, PLAYS = 12, DEAD_ZONES = 3 };
static const double play_r[PLAYS] = {0.0, 0.05, 0.1, 0.2, 0.4, 0.8, 1.2, 1.6, 2.4, 3.2, 4.0, 5.0};
static const double play_w[PLAYS] = {-1.6030, 2.1478, 4.3923, -3.2764, 0.7664, 0.1845,
                                     0.2283,  0.3222, 0.3515, 0.2176,  0.1358, -0.3989};
static const double dz_d[DEAD_ZONES] = {0.0, 8.0, 12.0};
static const double dz_w[DEAD_ZONES] = {0.48538, -0.02548, -0.01384};
static const double x_min = 0.0, x_max = 10.0;

/* splitmix64, as the C++ and Python versions: [0, 1) */
static uint64_t rng_state = 3368;
static double uniform(void) {
  uint64_t v = (rng_state += 0x9E3779B97F4A7C15ull);
  v = (v ^ (v >> 30)) * 0xBF58476D1CE4E5B9ull;
  v = (v ^ (v >> 27)) * 0x94D049BB133111EBull;
  v ^= v >> 31;
  return (double)(v >> 11) * 0x1.0p-53;
}

/* One actuator: the model forward from its initial (zero) play states. */
typedef struct {
  double w[PLAYS], p[PLAYS];
} actuator;

static double play(double x, double r, double prev) { /* eq (1) */
  const double lo = x - r, hi = x + r;
  return fmax(lo, fmin(hi, prev));
}

static double actuator_step(actuator *a, double x) {
  double y = 0, z = 0;
  for (int k = 0; k < PLAYS; ++k) {
    a->p[k] = play(x, play_r[k], a->p[k]);
    y += a->w[k] * a->p[k]; /* eq (3) */
  }
  for (int j = 0; j < DEAD_ZONES; ++j) z += dz_w[j] * (dz_d[j] > 0 ? fmax(y - dz_d[j], 0.0) : y); /* eq (4) */
  return z;
}

static char *model_text(const double *w) {
  char *t = malloc(2048);
  if (!t) return NULL;
  int n = sprintf(t, "[play]\nthresholds = [");
  for (int k = 0; k < PLAYS; ++k) n += sprintf(t + n, "%s%.17g", k ? ", " : "", play_r[k]);
  n += sprintf(t + n, "]\nweights = [");
  for (int k = 0; k < PLAYS; ++k) n += sprintf(t + n, "%s%.17g", k ? ", " : "", w[k]);
  n += sprintf(t + n, "]\n[dead_zone]\nthresholds = [");
  for (int j = 0; j < DEAD_ZONES; ++j) n += sprintf(t + n, "%s%.17g", j ? ", " : "", dz_d[j]);
  n += sprintf(t + n, "]\nweights = [");
  for (int j = 0; j < DEAD_ZONES; ++j) n += sprintf(t + n, "%s%.17g", j ? ", " : "", dz_w[j]);
  sprintf(t + n, "]\n[input]\nmin = %.17g\nmax = %.17g\n", x_min, x_max);
  return t;
}

static int by_value(const void *a, const void *b) {
  const double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

static int fail(const char *what, int rc) {
  fprintf(stderr, "%s: %s (%s)\n", what, pihyst_error_text(rc), pihyst_last_error());
  return 1;
}

int main(int argc, char **argv) {
  size_t frames = 2000;
  const int flag = argc == 3 && strcmp(argv[1], "--frames") == 0;
  if (flag) frames = strtoul(argv[2], NULL, 10);
  if ((argc != 1 && !flag) || frames <= 100) {
    fprintf(stderr, "usage: %s [--frames N]  (N > 100)\n", argv[0]);
    return 2;
  }

  /* One identified model, spread per actuator; as model file text for the bank. */
  static actuator mirror[C], uncompensated[C];
  static char *texts[C];
  static double z_lo[C], z_hi[C];
  for (size_t c = 0; c < C; ++c) {
    double w[PLAYS];
    for (int k = 0; k < PLAYS; ++k) w[k] = play_w[k];
    for (int k = 2; k < PLAYS; ++k) w[k] *= 0.9 + 0.2 * uniform();
    memcpy(mirror[c].w, w, sizeof w);
    memcpy(uncompensated[c].w, w, sizeof w);
    texts[c] = model_text(w);
    if (!texts[c]) return 1;
  }
  /* Configuration (allocates, validates every channel once). */
  pihyst_bank *bank = NULL;
  int rc = pihyst_bank_create((const char *const *)texts, C, &bank);
  if (rc) return fail("pihyst_bank_create", rc);
  for (size_t c = 0; c < C; ++c) {
    pihyst_compensator *one = NULL;
    if ((rc = pihyst_compensator_create(texts[c], &one))) return fail("pihyst_compensator_create", rc);
    if ((rc = pihyst_compensator_reachable_range(one, &z_lo[c], &z_hi[c]))) return fail("reachable_range", rc);
    pihyst_compensator_destroy(one);
    free(texts[c]);
  }

  /* The stroke of every actuator, frame-major. */
  double *z = malloc(frames * C * sizeof *z), *latency_us = malloc(frames * sizeof *latency_us);
  static double x[C];
  static uint32_t flags[C];
  if (!z || !latency_us) return 1;
  for (size_t c = 0; c < C; ++c) {
    double period[3], phase[3];
    for (int i = 0; i < 3; ++i) {
      period[i] = 15 + 285 * uniform();
      phase[i] = 6.283185307179586 * uniform();
    }
    const double mid = z_lo[c] + 0.6 * (z_hi[c] - z_lo[c]), amp = 0.25 * (z_hi[c] - z_lo[c]) / 3;
    for (size_t t = 0; t < frames; ++t) {
      double s = 0;
      for (int i = 0; i < 3; ++i) s += sin(6.283185307179586 * (double)t / period[i] + phase[i]);
      z[t * C + c] = mid + amp * s;
    }
  }

  double err2_bank = 0, err2_none = 0, err_max_bank = 0, err_max_none = 0;
  size_t flagged = 0;
  for (size_t t = 0; t < frames; ++t) {
    const double *frame = &z[t * C];
    struct timespec t0, t1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    rc = pihyst_bank_step(bank, frame, x, C);
    clock_gettime(CLOCK_MONOTONIC, &t1);
    if (rc) return fail("pihyst_bank_step", rc);
    latency_us[t] = (double)(t1.tv_sec - t0.tv_sec) * 1e6 + (double)(t1.tv_nsec - t0.tv_nsec) * 1e-3;
    if ((rc = pihyst_bank_flags(bank, flags, C))) return fail("pihyst_bank_flags", rc);
    for (size_t c = 0; c < C; ++c) {
      flagged += flags[c] != 0;
      const double e_bank = actuator_step(&mirror[c], x[c]) - frame[c];
      const double x_lin = x_min + (x_max - x_min) * (frame[c] - z_lo[c]) / (z_hi[c] - z_lo[c]);
      const double e_none = actuator_step(&uncompensated[c], x_lin) - frame[c];
      if (t >= 100) { /* after the first turns (both start from the virgin state) */
        err2_bank += e_bank * e_bank;
        err2_none += e_none * e_none;
        if (fabs(e_bank) > err_max_bank) err_max_bank = fabs(e_bank);
        if (fabs(e_none) > err_max_none) err_max_none = fabs(e_none);
      }
    }
  }
  pihyst_bank_destroy(bank);
  qsort(latency_us, frames, sizeof *latency_us, by_value);
#define PCT(p) latency_us[(size_t)((p) * (double)frames) < frames - 1 ? (size_t)((p) * (double)frames) : frames - 1]
  const double n = (double)((frames - 100) * C);
  const double rms_bank = sqrt(err2_bank / n), rms_none = sqrt(err2_none / n);
  printf("%d actuators, %zu frames (C API)\n", C, frames);
  printf("frame latency: p50 %.1f us, p99 %.1f us, max %.1f us (%.2f ns per actuator at p50)\n", PCT(0.5), PCT(0.99),
         latency_us[frames - 1], 1e3 * PCT(0.5) / C);
  printf("open-loop hysteresis error (um): with the bank rms %.9e max %.9e; without rms %.9e max %.9e\n", rms_bank,
         err_max_bank, rms_none, err_max_none);
  printf("flagged samples: %zu\n", flagged);
  free(z);
  free(latency_us);
  /* The example checks itself, as the C++ version: the bank's error a quarter of the uncompensated. */
  return rms_bank < rms_none / 4 ? 0 : 1;
}
