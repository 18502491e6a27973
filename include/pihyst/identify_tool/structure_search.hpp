#pragma once
// `pihyst identify --auto` (Python: structure="auto"): the structure (plays, dead zones,
// layout, creep operators and their source) chosen by validation on held-out parts of the
// user's own records. Each record is cut into 16 blocks and every fourth (the 4th, 8th,
// 12th, 16th) is held out, so the held-out parts sample the whole record (a record's
// last quarter alone is often another excitation than the rest: a staircase, then
// triangles); a candidate is fitted on the other blocks and run over the whole record (each
// held-out block starts from the state the samples before it left), its rms counted on the
// held-out samples after the record's start-up only. The search
// is greedy (the start, plays and layout, dead zones, then their neighbours while one
// validates better, then creep), not the full product; the chosen structure is refitted on
// all the data. docs/cli.md "identify --auto".
#include <cstddef>
#include <string>
#include <utility>
#include <vector>

#include "pihyst/identify/fitted_model.hpp"

namespace pihyst::identify_tool {

// The held-out blocks of a record of n samples: [floor(k n / 16), floor((k + 1) n / 16)) for
// k = 3, 7, 11, 15; and the least the search needs.
inline constexpr std::size_t holdout_block_count = 16, holdout_blocks_held = 4;
inline std::vector<std::pair<std::size_t, std::size_t>> holdout_blocks(std::size_t n) {
  std::vector<std::pair<std::size_t, std::size_t>> b;
  for (std::size_t k = 3; k < holdout_block_count; k += holdout_block_count / holdout_blocks_held)
    b.emplace_back(k * n / holdout_block_count, (k + 1) * n / holdout_block_count);
  return b;
}
inline constexpr std::size_t min_train_samples = 300, min_validation_samples = 100;
// Of two candidates the one with fewer free parameters (the holds' creep counts one weight
// per time constant: it is one spectrum, in proportion to the plays) is kept unless the
// other validates this much better (relative rms).
inline constexpr double simpler_margin = 0.05;
// A creep whose long-time gain (the sum of its weights) exceeds this share of H's (the sum
// of the play weights) has swallowed the hysteresis: plan refuses set-points with it.
inline constexpr double max_creep_share = 0.5;

struct StructureCandidate {
  std::string stage;  // "plays" (and layout) | "dead zones" | "creep"
  std::size_t plays = 12, dead_zones = 3;  // dead zones asked (dead_zones_fitted: what the model has)
  std::size_t dead_zones_fitted = 0;
  std::string layout = "one-sided";
  std::size_t creep = 0;
  std::string creep_source = "joint";  // (creep > 0 only)
  // how the records' start is treated: "zero state" (a record starting at x = 0 starts in
  // the plays' zero state) | "unknown" (IdentifySettings::start_unknown)
  std::string start = "zero state";
  std::size_t parameters = 0;  // free parameters (structure_search.cpp free_parameters)
  double train_rms_um = 0, validation_rms_um = 0;  // NaN when the fit failed
  bool usable = false;
  bool well_conditioned = false;  // false: only the singularity-free compensator takes it
  std::string reason;  // why not usable (or empty)
  bool is_default() const {
    return plays == 12 && dead_zones == 3 && layout == "one-sided" && creep == 0;
  }
};

struct StructureSearch {
  std::vector<StructureCandidate> candidates;
  std::size_t chosen = 0;  // index into candidates
  std::size_t default_at = 0;  // the default structure's candidate the others were compared with
  std::string chosen_because;
  std::vector<std::vector<std::pair<std::size_t, std::size_t>>> validation_blocks;  // per record: [from, to)
  std::size_t train_samples = 0, validation_samples = 0;
  bool records_have_holds = false;
  // The start search: for records that start at x = 0, the default structure fitted with
  // their start in the plays' zero state and with it unknown, both validated from
  // validation_from on (per record: where a play of half the input span has forgotten
  // the start, so neither is judged on its guess of the start); the better one
  // (start_handling) is kept for every other candidate. Not searched ("given",
  // "records' rule"): --skip-start, or no record both starts at 0 and wipes the memory.
  std::string start_handling = "records' rule", start_because;
  std::vector<std::size_t> validation_from;
  // The chosen structure as fitted on the training parts (what --report draws against the
  // held-out part) and its sensor offset (µm).
  identify::FittedModel validation_fit;
  double validation_z_offset = 0;
};

}  // namespace pihyst::identify_tool
