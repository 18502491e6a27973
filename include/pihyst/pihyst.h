/* pihyst's C API: the single compensator and the bank of C channels (deformable mirrors),
 * made from a model file's text (docs/model-file.md), for C, MATLAB, LabVIEW and other
 * callers. Handles are opaque; every call returns int: 0 (PIHYST_OK) on success, a negative
 * PIHYST_E_* code otherwise, which pihyst_error_text() names; pihyst_last_error() gives the
 * last failure's detail (field, value) in the calling thread. No exception crosses this
 * boundary. create() allocates (configuration); step() does not (real-time safe: no
 * allocation, no lock, bounded work). Link: pkg-config --cflags --libs pihyst, or CMake
 * find_package(pihyst) and target pihyst::capi. */
#ifndef PIHYST_PIHYST_H
#define PIHYST_PIHYST_H

#include <stddef.h>
#include <stdint.h>

#if defined(_WIN32) && defined(PIHYST_CAPI_BUILD)
#define PIHYST_API __declspec(dllexport)
#elif defined(__GNUC__)
#define PIHYST_API __attribute__((visibility("default")))
#else
#define PIHYST_API
#endif

#ifdef __cplusplus
extern "C" {
#endif

enum pihyst_status {
  PIHYST_OK = 0,
  PIHYST_E_NULL = -1,          /* a NULL handle or pointer */
  PIHYST_E_MODEL = -2,         /* the text is not a valid model file */
  PIHYST_E_REFUSED = -3,       /* the compensator refuses the model (e.g. its sign pattern) */
  PIHYST_E_CHANNELS = -4,      /* channels = 0, or above pihyst_max_channels() */
  PIHYST_E_FRAME_SIZE = -5,    /* a frame of another length than the bank's channels */
  PIHYST_E_MODEL_MISMATCH = -6, /* channel models of different plays (N) or dead zones (M) */
  PIHYST_E_UNSUPPORTED = -7,   /* a model the C API does not run (rate law, creep, too large) */
  PIHYST_E_NO_MEMORY = -8,
  PIHYST_E_INTERNAL = -9
};

/* Bits of the per-channel flags (as pihyst::StepFlag). */
#define PIHYST_FLAG_CLAMPED_LOW 0x1u
#define PIHYST_FLAG_CLAMPED_HIGH 0x2u
#define PIHYST_FLAG_REJECTED 0x4u    /* non-finite set-point: the previous input held */
#define PIHYST_FLAG_UNREACHABLE 0x8u

typedef struct pihyst_compensator pihyst_compensator;
typedef struct pihyst_bank pihyst_bank;

/* The name of a status code ("PIHYST_E_MODEL: ..."); never NULL. */
PIHYST_API const char *pihyst_error_text(int code);
/* The detail of this thread's last failure (e.g. "channel 2: play.weights: 11 values,
 * channel 0 has 12"); "" when none. Valid until this thread's next pihyst call. */
PIHYST_API const char *pihyst_last_error(void);
/* The most channels a bank accepts. */
PIHYST_API size_t pihyst_max_channels(void);

/* One compensator (singularity-free method, the model's options) from a model file's text. */
PIHYST_API int pihyst_compensator_create(const char *model_toml, pihyst_compensator **out);
/* One sample: desired displacement z -> input x (the previous x where z is not finite). */
PIHYST_API int pihyst_compensator_step(pihyst_compensator *c, double z, double *x);
/* The flags of the last step (PIHYST_FLAG_*). */
PIHYST_API int pihyst_compensator_flags(const pihyst_compensator *c, uint32_t *flags);
/* The displacement range of the model's major loop over the input range (what the
 * compensator can reach; a set-point outside it is flagged PIHYST_FLAG_UNREACHABLE). */
PIHYST_API int pihyst_compensator_reachable_range(const pihyst_compensator *c, double *lo, double *hi);
PIHYST_API int pihyst_compensator_reset(pihyst_compensator *c);
PIHYST_API int pihyst_compensator_destroy(pihyst_compensator *c);

/* A bank of `channels` channels, channel i from model_tomls[i] (all of the same number of
 * plays and dead zones). */
PIHYST_API int pihyst_bank_create(const char *const *model_tomls, size_t channels, pihyst_bank **out);
/* A bank of `channels` channels sharing one model. */
PIHYST_API int pihyst_bank_create_shared(const char *model_toml, size_t channels, pihyst_bank **out);
/* One frame: z[0..channels) -> x[0..channels). A non-finite z[i] holds channel i's input and
 * flags it (PIHYST_FLAG_REJECTED); the others run and the call succeeds. */
PIHYST_API int pihyst_bank_step(pihyst_bank *b, const double *z, double *x, size_t channels);
/* The last frame's per-channel flags into flags[0..channels). */
PIHYST_API int pihyst_bank_flags(const pihyst_bank *b, uint32_t *flags, size_t channels);
PIHYST_API int pihyst_bank_channels(const pihyst_bank *b, size_t *channels);
PIHYST_API int pihyst_bank_reset(pihyst_bank *b);
PIHYST_API int pihyst_bank_destroy(pihyst_bank *b);

#ifdef __cplusplus
}
#endif

#endif /* PIHYST_PIHYST_H */
