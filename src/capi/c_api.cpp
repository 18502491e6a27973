// The C API (pihyst/pihyst.h) over the compensator and the bank. Every entry point catches
// everything (no exception crosses into C); configuration parses the model file's text
// with pihyst::io and may allocate; the steps do not.
#include "pihyst/pihyst.h"

#include <cmath>
#include <cstdint>
#include <exception>
#include <memory>
#include <new>
#include <string>
#include <vector>

#include "pihyst/capi/handles.hpp"
#include "pihyst/io/input_error.hpp"
#include "pihyst/io/model_file.hpp"
#include "pihyst/text/error_text.hpp"

struct pihyst_compensator {
  std::unique_ptr<pihyst::capi::SmallCompensator> small;
  std::unique_ptr<pihyst::capi::LargeCompensator> large;
  std::uint32_t flags = 0;
};

struct pihyst_bank {
  std::unique_ptr<pihyst::capi::SmallBank> small;
  std::unique_ptr<pihyst::capi::LargeBank> large;
  std::vector<std::uint32_t> flags;
  std::size_t channels = 0;
};

namespace pihyst::capi {
namespace {

thread_local std::string last_error;

int fail(int code, std::string detail) {
  last_error = std::move(detail);
  return code;
}

// Every entry point: its body, with whatever it throws as a code.
template <class F>
int guarded(F&& body) noexcept {
  try {
    return body();
  } catch (const std::bad_alloc&) {
    try {
      return fail(PIHYST_E_NO_MEMORY, "out of memory");
    } catch (...) {
      return PIHYST_E_NO_MEMORY;
    }
  } catch (const std::exception& e) {
    try {
      return fail(PIHYST_E_INTERNAL, e.what());
    } catch (...) {
      return PIHYST_E_INTERNAL;
    }
  } catch (...) {
    return PIHYST_E_INTERNAL;
  }
}

// Parses one model file's text; `what` names it in messages.
int parse(const char* text, const std::string& what, io::ModelFile& out) {
  if (!text) return fail(PIHYST_E_NULL, what + ": NULL model text");
  try {
    out = io::parse_model(text, what);
  } catch (const io::InputError& e) {
    return fail(PIHYST_E_MODEL, e.what());
  }
  if (out.rate_dependent())
    return fail(PIHYST_E_UNSUPPORTED, what + ": play.rate_slopes: a rate-dependent model (the C API runs the constant law)");
  if (out.has_creep()) return fail(PIHYST_E_UNSUPPORTED, what + ": [creep]: the C API runs models without creep");
  if (out.play_weights.size() > large_plays)
    return fail(PIHYST_E_UNSUPPORTED, what + ": play.weights: " + std::to_string(out.play_weights.size()) +
                                          " plays, at most " + std::to_string(large_plays));
  if (out.dz_weights.size() > large_dead_zones)
    return fail(PIHYST_E_UNSUPPORTED, what + ": dead_zone.weights: " + std::to_string(out.dz_weights.size()) +
                                          " dead zones, at most " + std::to_string(large_dead_zones));
  return PIHYST_OK;
}

bool small_fits(const io::ModelFile& m) {
  return m.play_weights.size() <= small_plays && m.dz_weights.size() <= small_dead_zones;
}

int refused(const Error& e, const std::string& what) {
  return fail(PIHYST_E_REFUSED, what + ": " + text::to_string(e));
}

std::string channel_name(std::size_t c) { return "channel " + std::to_string(c); }

template <class Bank>
int make_bank(const std::vector<io::ModelFile>& files, std::size_t channels, bool shared, pihyst_bank& b) {
  auto bank = std::make_unique<Bank>();
  std::vector<ModelParams<double>> params;
  for (const auto& f : files) params.push_back(f.params());
  const CompensatorOptions<double> opt = files[0].compensator_options(Method::singularity_free);
  const Error e = shared ? bank->configure_shared(params[0], channels, opt)
                         : bank->configure(Span<const ModelParams<double>>(params), opt);
  if (e) return refused(e, shared ? std::string("shared model") : channel_name(e.axis));
  b.flags.assign(channels, 0);
  b.channels = channels;
  if constexpr (std::is_same_v<Bank, SmallBank>)
    b.small = std::move(bank);
  else
    b.large = std::move(bank);
  return PIHYST_OK;
}

int create_bank(const char* const* texts, std::size_t n_texts, std::size_t channels, bool shared, pihyst_bank** out) {
  if (!out) return fail(PIHYST_E_NULL, "out: NULL");
  *out = nullptr;
  if (!texts) return fail(PIHYST_E_NULL, "model_tomls: NULL");
  if (channels == 0 || channels > max_bank_channels)
    return fail(PIHYST_E_CHANNELS, "channels = " + std::to_string(channels) + ": expected 1 to " +
                                       std::to_string(max_bank_channels));
  std::vector<io::ModelFile> files(n_texts);
  for (std::size_t c = 0; c < n_texts; ++c)
    if (int rc = parse(texts[c], shared ? std::string("model") : channel_name(c), files[c])) return rc;
  for (std::size_t c = 1; c < n_texts; ++c) {
    if (files[c].play_weights.size() != files[0].play_weights.size())
      return fail(PIHYST_E_MODEL_MISMATCH, channel_name(c) + ": play.weights: " +
                                               std::to_string(files[c].play_weights.size()) + " plays, channel 0 has " +
                                               std::to_string(files[0].play_weights.size()));
    if (files[c].dz_weights.size() != files[0].dz_weights.size())
      return fail(PIHYST_E_MODEL_MISMATCH, channel_name(c) + ": dead_zone.weights: " +
                                               std::to_string(files[c].dz_weights.size()) +
                                               " dead zones, channel 0 has " + std::to_string(files[0].dz_weights.size()));
  }
  auto b = std::make_unique<pihyst_bank>();
  const int rc = small_fits(files[0]) ? make_bank<SmallBank>(files, channels, shared, *b)
                                      : make_bank<LargeBank>(files, channels, shared, *b);
  if (rc) return rc;
  *out = b.release();
  return PIHYST_OK;
}

}  // namespace
}  // namespace pihyst::capi

