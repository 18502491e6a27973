/* A C program against the installed C API (pihyst/pihyst.h, libpihyst): a bank of 4 channels
 * sharing the installed Section III-D model, one frame; built by CMake (pihyst::capi) and by
 * the compiler with pkg-config's flags. */
#include <stdio.h>
#include <stdlib.h>

#include <pihyst/pihyst.h>

int main(int argc, char **argv) {
  if (argc < 2) return 2;
  FILE *f = fopen(argv[1], "rb");
  if (!f) return 2;
  static char text[65536];
  const size_t n = fread(text, 1, sizeof text - 1, f);
  fclose(f);
  text[n] = '\0';
  pihyst_bank *bank = NULL;
  int rc = pihyst_bank_create_shared(text, 4, &bank);
  if (rc) {
    fprintf(stderr, "%s: %s\n", pihyst_error_text(rc), pihyst_last_error());
    return 1;
  }
  const double z[4] = {2.0, 4.0, 6.0, 8.0};
  double x[4];
  rc = pihyst_bank_step(bank, z, x, 4);
  pihyst_bank_destroy(bank);
  if (rc || !(x[0] > 0.0 && x[0] < x[1] && x[1] < x[2] && x[2] < x[3] && x[3] <= 10.0)) return 1;
  printf("x = %g %g %g %g\n", x[0], x[1], x[2], x[3]);
  return 0;
}
