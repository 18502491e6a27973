#pragma once
// A PI + dead-zone model that owns its parameters, for files, identification and tools;
// the real-time classes configure from the non-owning ModelParams view it gives. Kept
// apart from model.hpp, which stays free of the heap (embedded builds).
#include <vector>

#include <limits>

#include "pihyst/creep.hpp"
#include "pihyst/model.hpp"

namespace pihyst {

template <class T = double>
struct OwnedModel {
  std::vector<T> play_thresholds, play_weights, play_initial;  // play_initial empty: all 0
  std::vector<T> dz_thresholds, dz_weights;
  T input_min = T(0);
  T input_max = T(10);
  // The creep operator (creep.hpp; all empty: no creep). Weights: n_r (tau averaged) or
  // n_r n_tau (per tau, thresholds-major).
  std::vector<T> creep_thresholds, creep_time_constants, creep_weights;

  bool has_creep() const { return !creep_thresholds.empty() || !creep_time_constants.empty() || !creep_weights.empty(); }
  // A view of the creep at the run's sample period (s).
  CreepParams<T> creep_params(T sample_period = std::numeric_limits<T>::quiet_NaN()) const {
    CreepParams<T> c;
    c.thresholds = creep_thresholds;
    c.time_constants = creep_time_constants;
    c.weights = creep_weights;
    c.sample_period = sample_period;
    return c;
  }

  // A view: valid while this object lives and its vectors are not resized.
  ModelParams<T> params() const {
    ModelParams<T> p;
    p.play_thresholds = play_thresholds;
    p.play_weights = play_weights;
    p.play_initial = play_initial;
    p.dz_thresholds = dz_thresholds;
    p.dz_weights = dz_weights;
    p.input_min = input_min;
    p.input_max = input_max;
    return p;
  }
};

}  // namespace pihyst
