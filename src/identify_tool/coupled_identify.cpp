#include "pihyst/identify_tool/coupled_identify.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <stdexcept>

#include <Eigen/Dense>

#include "pihyst/coupling_matrix.hpp"
#include "pihyst/identify/fit.hpp"
#include "pihyst/text/error_text.hpp"
#include "pihyst/text/number_text.hpp"

namespace pihyst::identify_tool {
namespace {

namespace id = pihyst::identify;

std::string column(char c, std::size_t axis) { return std::string(1, c) + std::to_string(axis); }

// "x12" -> 12; npos when the name is not c followed by digits only.
std::size_t column_index(const std::string& name, char c) {
  if (name.size() < 2 || name[0] != c) return std::string::npos;
  for (std::size_t i = 1; i < name.size(); ++i)
    if (name[i] < '0' || name[i] > '9') return std::string::npos;
  if (name.size() > 2 && name[1] == '0') return std::string::npos;  // "x01" is not axis 1
  return static_cast<std::size_t>(std::strtoul(name.c_str() + 1, nullptr, 10));
}

// Axis i's displacement as the fitted model gives it, in the decoupled coordinates w (its
// output offset included): ĝ_i of every sample of every record.
std::vector<std::vector<double>> fitted_outputs(const IdentifiedModel& m, const std::vector<id::Record>& recs) {
  std::vector<std::vector<double>> out;
  for (std::size_t r = 0; r < recs.size(); ++r) {
    id::Record rec = recs[r];
    if (r < m.fit.report.record_velocities.size()) rec.velocity = m.fit.report.record_velocities[r];  // rate fits
    std::vector<double> g = id::predict(m.fit, rec);
    for (double& v : g) v += m.z_offset;
    out.push_back(std::move(g));
  }
  return out;
}

// A first K, before any model: row i from z_i = c(x_i) + Σ_{j≠i} K_ij z_j, with c a cubic in
// x_i standing in for Γ_i and the other axes' readings for their Γ_j (z_j ≈ g_j when K ≈ I).
// It takes most of the coupling out of the first fits' w (a fit on the raw z of an
// ill-conditioned plant can absorb the crosstalk into weights no compensator takes); the
// alternation then removes what it leaves. K = I where it is not well posed.
constexpr double max_initial_coupling = 0.25;

std::vector<double> initial_coupling(const std::vector<AxesRecord>& raw, std::size_t a) {
  std::vector<double> k(a * a, 0.0);
  for (std::size_t i = 0; i < a; ++i) k[i * a + i] = 1.0;
  std::size_t rows = 0;
  for (const AxesRecord& r : raw) rows += r.x[0].size();
  for (std::size_t i = 0; i < a; ++i) {
    Eigen::MatrixXd G(rows, 4 + a - 1);
    Eigen::VectorXd y(rows);
    std::size_t row = 0;
    for (const AxesRecord& r : raw)
      for (std::size_t q = 0; q < r.x[0].size(); ++q, ++row) {
        const auto e = static_cast<Eigen::Index>(row);
        const double x = r.x[i][q];
        G(e, 0) = 1.0, G(e, 1) = x, G(e, 2) = x * x, G(e, 3) = x * x * x;
        for (std::size_t j = 0, c = 4; j < a; ++j)
          if (j != i) G(e, static_cast<Eigen::Index>(c++)) = r.z[j][q];
        y(e) = r.z[i][q];
      }
    const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(G);
    if (static_cast<std::size_t>(qr.rank()) < 4 + a - 1) continue;
    const Eigen::VectorXd sol = qr.solve(y);
    for (std::size_t j = 0, c = 4; j < a; ++j)  // a crosstalk beyond 25 % is the cubic's error, not K's
      if (j != i) k[i * a + j] = std::clamp(sol(static_cast<Eigen::Index>(c++)), -max_initial_coupling, max_initial_coupling);
  }
  CouplingMatrix<double> check;
  if (check.configure(Span<const double>(k.data(), k.size()), a)) {
    std::fill(k.begin(), k.end(), 0.0);
    for (std::size_t i = 0; i < a; ++i) k[i * a + i] = 1.0;
  }
  return k;
}

}  // namespace

std::string axis_name(const std::string& name, std::size_t axis) {
  return (name.empty() ? std::string("axis") : name + "-axis") + std::to_string(axis);
}

std::size_t record_axes(const std::vector<std::string>& header, const std::string& source) {
  std::size_t a = 0;
  bool any = false;
  for (const std::string& h : header)
    for (char c : {'x', 'z'}) {
      const std::size_t i = column_index(h, c);
      if (i == std::string::npos) continue;
      any = true;
      a = std::max(a, i + 1);
    }
  if (!any) return 0;
  for (std::size_t i = 0; i < a; ++i)
    for (char c : {'x', 'z'}) {
      const std::string name = column(c, i);
      if (std::find(header.begin(), header.end(), name) == header.end())
        throw io::InputError(source + ": missing column " + name + " (axis " + std::to_string(i) + "'s " +
                                 (c == 'x' ? "input, V" : "reading, um") + "): a record of " + std::to_string(a) +
                                 " axes has the columns t, x0..x" + std::to_string(a - 1) + ", z0..z" +
                                 std::to_string(a - 1),
                             name);
    }
  return a;
}

CoupledIdentified identify_coupled(const std::vector<AxesRecord>& raw, const IdentifySettings& s, const std::string& data) {
  check_identify_settings(s);
  if (raw.empty()) throw io::InputError("identify: no records", "records");
  if (s.dynamics)
    throw io::InputError("--dynamics: the linear dynamics are fitted on one-axis records (t,x,z) only, not on records of "
                         "coupled axes", "dynamics");
  const std::size_t a = raw.front().axes();
  if (a < 2 || a > max_coupling_axes)
    throw io::InputError(raw.front().source + ": " + std::to_string(a) + " axes: a coupled identification takes 2 to " +
                             std::to_string(max_coupling_axes),
                         "axes", no_index, static_cast<double>(a));
  for (const AxesRecord& r : raw) {
    if (r.axes() != a || r.z.size() != a)
      throw io::InputError(r.source + ": " + std::to_string(r.axes()) + " axes, the first record " + std::to_string(a) +
                               " (every record has the same columns)",
                           "axes", no_index, static_cast<double>(r.axes()));
    // every column as long as x0 (and t, when given), and finite: checked before anything
    // reads them (Python passes arrays of any lengths), naming the column
    const std::size_t len = r.x[0].size();
    for (std::size_t j = 0; j < a; ++j)
      for (const auto& [name, col] : {std::pair<char, const std::vector<double>*>{'x', &r.x[j]}, {'z', &r.z[j]}}) {
        if (col->size() != len)
          throw io::InputError(r.source + ": column " + column(name, j) + " has " + std::to_string(col->size()) +
                                   " samples, x0 " + std::to_string(len) + " (every column of a record has one length)",
                               column(name, j), no_index, static_cast<double>(col->size()));
        for (std::size_t i = 0; i < col->size(); ++i)
          if (!std::isfinite((*col)[i]))
            throw io::InputError(r.source + ": column " + column(name, j) + ", sample " + std::to_string(i) + " = " +
                                     text::number_text((*col)[i]) + ": must be a finite number",
                                 column(name, j), i, (*col)[i]);
      }
    if (!r.t.empty() && r.t.size() != len)
      throw io::InputError(r.source + ": column t has " + std::to_string(r.t.size()) + " samples, x0 " + std::to_string(len),
                           "t", no_index, static_cast<double>(r.t.size()));
  }
  // An axis whose input never moves leaves its column of K (and its own model) unidentifiable.
  for (std::size_t j = 0; j < a; ++j) {
    double lo = HUGE_VAL, hi = -HUGE_VAL;
    for (const AxesRecord& r : raw)
      for (double x : r.x[j]) lo = std::min(lo, x), hi = std::max(hi, x);
    if (!(hi > lo))
      throw io::InputError(data + ": axis " + std::to_string(j) + " (column " + column('x', j) +
                               ") never moves" + (std::isfinite(lo) ? " (every x" + std::to_string(j) + " = " + text::number_text(lo) + " V)" : "") +
                               ": its hysteresis and the coupling K (column " + std::to_string(j) +
                               ") are not identifiable; record it moving",
                           column('x', j), no_index, std::isfinite(lo) ? lo : 0.0);
  }

  CoupledIdentified out;
  out.coupling = initial_coupling(raw, a);
  std::vector<std::vector<id::Record>> recs(a);                       // per axis, (x_i, w_i)
  std::vector<std::vector<std::vector<double>>> g(a);                 // per axis, per record, ĝ_i
  std::vector<double> previous_step;  // the step before, for the extrapolation below
  bool restarted = false;
  for (std::size_t it = 0; it < max_coupling_iterations; ++it) {
    bool restart = false;
    CouplingMatrix<double> k;
    if (Error e = k.configure(Span<const double>(out.coupling.data(), out.coupling.size()), a))
      throw std::runtime_error("identify (" + data + "): the coupling fitted is refused: " + text::to_string(e) +
                               " (the axes' motions in the records are too alike to tell their coupling apart)");
    // 1. Each axis's own model on the decoupled readings w = K⁻¹ z (math.md §9.2).
    out.axes.clear();
    for (std::size_t i = 0; i < a; ++i) {
      recs[i].clear();
      for (const AxesRecord& r : raw) {
        const std::size_t n = r.x[0].size();
        std::vector<double> w(n);
        std::vector<double> zs(a), ws(a);
        for (std::size_t q = 0; q < n; ++q) {
          for (std::size_t j = 0; j < a; ++j) {
            if (r.x[j].size() != n || r.z[j].size() != n)
              throw io::InputError(r.source + ": columns of different lengths (x0 " + std::to_string(n) + ", " +
                                       column(r.x[j].size() != n ? 'x' : 'z', j) + " " +
                                       std::to_string(r.x[j].size() != n ? r.x[j].size() : r.z[j].size()) + ")",
                                   column(r.x[j].size() != n ? 'x' : 'z', j));
            zs[j] = r.z[j][q];
          }
          k.solve(zs.data(), ws.data());
          w[q] = ws[i];
        }
        recs[i].push_back(identify_record(r.source + " (axis " + std::to_string(i) + ": x" + std::to_string(i) +
                                              (it == 0 ? ", z" : ", w") + std::to_string(i) + ")",
                                          r.t, r.x[i], std::move(w), r.lines, s));
      }
      try {
        out.axes.push_back(identify_model(recs[i], s, data + " axis " + std::to_string(i)));
      } catch (const io::InputError&) {
        throw;
      } catch (const std::runtime_error&) {
        if (it != 0 || restarted) throw;
        restart = true;  // the first K was too far off for this axis's fit: start again from K = I
        break;
      }
      out.axes.back().model.name = axis_name(s.name, i);
      g[i] = fitted_outputs(out.axes.back(), recs[i]);
    }
    if (restart) {
      restarted = true;
      std::fill(out.coupling.begin(), out.coupling.end(), 0.0);
      for (std::size_t q = 0; q < a; ++q) out.coupling[q * a + q] = 1.0;
      it = static_cast<std::size_t>(-1);  // (++it: 0)
      continue;
    }
    // 2. Each row of K with K_ii = 1: z_i − ĝ_i = Σ_{j≠i} K_ij ĝ_j, least squares over the
    // samples every axis fits (math.md §9.6).
    std::vector<double> next = out.coupling;
    for (std::size_t i = 0; i < a; ++i) {
      std::size_t rows = 0;
      for (std::size_t r = 0; r < raw.size(); ++r) {
        std::size_t from = 0;
        for (std::size_t j = 0; j < a; ++j) from = std::max(from, out.axes[j].starts[r].fit_from);
        rows += raw[r].x[0].size() - std::min(from, raw[r].x[0].size());
      }
      Eigen::MatrixXd G(rows, a - 1);
      Eigen::VectorXd y(rows);
      std::size_t row = 0;
      for (std::size_t r = 0; r < raw.size(); ++r) {
        std::size_t from = 0;
        for (std::size_t j = 0; j < a; ++j) from = std::max(from, out.axes[j].starts[r].fit_from);
        for (std::size_t q = from; q < raw[r].x[0].size(); ++q, ++row) {
          y(static_cast<Eigen::Index>(row)) = raw[r].z[i][q] - g[i][r][q];
          for (std::size_t j = 0, c = 0; j < a; ++j)
            if (j != i) G(static_cast<Eigen::Index>(row), static_cast<Eigen::Index>(c++)) = g[j][r][q];
        }
      }
      const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(G);
      if (static_cast<std::size_t>(qr.rank()) < a - 1)
        throw io::InputError(data + ": the other axes' displacements seen by axis " + std::to_string(i) +
                                 " are linearly dependent in the records: the coupling K's row " + std::to_string(i) +
                                 " is not identifiable; record the axes moving independently",
                             "z" + std::to_string(i));
      const Eigen::VectorXd kr = qr.solve(y);
      for (std::size_t j = 0, c = 0; j < a; ++j)
        if (j != i) next[i * a + j] = kr(static_cast<Eigen::Index>(c++));
    }
    out.last_change = 0;
    std::vector<double> step(next.size());
    for (std::size_t q = 0; q < next.size(); ++q) {
      step[q] = next[q] - out.coupling[q];
      out.last_change = std::max(out.last_change, std::fabs(step[q]));
    }
    out.coupling = next;
    out.iterations = it + 1;
    if (out.last_change < coupling_tolerance) break;
    // The alternation converges linearly: an axis's own fit absorbs the part of the other
    // axes' leftover coupling its plays can represent, a fraction ρ each time. Two steps in
    // a row give ρ (their ratio); the limit is then K + ρ/(1 − ρ) ΔK (Aitken's Δ²).
    if (!previous_step.empty()) {
      double dot = 0, norm = 0;
      for (std::size_t q = 0; q < step.size(); ++q) dot += step[q] * previous_step[q], norm += previous_step[q] * previous_step[q];
      const double rho = norm > 0 ? dot / norm : 0.0;
      if (rho > 0 && rho < 0.98)
        for (std::size_t q = 0; q < step.size(); ++q) out.coupling[q] += rho / (1 - rho) * step[q];
      previous_step.clear();  // the next step starts a new pair
    } else {
      previous_step = step;
    }
  }

  if (out.last_change >= coupling_tolerance)
    out.warnings.push_back("the coupling K had not settled after " + std::to_string(out.iterations) +
                           " alternations (its last change " + text::number_text(out.last_change) + ")");
  CouplingMatrix<double> k;
  if (Error e = k.configure(Span<const double>(out.coupling.data(), out.coupling.size()), a))
    throw std::runtime_error("identify (" + data + "): the coupling fitted is refused: " + text::to_string(e));
  out.condition_number = k.condition_number();
  // The coupled model against the records: z = K ĝ (coupling_matrix.hpp's apply, math.md §9.1).
  out.rms_error.assign(a, 0.0);
  out.max_error.assign(a, 0.0);
  std::vector<std::size_t> count(a, 0);
  std::vector<double> gs(a), zs(a);
  for (std::size_t r = 0; r < raw.size(); ++r) {
    std::size_t from = 0;
    for (std::size_t j = 0; j < a; ++j) from = std::max(from, out.axes[j].starts[r].fit_from);
    for (std::size_t q = from; q < raw[r].x[0].size(); ++q) {
      for (std::size_t j = 0; j < a; ++j) gs[j] = g[j][r][q];
      k.apply(gs.data(), zs.data());
      for (std::size_t i = 0; i < a; ++i) {
        const double e = zs[i] - raw[r].z[i][q];
        out.rms_error[i] += e * e;
        out.max_error[i] = std::max(out.max_error[i], std::fabs(e));
        ++count[i];
      }
    }
  }
  for (std::size_t i = 0; i < a; ++i) out.rms_error[i] = count[i] ? std::sqrt(out.rms_error[i] / static_cast<double>(count[i])) : 0.0;
  return out;
}

nlohmann::json coupled_identify_json(const CoupledIdentified& m, const IdentifySettings& s, std::size_t records) {
  using nlohmann::json;
  const std::size_t a = m.axes.size();
  json axes = json::array();
  double rms = 0, mx = 0;
  std::size_t samples = 0;
  std::vector<std::string> warnings = m.warnings;
  for (std::size_t i = 0; i < a; ++i) {
    json j = identify_json(m.axes[i], s, records);
    j["axis"] = i;
    j["name"] = m.axes[i].model.name;
    j["decoupled_rms_error"] = j["rms_error"];  // the axis's own model on w_i
    j["decoupled_max_error"] = j["max_error"];
    j["rms_error"] = m.rms_error[i];  // the coupled model on z_i
    j["max_error"] = m.max_error[i];
    rms = std::max(rms, m.rms_error[i]);
    mx = std::max(mx, m.max_error[i]);
    samples = m.axes[i].fit.report.samples;
    for (const std::string& w : m.axes[i].warnings) warnings.push_back("axis " + std::to_string(i) + ": " + w);
    axes.push_back(j);
  }
  json k = json::array();
  for (std::size_t i = 0; i < a; ++i) {
    json row = json::array();
    for (std::size_t j = 0; j < a; ++j) row.push_back(m.coupling[i * a + j]);
    k.push_back(row);
  }
  json out;
  out["axes_count"] = a;
  out["records"] = records;
  out["samples"] = samples;
  out["method"] = s.method;
  out["rms_error"] = rms;
  out["max_error"] = mx;
  out["coupling_matrix"] = k;
  out["coupling_condition_number"] = m.condition_number;
  out["coupling_convention"] = "diag(K) = 1 (math.md §9.6)";
  out["coupling_iterations"] = m.iterations;
  out["coupling_last_change"] = m.last_change;
  out["axes"] = axes;
  out["warnings"] = warnings;
  out["units"] = "um";
  return out;
}

}  // namespace pihyst::identify_tool
