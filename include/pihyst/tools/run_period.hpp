#pragma once
// The sample period of an off-line run (pihyst plan/simulate, the Python module): the one
// place that reconciles the periods a run can be given, and refuses every contradiction,
// naming both values.
//
// A run may carry a time column t (a CSV's, Python's t) and an explicit sample_period
// (Python); the model may carry its own, rate.sample_period (the rate law's finite-difference
// step, math.md §5.2). The rate law and creep (math.md §8.1) need one period per run:
// - an explicit sample_period must be a finite number > 0, with or without a model that uses it;
// - a time column must be uniform (1 %, text/sample_period.hpp) where a period is needed;
// - any two of them must agree to within that 1 % (else the rate or the creep would be
//   computed at a period the samples do not have);
// - the period returned is the explicit one, else the time column's, else the rate law's.
// NaN where the model needs none (no rate law, no creep).
#include <cstddef>
#include <optional>
#include <string>

#include "pihyst/io/model_file.hpp"

namespace pihyst::tools {

// Whether the model needs a period at all (a rate law or creep): then a time column must
// be uniform (the caller checks it, naming its line: io::require_uniform_period).
bool needs_run_period(const io::ModelFile& model) noexcept;

// t_period: the uniform step of the run's time column (nullopt: no time column).
// source: the record's name for messages ("traj.csv", "t").
double run_sample_period(const io::ModelFile& model, std::optional<double> t_period, std::optional<double> sample_period,
                         const std::string& source, const std::string& period_name = "sample_period");

}  // namespace pihyst::tools
