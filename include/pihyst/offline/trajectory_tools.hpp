#pragma once
// Off-line helpers for whole trajectories (tools and tests, not real-time).
#include <cstddef>
#include <cstdint>
#include <vector>

namespace pihyst::offline {

// For every sample, the next turning point of z at or after it: a sample where the
// direction of motion reverses by more than a round-off tolerance (on a plateau between
// opposite runs, its last sample; the plateau's samples target its value). Where no
// turning point follows (the last run), `known` is 0 and `value` is the last value of
// z: stopping is not a reversal.
struct ExtremumTargets {
  std::vector<double> value;
  std::vector<unsigned char> known;
};
// Round-off allowance of a turn, relative to the trajectory's scale (max of its span and
// its magnitude): a reversal smaller than this is a wiggle on a flat, not a turn.
inline constexpr double default_turn_tolerance = 1e-12;
// tolerance < 0 (default): default_turn_tolerance x the trajectory's scale.
ExtremumTargets next_extremum_targets(const std::vector<double>& z, double tolerance = -1.0);

// Linear ramps between `extrema` random turning values in [lo, hi], starting at
// `start`, `samples_per_ramp` samples each; consecutive extrema differ by at least
// min_swing and alternate in direction. Seeded (std::mt19937_64).
std::vector<double> random_ramps(std::uint64_t seed, std::size_t extrema, double lo, double hi, double start,
                                 std::size_t samples_per_ramp, double min_swing);

// The first sample of a record x after which the plays' initial states no longer matter:
// a play of threshold r started from the two ends of its admissible band [x0 - r, x0 + r]
// (eq (2)) agrees with itself once the input has reached an extreme and moved 2 r back,
// and every smaller play with it, so the largest play r_max decides: the first sample
// where the two are within 0.1 % of the band 2 r_max (a real record's turns stop a hair
// short of the range's ends). x.size() if never (and 0 for r_max <= 0).
std::size_t memory_wiped_at(const std::vector<double>& x, double r_max);

// How a record's start is treated (identification and validation alike): its errors count
// from `fit_from`. skip_start >= 0 (s, "given"): the first sample at least that long after
// t[0] (t must then be the record's time column; 0 keeps every sample); NaN: "virgin" (from
// the first sample) for a record that starts at x = 0, the plays' zero state, else
// "memory wiped" (memory_wiped_at with the largest threshold r_max), or "never wiped"
// (from the first sample) when the input never forgets the start.
struct RecordStart {
  std::size_t fit_from = 0;
  const char* rule = "virgin";
};
RecordStart record_start(const std::vector<double>& t, const std::vector<double>& x, double r_max, double skip_start);

}  // namespace pihyst::offline
