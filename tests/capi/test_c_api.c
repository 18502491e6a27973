/* The C API from C: a bank of per-channel models and one of a shared model against one
 * pihyst_compensator per channel (the same library's single-channel path, so a channel's x
 * must be identical before its first clamp, and within 1e-12 x the 10 V input span after,
 * where the bank recovers the forward plays from the inverse's); NaN set-points; and every
 * bad input the header names, with its code. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <pihyst/pihyst.h>

static int failures = 0;
#define CHECK(cond)                                                       \
  do {                                                                    \
    if (!(cond)) {                                                        \
      fprintf(stderr, "%s:%d: CHECK failed: %s\n", __FILE__, __LINE__, #cond); \
      ++failures;                                                         \
    }                                                                     \
  } while (0)

/* The Section III-D plant (configs/models/tan2009-sec3d.toml) with its weights scaled by
 * `scale` from play 2 on (channels of a mirror differ a little); `plays` 12 or 11. */
static char *model_text(double scale, int plays) {
  static const double r[12] = {0.0, 0.05, 0.1, 0.2, 0.4, 0.8, 1.2, 1.6, 2.4, 3.2, 4.0, 5.0};
  static const double w[12] = {-1.6030, 2.1478, 4.3923, -3.2764, 0.7664, 0.1845,
                               0.2283,  0.3222, 0.3515, 0.2176,  0.1358, -0.3989};
  char *t = malloc(4096);
  int n = sprintf(t, "[play]\nthresholds = [");
  for (int k = 0; k < plays; ++k) n += sprintf(t + n, "%s%.17g", k ? ", " : "", r[k]);
  n += sprintf(t + n, "]\nweights = [");
  for (int k = 0; k < plays; ++k) n += sprintf(t + n, "%s%.17g", k ? ", " : "", k >= 2 ? w[k] * scale : w[k]);
  sprintf(t + n,
          "]\n[dead_zone]\nthresholds = [0.0, 8.0, 12.0]\nweights = [0.48538, -0.02548, -0.01384]\n"
          "[input]\nmin = 0.0\nmax = 10.0\n");
  return t;
}

/* A smooth bounded stroke in [3, 11.5] um (past the reachable top, 11.13: clamps), turning about
 * every 20 frames. */
static double stroke(size_t c, size_t t) {
  return 7.25 + 4.25 * sin(0.157 * (double)t + 0.7 * (double)c) * cos(0.011 * (double)t);
}

static void compare_bank(pihyst_bank *bank, pihyst_compensator **single, size_t C, size_t frames) {
  double *z = malloc(C * sizeof *z), *x = malloc(C * sizeof *x);
  uint32_t *f = malloc(C * sizeof *f);
  int *clamped = calloc(C, sizeof *clamped);
  size_t identical = 0, compared = 0;
  for (size_t t = 0; t < frames; ++t) {
    for (size_t c = 0; c < C; ++c) z[c] = (t % 397 == 5 && c == 1) ? NAN : stroke(c, t);
    CHECK(pihyst_bank_step(bank, z, x, C) == PIHYST_OK);
    CHECK(pihyst_bank_flags(bank, f, C) == PIHYST_OK);
    for (size_t c = 0; c < C; ++c) {
      double xs = -1;
      uint32_t fs = 0;
      CHECK(pihyst_compensator_step(single[c], z[c], &xs) == PIHYST_OK);
      CHECK(pihyst_compensator_flags(single[c], &fs) == PIHYST_OK);
      if (!clamped[c]) CHECK(x[c] == xs);
      else CHECK(fabs(x[c] - xs) <= 1e-12 * 10.0);
      if (!clamped[c] || (f[c] & ~3u) != (fs & ~3u)) CHECK(f[c] == fs);
      if (isnan(z[c])) CHECK(f[c] & PIHYST_FLAG_REJECTED);
      if (fs & (PIHYST_FLAG_CLAMPED_LOW | PIHYST_FLAG_CLAMPED_HIGH)) clamped[c] = 1;
      identical += x[c] == xs;
      ++compared;
    }
  }
  printf("bank: %zu of %zu inputs identical to the single compensator's\n", identical, compared);
  free(z);
  free(x);
  free(f);
  free(clamped);
}

