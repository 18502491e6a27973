#pragma once
// Creep weights from the records' holds (math.md §8.5). While the input is held the plays do
// not move, so whatever the output does then is creep alone: within a hold
//     S^-1[z(t)] - mean_hold S^-1[z] = sum_ji u_ji (c_ji(t) - mean_hold c_ji),
// linear in the creep weights, with the hold's unknown level removed by the demeaning. No
// threshold structure, rate effect or layout error of H can enter these rows, which is what
// the joint fit of eq (6) cannot prevent: there fast creep operators on ramps act as
// speed-dependent threshold shifts and patch H's structural error. A hold counts after an
// input change (a rest at a record's start has no creep to show), from `settle` after its
// first sample (the actuator's dynamics and rate transients are not creep), when at least
// `hold_min_s` remain; the input is held while it stays within `hold_tolerance` of the hold's
// first sample. The ridge uses one scale for every column, so a time constant
// the holds cannot see (e.g. shorter than the settle) keeps a weight near 0.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

#include <Eigen/Dense>

#include "pihyst/creep.hpp"
#include "pihyst/dead_zone.hpp"
#include "pihyst/identify/least_squares.hpp"
#include "pihyst/identify/options.hpp"
#include "pihyst/identify/records.hpp"

namespace pihyst::identify::detail {

struct HoldFit {
  Eigen::VectorXd u;  // the creep weights, in the regression's column order
  bool ok = false;
};

// The records' usable holds (no fit): their number and length, for the report and the
// refusal of records without one.
struct HoldScan {
  std::size_t holds = 0, samples = 0;
  double seconds = 0;
};

// Calls f(record index, first usable sample, end) for each usable hold (none in a
// record's start-up, before its fit_from).
template <class F>
void for_each_hold(const std::vector<Record>& recs, const std::vector<double>& periods, const CreepFitOptions& c, F&& f) {
  for (std::size_t ri = 0; ri < recs.size(); ++ri) {
    const std::vector<double>& x = recs[ri].x;
    const auto settle = static_cast<std::size_t>(std::ceil(c.hold_settle_s / periods[ri] - 1e-9));
    const auto min_hold = static_cast<std::size_t>(std::ceil(c.hold_min_s / periods[ri] - 1e-9));
    std::size_t start = 0;
    bool moved = false;  // the input changed before this hold
    for (std::size_t i = 1; i <= x.size(); ++i) {
      if (i < x.size() && std::fabs(x[i] - x[start]) <= c.hold_tolerance) continue;
      const std::size_t first = start + settle;
      bool counted = moved && first < i && first >= recs[ri].fit_from && i - first >= std::max<std::size_t>(min_hold, 2);
      for (std::size_t k = first; counted && !recs[ri].held_out.empty() && k < i; ++k) counted = recs[ri].counts(k);
      if (counted) f(ri, first, i);
      moved = moved || i < x.size();
      start = i;
    }
  }
}

inline HoldScan scan_holds(const std::vector<Record>& recs, const std::vector<double>& periods, const CreepFitOptions& c) {
  HoldScan s;
  for_each_hold(recs, periods, c, [&](std::size_t ri, std::size_t first, std::size_t end) {
    ++s.holds;
    s.samples += end - first;
    s.seconds += periods[ri] * static_cast<double>(end - first);
  });
  return s;
}

// The creep weights (per (threshold, tau) or per threshold averaged, as the regression's
// columns) from the holds, the inverse dead zone `y` (eq (5)'s form on the z axis) and each threshold's relaxed play
// weight `profile` taken from a fit without creep. The holds of a staircase move every
// threshold alike, so they cannot tell the thresholds' shares apart: the creep is taken
// proportional to the hysteresis, u_ji = profile_j g_i (the displacement creeps by a
// fraction of itself, the usual logarithmic law), and the holds give the spectrum g (one
// weight per tau; averaged: one, spread evenly over the tau).
inline HoldFit fit_creep_from_holds(const std::vector<Record>& recs, const std::vector<double>& periods,
                                    const CreepFitOptions& c, const DeadZoneSet<double>& y,
                                    const std::vector<double>& profile) {
  const std::size_t nr = c.thresholds.size(), nt = c.time_constants.size();
  const std::size_t cols = c.averaged ? 1 : nt;
  const std::vector<double> unit(nr * nt, 1.0);
  HoldFit out;
  std::size_t holds = 0;
  QrAccumulator acc(cols);
  std::vector<double> rows, rhs, row(cols);
  // the creep states of each record, advanced sample by sample; the holds are visited in order
  std::size_t cur = static_cast<std::size_t>(-1), at = 0;
  CreepBank<double> bank;
  for_each_hold(recs, periods, c, [&](std::size_t ri, std::size_t first, std::size_t end) {
    const Record& rec = recs[ri];
    if (ri != cur) {
      cur = ri;
      at = 0;
      if (bank.configure({c.thresholds, c.time_constants, unit, periods[ri]})) return;  // validated before
      bank.relax(rec.x.empty() ? 0.0 : rec.x[0]);
    }
    for (; at < first; ++at) bank.advance(rec.x[at]);
    rows.clear();
    rhs.clear();
    for (; at < end; ++at) {
      const Span<const double> cs = bank.state();  // before x_at: K depends on x up to at - 1
      std::fill(row.begin(), row.end(), 0.0);
      for (std::size_t j = 0; j < nr; ++j)
        for (std::size_t t = 0; t < nt; ++t)
          row[c.averaged ? 0 : t] += profile[j] * cs[j * nt + t] / (c.averaged ? static_cast<double>(nt) : 1.0);
      rows.insert(rows.end(), row.begin(), row.end());
      rhs.push_back(y.apply(rec.z[at]));
      bank.advance(rec.x[at]);
    }
    const std::size_t n = rhs.size();
    std::vector<double> mean(cols + 1, 0.0);
    for (std::size_t i = 0; i < n; ++i) {
      for (std::size_t k = 0; k < cols; ++k) mean[k] += rows[i * cols + k];
      mean[cols] += rhs[i];
    }
    for (double& m : mean) m /= static_cast<double>(n);
    for (std::size_t i = 0; i < n; ++i) {
      for (std::size_t k = 0; k < cols; ++k) row[k] = rows[i * cols + k] - mean[k];
      acc.add(row.data(), rhs[i] - mean[cols]);
    }
    ++holds;
  });
  if (holds == 0) return out;
  Eigen::MatrixXd raug = acc.factor();
  const auto q = raug.rows(), p = q - 1;
  const double common = std::sqrt(raug.leftCols(p).squaredNorm() / static_cast<double>(p));
  Eigen::MatrixXd stacked = Eigen::MatrixXd::Zero(q + p, q);
  stacked.topRows(q) = raug;
  for (Eigen::Index k = 0; k < p; ++k) stacked(q + k, k) = std::sqrt(c.ridge) * common;
  Eigen::HouseholderQR<Eigen::MatrixXd> qr(stacked);
  const Eigen::MatrixXd r = qr.matrixQR().topRows(q).triangularView<Eigen::Upper>();
  const Eigen::VectorXd g = r.topLeftCorner(p, p).triangularView<Eigen::Upper>().solve(r.col(p).head(p));
  out.u.resize(static_cast<Eigen::Index>(c.averaged ? nr : nr * nt));
  for (std::size_t j = 0; j < nr; ++j)
    for (std::size_t t = 0; t < (c.averaged ? 1 : nt); ++t)
      out.u(static_cast<Eigen::Index>(c.averaged ? j : j * nt + t)) = profile[j] * g(static_cast<Eigen::Index>(t));
  out.ok = out.u.allFinite() && common > 0;
  return out;
}

}  // namespace pihyst::identify::detail
