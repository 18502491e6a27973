#pragma once
// Measured records for identification (x in volts, z in µm, t in seconds), their checks
// and the messages that name a record's line, and the velocity of a record.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <string>
#include <vector>

#include "pihyst/identify/fit_error.hpp"
#include "pihyst/text/input_range_text.hpp"
#include "pihyst/text/number_text.hpp"
#include "pihyst/text/sample_period.hpp"

namespace pihyst::identify {

// One measured record. `t` (optional: empty, or one time per sample, strictly increasing)
// is the time column, needed only to estimate the velocity of a rate fit; `lines`
// (optional, same length) names the source line of each sample in messages; `velocity`
// is the rate the record was taken at (rate fits; NaN = estimate it from t, see
// record_velocity). `fit_from` is the first sample whose error counts: the operators run
// through the samples before it (a start-up whose initial states are unknown), but their
// errors are left out of every fit and its report. `held_out` (optional: empty, or one flag
// per sample) marks samples kept out of the fit the same way, for validation on them
// (identify --auto's held-out parts): the operators run through them too.
struct Record {
  std::string source = "record";
  std::vector<double> t, x, z;
  std::vector<std::size_t> lines;
  double velocity = std::numeric_limits<double>::quiet_NaN();
  std::size_t fit_from = 0;
  std::vector<unsigned char> held_out;
  // whether sample i's error counts in a fit
  bool counts(std::size_t i) const { return i >= fit_from && (held_out.empty() || !held_out[i]); }
};

// Which record column the velocity of a rate fit is taken from.
enum class RateSignal { output, input };

// The velocity of a signal: mean |d signal/dt| over the record, from the total variation
// between turning points that reverse by more than 2 % of the range (so sensor noise
// does not count), divided by the duration `t.back() - t.front()`. NaN without at least
// two samples of both.
inline double record_velocity(const std::vector<double>& t, const std::vector<double>& s) {
  if (t.size() < 2 || s.size() != t.size()) return std::numeric_limits<double>::quiet_NaN();
  const auto [lo, hi] = std::minmax_element(s.begin(), s.end());
  const double band = 0.02 * (*hi - *lo);
  double variation = 0, anchor = s[0], extreme = s[0];
  int dir = 0;
  for (double v : s) {
    if (dir == 0) {
      if (v > anchor + band) {
        dir = 1;
        extreme = v;
      } else if (v < anchor - band) {
        dir = -1;
        extreme = v;
      }
    } else if (dir > 0) {
      if (v > extreme) {
        extreme = v;
      } else if (v < extreme - band) {
        variation += extreme - anchor;
        anchor = extreme;
        extreme = v;
        dir = -1;
      }
    } else {
      if (v < extreme) {
        extreme = v;
      } else if (v > extreme + band) {
        variation += anchor - extreme;
        anchor = extreme;
        extreme = v;
        dir = 1;
      }
    }
  }
  variation += std::fabs(extreme - anchor);
  return variation / (t.back() - t.front());
}

// The velocity of a record from its own time column and the signal chosen.
inline double record_velocity(const Record& r, RateSignal signal) {
  return record_velocity(r.t, signal == RateSignal::output ? r.z : r.x);
}

namespace detail {

// "rec.csv line 12" (with lines) or "record sample 10".
inline std::string sample_ref(const Record& r, std::size_t i) {
  return r.source + (i < r.lines.size() ? " line " + std::to_string(r.lines[i]) : " sample " + std::to_string(i));
}

[[noreturn]] inline void bad_sample(const Record& r, std::size_t i, const char* column, double v, const std::string& why) {
  throw FitError(FitError::Kind::data, sample_ref(r, i) + ", column " + column + ": " + text::number_text(v) + " " + why, column,
                 i, v);
}

[[noreturn]] inline void bad_size(const Record& r, const char* column, std::size_t n, std::size_t want) {
  throw FitError(FitError::Kind::data,
                 r.source + ": " + column + " has " + std::to_string(n) + " samples, x has " + std::to_string(want), column,
                 no_index, static_cast<double>(n));
}

// Every record: columns of one length, finite samples, x within [input_min, input_max],
// t strictly increasing when given; and enough samples in all for `parameters`
// (two per parameter). Returns the number of samples; throws FitError (data).
inline std::size_t check_records(const std::vector<Record>& recs, double input_min, double input_max,
                                 std::size_t parameters) {
  if (recs.empty()) throw FitError(FitError::Kind::data, "no records", "records", no_index, 0.0);
  std::size_t total = 0;
  for (const Record& r : recs) {
    if (r.z.size() != r.x.size()) bad_size(r, "z", r.z.size(), r.x.size());
    if (!r.t.empty() && r.t.size() != r.x.size()) bad_size(r, "t", r.t.size(), r.x.size());
    for (std::size_t i = 0; i < r.x.size(); ++i) {
      if (!r.t.empty()) {
        if (!std::isfinite(r.t[i])) bad_sample(r, i, "t", r.t[i], "is not a finite number");
        if (i > 0 && !(r.t[i] > r.t[i - 1])) bad_sample(r, i, "t", r.t[i], "is not after the previous");
      }
      if (!std::isfinite(r.x[i])) bad_sample(r, i, "x", r.x[i], "is not a finite number");
      if (!std::isfinite(r.z[i])) bad_sample(r, i, "z", r.z[i], "is not a finite number");
      if (r.x[i] < input_min || r.x[i] > input_max)
        throw FitError(FitError::Kind::data, text::outside_input_range_text(sample_ref(r, i), r.x[i], input_min, input_max),
                       "x", i, r.x[i]);
    }
    if (r.fit_from >= r.x.size() && !r.x.empty())
      throw FitError(FitError::Kind::data,
                     r.source + ": the start-up skipped (" + std::to_string(r.fit_from) + " samples) leaves none of its " +
                         std::to_string(r.x.size()) + " samples to fit",
                     "fit_from", no_index, static_cast<double>(r.fit_from));
    if (!r.held_out.empty() && r.held_out.size() != r.x.size()) bad_size(r, "held_out", r.held_out.size(), r.x.size());
    for (std::size_t i = r.fit_from; i < r.x.size(); ++i) total += r.counts(i) ? 1 : 0;
  }
  if (total < 2 * parameters)
    throw FitError(FitError::Kind::data,
                   "too few samples: " + std::to_string(total) + " for " + std::to_string(parameters) +
                       " parameters (need at least " + std::to_string(2 * parameters) + ")",
                   "samples", no_index, static_cast<double>(total));
  return total;
}

// The sample period of a record for creep's coefficients (math.md §8.1): its time
// column, uniform to 1 %. Throws FitError (data) naming the line of the first step off.
inline double record_period(const Record& r) {
  if (r.t.size() != r.x.size() || r.t.size() < 2)
    throw FitError(FitError::Kind::data,
                   r.source + ": creep needs the record's time column t (one time per sample, at least two)", "t",
                   no_index, static_cast<double>(r.t.size()));
  const text::UniformPeriod u = text::uniform_period(r.t);
  if (!u.uniform())
    throw FitError(FitError::Kind::data,
                   sample_ref(r, u.bad) + ", " + text::nonuniform_step_text(u, "creep"),
                   "t", u.bad, u.bad_step);
  return u.period;
}

}  // namespace detail
}  // namespace pihyst::identify
