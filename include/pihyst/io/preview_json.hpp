#pragma once
// The preview mapping's counters (PreviewStatus, preview.hpp) as JSON: the one spelling
// of their keys, for ffctl's summary, `pihyst plan` and `pihyst repro nonperiodic`.
#include <nlohmann/json.hpp>

#include "pihyst/preview.hpp"

namespace pihyst::io {

inline nlohmann::json preview_json(const PreviewStatus& s) {
  return {{"reversals", s.reversals},
          {"inexact_samples", s.inexact_samples},
          {"infeasible_segments", s.infeasible_segments},
          {"late_reversals", s.late_reversals},
          {"unfollowed_overshoots", s.unfollowed_overshoots},
          {"unreachable_samples", s.unreachable_samples}};
}

}  // namespace pihyst::io