int main(void) {
  enum { C = 11, FRAMES = 4000 };
  char *texts[C];
  pihyst_compensator *single[C];
  for (size_t c = 0; c < C; ++c) {
    texts[c] = model_text(0.9 + 0.02 * (double)c, 12);
    CHECK(pihyst_compensator_create(texts[c], &single[c]) == PIHYST_OK);
  }

  /* Per-channel models. */
  pihyst_bank *bank = NULL;
  CHECK(pihyst_bank_create((const char *const *)texts, C, &bank) == PIHYST_OK);
  size_t channels = 0;
  CHECK(pihyst_bank_channels(bank, &channels) == PIHYST_OK && channels == C);
  compare_bank(bank, single, C, FRAMES);
  CHECK(pihyst_bank_reset(bank) == PIHYST_OK);
  for (size_t c = 0; c < C; ++c) CHECK(pihyst_compensator_reset(single[c]) == PIHYST_OK);
  compare_bank(bank, single, C, 300);
  CHECK(pihyst_bank_destroy(bank) == PIHYST_OK);

  /* One shared model. */
  pihyst_compensator *shared_single[C];
  for (size_t c = 0; c < C; ++c) CHECK(pihyst_compensator_create(texts[0], &shared_single[c]) == PIHYST_OK);
  CHECK(pihyst_bank_create_shared(texts[0], C, &bank) == PIHYST_OK);
  compare_bank(bank, shared_single, C, FRAMES);

  /* The reachable range: the extremes of the model's output from its initial state over
   * the input range (S_0 < 0: beyond the loop's ends, the bottom on the virgin branch),
   * channel 0's model run forward here (eq 1, 3, 4) up, down and up in 1e-4 V steps. */
  {
    static const double r[12] = {0.0, 0.05, 0.1, 0.2, 0.4, 0.8, 1.2, 1.6, 2.4, 3.2, 4.0, 5.0};
    static const double w[12] = {-1.6030, 2.1478, 4.3923, -3.2764, 0.7664, 0.1845,
                                 0.2283,  0.3222, 0.3515, 0.2176,  0.1358, -0.3989};
    double p[12] = {0}, lo = 0, hi = 0, zmin = INFINITY, zmax = -INFINITY;
    for (int i = 0; i <= 300000; ++i) {
      const int j = i <= 100000 ? i : (i <= 200000 ? 200000 - i : i - 200000);
      const double xv = 1e-4 * j;
      double y = 0;
      for (int k = 0; k < 12; ++k) {
        p[k] = fmax(xv - r[k], fmin(xv + r[k], p[k]));
        y += (k >= 2 ? w[k] * 0.9 : w[k]) * p[k]; /* channel 0: scale 0.9 */
      }
      const double zv = 0.48538 * y - 0.02548 * (y > 8 ? y - 8 : 0) - 0.01384 * (y > 12 ? y - 12 : 0);
      zmin = fmin(zmin, zv);
      zmax = fmax(zmax, zv);
    }
    CHECK(pihyst_compensator_reachable_range(shared_single[0], &lo, &hi) == PIHYST_OK);
    CHECK(fabs(hi - zmax) < 1e-3 && fabs(lo - zmin) < 1e-3); /* the 1e-4 V grid x the slope */
    printf("reachable range [%.6f, %.6f], the loop run here [%.6f, %.6f]\n", lo, hi, zmin, zmax);
    CHECK(pihyst_compensator_reachable_range(NULL, &lo, &hi) == PIHYST_E_NULL);
    CHECK(pihyst_compensator_reachable_range(shared_single[0], NULL, &hi) == PIHYST_E_NULL);
  }

  /* Bad input: a code and a detail, nothing made. */
  double z[C] = {0}, x[C];
  pihyst_bank *none = (pihyst_bank *)&none;
  CHECK(pihyst_bank_step(bank, z, x, C - 1) == PIHYST_E_FRAME_SIZE);
  CHECK(strstr(pihyst_last_error(), "the bank has 11") != NULL);
  CHECK(pihyst_bank_step(NULL, z, x, C) == PIHYST_E_NULL);
  CHECK(pihyst_bank_step(bank, NULL, x, C) == PIHYST_E_NULL);
  CHECK(pihyst_compensator_step(NULL, 1.0, x) == PIHYST_E_NULL);
  CHECK(pihyst_compensator_destroy(NULL) == PIHYST_E_NULL);
  CHECK(pihyst_bank_destroy(NULL) == PIHYST_E_NULL);
  CHECK(pihyst_bank_create_shared("this is not a model", 4, &none) == PIHYST_E_MODEL && none == NULL);
  CHECK(strlen(pihyst_last_error()) > 0);
  printf("not a model: %s\n", pihyst_last_error());
  pihyst_compensator *nc = (pihyst_compensator *)&nc;
  CHECK(pihyst_compensator_create("[play]\nthresholds = [0.0]\n", &nc) == PIHYST_E_MODEL && nc == NULL);
  CHECK(pihyst_compensator_create(NULL, &nc) == PIHYST_E_NULL);
  CHECK(pihyst_bank_create_shared(texts[0], 0, &none) == PIHYST_E_CHANNELS && none == NULL);
  CHECK(pihyst_bank_create_shared(texts[0], pihyst_max_channels() + 1, &none) == PIHYST_E_CHANNELS);
  printf("too many channels: %s\n", pihyst_last_error());
  char *eleven = model_text(1.0, 11);
  const char *mixed[3] = {texts[0], texts[1], eleven};
  CHECK(pihyst_bank_create(mixed, 3, &none) == PIHYST_E_MODEL_MISMATCH && none == NULL);
  CHECK(strstr(pihyst_last_error(), "channel 2") != NULL);
  printf("mismatch: %s\n", pihyst_last_error());
  const char *with_null[2] = {texts[0], NULL};
  CHECK(pihyst_bank_create(with_null, 2, &none) == PIHYST_E_NULL);
  const int codes[] = {PIHYST_OK, PIHYST_E_NULL, PIHYST_E_MODEL, PIHYST_E_REFUSED, PIHYST_E_CHANNELS,
                       PIHYST_E_FRAME_SIZE, PIHYST_E_MODEL_MISMATCH, PIHYST_E_UNSUPPORTED, PIHYST_E_NO_MEMORY,
                       PIHYST_E_INTERNAL};
  for (size_t i = 0; i < sizeof codes / sizeof codes[0]; ++i) CHECK(strncmp(pihyst_error_text(codes[i]), "PIHYST_", 7) == 0);
  CHECK(pihyst_error_text(12345) != NULL);

  CHECK(pihyst_bank_destroy(bank) == PIHYST_OK);
  for (size_t c = 0; c < C; ++c) {
    CHECK(pihyst_compensator_destroy(single[c]) == PIHYST_OK);
    CHECK(pihyst_compensator_destroy(shared_single[c]) == PIHYST_OK);
    free(texts[c]);
  }
  free(eleven);
  if (failures) fprintf(stderr, "%d checks failed\n", failures);
  return failures ? 1 : 0;
}