using namespace pihyst::capi;

extern "C" {

const char* pihyst_error_text(int code) {
  switch (code) {
    case PIHYST_OK: return "PIHYST_OK: success";
    case PIHYST_E_NULL: return "PIHYST_E_NULL: a NULL handle or pointer";
    case PIHYST_E_MODEL: return "PIHYST_E_MODEL: the text is not a valid model file";
    case PIHYST_E_REFUSED: return "PIHYST_E_REFUSED: the compensator refuses the model";
    case PIHYST_E_CHANNELS: return "PIHYST_E_CHANNELS: channels is 0 or above pihyst_max_channels()";
    case PIHYST_E_FRAME_SIZE: return "PIHYST_E_FRAME_SIZE: a frame of another length than the bank's channels";
    case PIHYST_E_MODEL_MISMATCH: return "PIHYST_E_MODEL_MISMATCH: channel models of different numbers of plays or dead zones";
    case PIHYST_E_UNSUPPORTED: return "PIHYST_E_UNSUPPORTED: a model the C API does not run (rate law, creep, too large)";
    case PIHYST_E_NO_MEMORY: return "PIHYST_E_NO_MEMORY: out of memory";
    case PIHYST_E_INTERNAL: return "PIHYST_E_INTERNAL: an internal error";
    default: return "unknown pihyst status code";
  }
}

const char* pihyst_last_error(void) { return last_error.c_str(); }

size_t pihyst_max_channels(void) { return pihyst::max_bank_channels; }

int pihyst_compensator_create(const char* model_toml, pihyst_compensator** out) {
  return guarded([&] {
    if (!out) return fail(PIHYST_E_NULL, "out: NULL");
    *out = nullptr;
    pihyst::io::ModelFile f;
    if (int rc = parse(model_toml, "model", f)) return rc;
    auto c = std::make_unique<pihyst_compensator>();
    const auto opt = f.compensator_options(pihyst::Method::singularity_free);
    pihyst::Error e;
    if (small_fits(f)) {
      c->small = std::make_unique<SmallCompensator>();
      e = c->small->configure(f.params(), opt);
    } else {
      c->large = std::make_unique<LargeCompensator>();
      e = c->large->configure(f.params(), opt);
    }
    if (e) return refused(e, "model");
    *out = c.release();
    return int(PIHYST_OK);
  });
}

int pihyst_compensator_step(pihyst_compensator* c, double z, double* x) {
  if (!c || !x) return guarded([&] { return fail(PIHYST_E_NULL, !c ? "compensator: NULL" : "x: NULL"); });
  const pihyst::StepResult<double> r = c->small ? c->small->step(z) : c->large->step(z);
  *x = r.x;
  c->flags = r.flags;
  return PIHYST_OK;
}

int pihyst_compensator_flags(const pihyst_compensator* c, uint32_t* flags) {
  if (!c || !flags) return guarded([&] { return fail(PIHYST_E_NULL, !c ? "compensator: NULL" : "flags: NULL"); });
  *flags = c->flags;
  return PIHYST_OK;
}

int pihyst_compensator_reachable_range(const pihyst_compensator* c, double* lo, double* hi) {
  if (!c || !lo || !hi)
    return guarded([&] { return fail(PIHYST_E_NULL, !c ? "compensator: NULL" : (!lo ? "lo: NULL" : "hi: NULL")); });
  const pihyst::ReachableRange<double>& r = c->small ? c->small->reachable_z() : c->large->reachable_z();
  *lo = r.lo;
  *hi = r.hi;
  return PIHYST_OK;
}

int pihyst_compensator_reset(pihyst_compensator* c) {
  if (!c) return guarded([&] { return fail(PIHYST_E_NULL, "compensator: NULL"); });
  if (c->small) c->small->reset();
  else c->large->reset();
  c->flags = 0;
  return PIHYST_OK;
}

int pihyst_compensator_destroy(pihyst_compensator* c) {
  if (!c) return guarded([&] { return fail(PIHYST_E_NULL, "compensator: NULL"); });
  delete c;
  return PIHYST_OK;
}

int pihyst_bank_create(const char* const* model_tomls, size_t channels, pihyst_bank** out) {
  return guarded([&] { return create_bank(model_tomls, channels, channels, false, out); });
}

int pihyst_bank_create_shared(const char* model_toml, size_t channels, pihyst_bank** out) {
  return guarded([&] { return create_bank(&model_toml, 1, channels, true, out); });
}

int pihyst_bank_step(pihyst_bank* b, const double* z, double* x, size_t channels) {
  if (!b || !z || !x)
    return guarded([&] { return fail(PIHYST_E_NULL, !b ? "bank: NULL" : (!z ? "z: NULL" : "x: NULL")); });
  if (channels != b->channels)
    return guarded([&] {
      return fail(PIHYST_E_FRAME_SIZE, "frame of " + std::to_string(channels) + " channels, the bank has " +
                                           std::to_string(b->channels));
    });
  const pihyst::Span<const double> zs(z, channels);
  const pihyst::Span<double> xs(x, channels);
  const pihyst::Span<std::uint32_t> fs(b->flags.data(), channels);
  const pihyst::Error e = b->small ? b->small->step(zs, xs, fs) : b->large->step(zs, xs, fs);
  if (e) return guarded([&] { return fail(PIHYST_E_INTERNAL, pihyst::text::to_string(e)); });
  return PIHYST_OK;
}

int pihyst_bank_flags(const pihyst_bank* b, uint32_t* flags, size_t channels) {
  if (!b || !flags) return guarded([&] { return fail(PIHYST_E_NULL, !b ? "bank: NULL" : "flags: NULL"); });
  if (channels != b->channels)
    return guarded([&] {
      return fail(PIHYST_E_FRAME_SIZE, "flags of " + std::to_string(channels) + " channels, the bank has " +
                                           std::to_string(b->channels));
    });
  for (std::size_t c = 0; c < channels; ++c) flags[c] = b->flags[c];
  return PIHYST_OK;
}

int pihyst_bank_channels(const pihyst_bank* b, size_t* channels) {
  if (!b || !channels) return guarded([&] { return fail(PIHYST_E_NULL, !b ? "bank: NULL" : "channels: NULL"); });
  *channels = b->channels;
  return PIHYST_OK;
}

int pihyst_bank_reset(pihyst_bank* b) {
  if (!b) return guarded([&] { return fail(PIHYST_E_NULL, "bank: NULL"); });
  if (b->small) b->small->reset();
  else b->large->reset();
  for (auto& f : b->flags) f = 0;
  return PIHYST_OK;
}

int pihyst_bank_destroy(pihyst_bank* b) {
  if (!b) return guarded([&] { return fail(PIHYST_E_NULL, "bank: NULL"); });
  delete b;
  return PIHYST_OK;
}

}  // extern "C"
