// Every inverse method on every model feature: model o compensator = identity.
//
// Methods: classical, singularity-free, preview. Features: plain PI, dead zones, creep
// (math.md §8.4), a rate law (math.md §5). Motions: periodic (the model's own output on
// the 0 -> 10 -> 0 V major-loop triangle, three cycles) and non-periodic (linear ramps
// between random extrema inside the reachable range; the triangle in z for the singularity-free
// method off its major loop and the preview). Each cell drives the compensator,
// applies its x to an independent instance of the forward model (RateDependentPiModel,
// which shares no state with the compensator) and asserts the tracking error.
//
// Tolerances, from the math: the classical and singularity-free inverses are exact
// (eq (8), Table I on the major loop), so |z - z_d| <= 1e-9 x the z span (round-off of a
// few thousand samples of sums of ~12 terms is ~1e-13 of it). The preview is exact except
// one sample per reversal, whose error stays below one sample's step of z_d (§4.3). With
// creep that sample's H output lies between H's last output and its desired one,
// y_d - K_k, so its error is below the step of H's desired, |Δz_d - ΔK| (no dead zone),
// which exceeds |Δz_d| where the creep moves against the motion; ΔK is the forward
// model's own creep output (RateDependentPiModel::creep()), not the compensator's.
// Combinations that cannot work are refused at configuration, naming the method:
// classical on an ill-conditioned model (eq (9) needs every S_k > 0) and preview with a
// rate law. The singularity-free method is the paper's approximation off its major loop
// (§3.3); there the preview is the exact method, so that cell asserts only that the preview
// beats it.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include <pihyst/compensator.hpp>
#include <pihyst/offline/trajectory_tools.hpp>
#include <pihyst/paper.hpp>
#include <pihyst/rate_model.hpp>
#include <pihyst/text/error_text.hpp>

namespace {

using pihyst::Method;

enum class Feature { plain, dead_zones, creep, rate_law };
enum class Motion { periodic, non_periodic };

const char* feature_name(Feature f) {
  return f == Feature::plain ? "plain" : f == Feature::dead_zones ? "dead zones" : f == Feature::creep ? "creep" : "rate law";
}

// The parameters of one model, owned.
struct Model {
  std::vector<double> r, w, beta, d, ws, cr, ctau, cu;
  double sample_period = 1e-3;  // s; 6000 samples = 6 s, so the creep's 10 ms ... 10 s all act
  bool rate = false;

  pihyst::RateModelParams<double> params() const {
    pihyst::RateModelParams<double> p;
    p.model = {r, w, {}, d, ws, 0.0, 10.0};
    p.rate.source = pihyst::RateSource::external;  // the test gives both sides the same rate
    p.rate.sample_period = sample_period;
    if (rate) p.rate_slopes = {beta.data(), beta.size()};
    if (!cu.empty()) p.creep = {{cr.data(), cr.size()}, {ctau.data(), ctau.size()}, {cu.data(), cu.size()}, sample_period};
    return p;
  }
};

// well_conditioned: S = [0.8, 1.1, 1.3, 1.45, 1.55, 1.6] (every method can invert it).
// Otherwise the Section III-D plant (S_0 < 0: singularity-free and preview only).
Model make_model(bool well_conditioned, Feature f) {
  Model m;
  if (well_conditioned) {
    m.r = {0, 0.5, 1, 2, 3, 4};
    m.w = {0.8, 0.3, 0.2, 0.15, 0.1, 0.05};
    // w_k(v) = w_k + beta_k v stays well-conditioned for v <= 20 (the rates below reach ~10)
    m.beta = {0.004, -0.002, 0.001, 0.0005, -0.0005, 0.0003};
    m.d = {0};
    m.ws = {1};
  } else {
    const auto p = pihyst::paper::sec3d_model();
    m.r.assign(p.play_thresholds.begin(), p.play_thresholds.end());
    m.w.assign(p.play_weights.begin(), p.play_weights.end());
    m.d = {0};
    m.ws = {1};
  }
  if (f == Feature::dead_zones) {
    if (well_conditioned) {
      m.d = {0, 4, 7};
      m.ws = {0.9, -0.2, 0.15};  // cumulative 0.9, 0.7, 0.85 > 0
    } else {
      m.d = {pihyst::paper::sec3d_dz_thresholds.begin(), pihyst::paper::sec3d_dz_thresholds.end()};
      m.ws = {pihyst::paper::sec3d_dz_weights.begin(), pihyst::paper::sec3d_dz_weights.end()};
    }
  }
  if (f == Feature::creep) {
    // creep on every play threshold, per tau, 10 ms ... 10 s, in proportion to the
    // hysteresis (the law of §8.5): u_ji = 0.01 w_j per decade, about 4 % in all
    m.cr = m.r;
    m.ctau = {1e-2, 1e-1, 1, 10};
    for (double wj : m.w)
      for (std::size_t i = 0; i < m.ctau.size(); ++i) m.cu.push_back(0.01 * wj);
  }
  m.rate = f == Feature::rate_law;
  return m;
}

struct Cell {
  double max_error = 0;         // over every sample
  double max_error_exact = 0;   // over the samples not excused (preview: one per reversal)
  std::size_t excused = 0;      // preview: samples over 1e-9 x span whose error is below the local step
  std::size_t over_step = 0;    // preview: samples over 1e-9 x span and over the local step
  std::size_t out_of_reach = 0;  // preview: inexact samples no input in range reaches (see reach_bound)
  std::size_t clamped = 0;
  pihyst::PreviewStatus status;
  double span = 0;
};

// z_d for the motion: the model's own output on the input triangle (periodic), or ramps
// between random extrema of z inside [lo, hi] (non-periodic).
std::vector<double> desired(const Model& m, Motion motion, double lo, double hi) {
  if (motion == Motion::non_periodic) return pihyst::offline::random_ramps(7, 12, lo, hi, lo, 500, 0.3 * (hi - lo));
  if (hi > lo) {  // a triangle in z, three periods, 500 samples per leg
    std::vector<double> z;
    for (int leg = 0; leg < 6; ++leg)
      for (int k = 0; k < 500; ++k) z.push_back(leg % 2 == 0 ? lo + (hi - lo) * k / 500.0 : hi - (hi - lo) * k / 500.0);
    z.push_back(lo);
    return z;
  }
  // lo == hi: the model's own output on its major loop (Table I's path)
  pihyst::RateDependentPiModel<double> g;
  EXPECT_FALSE(g.configure(m.params()));
  g.relax_creep(0.0);
  const pihyst::paper::TrianglePath path{10.0, 1e-2, 6};
  std::vector<double> z;
  for (std::size_t i = 0; i < path.size(); ++i) z.push_back(g.step(path[i], 0.0));
  return z;
}

// The rate the weights follow, the same on both sides: |dz_d/dt| (the law's own source).
std::vector<double> rates(const std::vector<double>& z, double T) {
  std::vector<double> v(z.size(), 0.0);
  for (std::size_t i = 1; i < z.size(); ++i) v[i] = std::fabs(z[i] - z[i - 1]) / T;
  return v;
}

// What one sample can reach, given the forward model's state before it (no dead zone):
// z_k = H(x_k) + K_k, K_k from the inputs before x_k, so the extreme of z_k over x_k in
// [0, 10] V on a grid of 2e-4 V, widened by the grid's error max|S_k| x 1e-4 (H is
// Lipschitz in x with the largest |S_k|). Returns the lowest z (low) or the highest.
double reach_bound(const pihyst::RateDependentPiModel<double>& plant, const Model& m, bool low) {
  double lip = 0, s = 0;
  for (double wk : m.w) s += wk, lip = std::fmax(lip, std::fabs(s));
  const double k = plant.creep().output();
  double best = low ? 1e300 : -1e300;
  for (int i = 0; i <= 50000; ++i) {
    pihyst::PiModel<double> h = plant.model();
    const double z = h.step(10.0 * i / 50000.0) + k;
    best = low ? std::fmin(best, z) : std::fmax(best, z);
  }
  return low ? best - lip * 1e-4 : best + lip * 1e-4;
}

template <class Comp>
Cell run(const Model& m, Method method, const std::vector<double>& z, bool check_reach = false) {
  Comp comp;
  pihyst::CompensatorOptions<double> opt;
  opt.method = method;
  const pihyst::RateModelParams<double> p = m.params();
  const pihyst::Error e = comp.configure(p, opt);
  EXPECT_FALSE(e) << pihyst::text::to_string(e);
  pihyst::RateDependentPiModel<double> plant;
  EXPECT_FALSE(plant.configure(p));
  plant.relax_creep(comp.input_min() > 0 ? comp.input_min() : 0.0);  // both at rest at the first input
  const auto targets = pihyst::offline::next_extremum_targets(z);
  const std::vector<double> v = rates(z, m.sample_period);
  Cell c;
  std::vector<double> k_creep, errors;
  std::vector<std::size_t> inexact;
  double lo = z[0], hi = z[0];
  for (double zi : z) lo = std::fmin(lo, zi), hi = std::fmax(hi, zi);
  c.span = hi - lo;
  const double tol = 1e-9 * c.span;
  for (std::size_t i = 0; i < z.size(); ++i) {
    pihyst::StepInput<double> in;
    in.z = z[i];
    in.target = targets.value[i];
    in.target_known = targets.known[i] != 0;
    if (m.rate) in.rate = v[i];
    const pihyst::StepResult<double> r = comp.step(in);
    if (r.flags & (pihyst::step_clamped_low | pihyst::step_clamped_high)) ++c.clamped;
    pihyst::RateDependentPiModel<double> before;
    if (check_reach) before = plant;
    k_creep.push_back(plant.creep().output());  // K_i of the forward model
    const double signed_err = plant.step(r.x, m.rate ? v[i] : 0.0) - z[i];
    const double err = std::fabs(signed_err);
    c.max_error = std::fmax(c.max_error, err);
    if (method == Method::preview && err > tol) {
      inexact.push_back(i);
      errors.push_back(err);
      if (check_reach) {
        const double bound = reach_bound(before, m, signed_err > 0);
        c.out_of_reach += signed_err > 0 ? bound > z[i] : bound < z[i];
      }
    } else {
      c.max_error_exact = std::fmax(c.max_error_exact, err);
    }
  }
  // The local step of a sample: of z_d, and (no dead zone) of H's desired z_d - K.
  const bool plain_output = m.d.size() == 1 && m.ws.size() == 1 && m.ws[0] == 1.0;
  auto step_at = [&](std::size_t i, std::size_t j) {
    const double dz = z[j] - z[i];
    return plain_output ? std::fmax(std::fabs(dz), std::fabs(dz - (k_creep[j] - k_creep[i]))) : std::fabs(dz);
  };
  for (std::size_t n = 0; n < inexact.size(); ++n) {
    const std::size_t i = inexact[n];
    const double step = std::fmax(i > 0 ? step_at(i - 1, i) : 0.0, i + 1 < z.size() ? step_at(i, i + 1) : 0.0);
    if (errors[n] <= step) ++c.excused;
    else ++c.over_step;
  }
  c.status = comp.preview_status();
  return c;
}

Cell run_cell(const Model& m, Method method, Motion motion, double lo, double hi, bool check_reach = false) {
  const std::vector<double> z = desired(m, motion, lo, hi);
  return m.rate ? run<pihyst::RateCompensator<double>>(m, method, z, check_reach)
                : run<pihyst::Compensator<double>>(m, method, z, check_reach);
}

std::string label(Method method, Feature f, Motion motion, bool wc) {
  return std::string(pihyst::method_name(method)) + " x " + feature_name(f) + " x " +
         (motion == Motion::periodic ? "periodic" : "non-periodic") + (wc ? " (well-conditioned)" : " (Section III-D)");
}

void expect_exact(const Cell& c, Method method, const std::string& what) {
  EXPECT_LE(c.max_error_exact, 1e-9 * c.span) << what << ": max error " << c.max_error;
  if (method == Method::preview) {
    EXPECT_EQ(c.over_step, 0u) << what;
    // one inexact sample per reversal at most (§4.3)
    EXPECT_LE(c.excused, c.status.reversals) << what;
    EXPECT_EQ(c.status.infeasible_segments, 0u) << what;
    EXPECT_EQ(c.status.late_reversals, 0u) << what;
    // the symptom: thousands of false reversals (there are 11 or 6 real ones)
    EXPECT_LE(c.status.reversals, 11u) << what;
  }
  std::printf("%-60s max |e| %.3g (span %.3g), excused %zu, reversals %llu\n", what.c_str(), c.max_error, c.span,
              c.excused, static_cast<unsigned long long>(c.status.reversals));
}

const Method kMethods[] = {Method::classical, Method::singularity_free, Method::preview};
const Feature kFeatures[] = {Feature::plain, Feature::dead_zones, Feature::creep, Feature::rate_law};
const Motion kMotions[] = {Motion::periodic, Motion::non_periodic};

}  // namespace

// A well-conditioned model: every method is exact on every feature and motion, except
// preview with a rate law, which is refused (below).
TEST(MethodMatrix, WellConditionedEveryMethodEveryFeatureEveryMotion) {
  for (Method method : kMethods)
    for (Feature f : kFeatures)
      for (Motion motion : kMotions) {
        if (method == Method::preview && f == Feature::rate_law) continue;
        const Model m = make_model(true, f);
        // reachable about 0 ... 14 (S_n x 10 V = 16 at most), and a descending branch from
        // 11 ends near sum w_k r_k = 1.15 at x = 0: stay well inside
        const Cell c = run_cell(m, method, motion, 2.0, 11.0);
        expect_exact(c, method, label(method, f, motion, true));
      }
}

// The Section III-D plant (S_0 < 0): singularity-free exact on its major loop, preview
// exact on both motions, with or without dead zone and creep.
TEST(MethodMatrix, IllConditionedSingularityFreeAndPreview) {
  for (Feature f : {Feature::plain, Feature::dead_zones}) {
    const Model m = make_model(false, f);
    const double hi = f == Feature::dead_zones ? 14.0 : 30.0;  // z of the major loop: 0 ... 15.8 / 33.5
    expect_exact(run_cell(m, Method::singularity_free, Motion::periodic, 0, 0), Method::singularity_free,
                 label(Method::singularity_free, f, Motion::periodic, false));
    for (Motion motion : kMotions)
      expect_exact(run_cell(m, Method::preview, motion, 1.5, hi), Method::preview, label(Method::preview, f, motion, false));
    // off the major loop the paper's mapping is approximate; the preview is the exact one
    const Cell sf = run_cell(m, Method::singularity_free, Motion::non_periodic, 1.5, hi);
    const Cell pv = run_cell(m, Method::preview, Motion::non_periodic, 1.5, hi);
    EXPECT_GT(sf.max_error, 10 * pv.max_error_exact) << feature_name(f);
  }
}

// The preview with creep as small as the 1e-9: as exact as without creep (the
// issue: 5.9 um rms and thousands of false reversals), and a creep as large as 20 %.
TEST(MethodMatrix, PreviewWithTinyCreep) {
  for (double share : {1e-9, 1e-6}) {
    Model m = make_model(false, Feature::creep);
    for (std::size_t j = 0; j < m.r.size(); ++j)
      for (std::size_t i = 0; i < m.ctau.size(); ++i) m.cu[j * m.ctau.size() + i] = share * m.w[j];
    for (Motion motion : kMotions) {
      const Cell c = run_cell(m, Method::preview, motion, 1.5, 30.0);
      expect_exact(c, Method::preview, "preview x creep share " + std::to_string(share) + (motion == Motion::periodic ? " periodic" : " non-periodic"));
    }
  }
}

// The Section III-D plant with creep of a realistic size (about 4 %): the singularity-free
// inverse is exact on its major loop, as without creep.
TEST(MethodMatrix, IllConditionedSingularityFreeWithRealisticCreep) {
  const Model m = make_model(false, Feature::creep);
  expect_exact(run_cell(m, Method::singularity_free, Motion::periodic, 0, 0), Method::singularity_free,
               label(Method::singularity_free, Feature::creep, Motion::periodic, false));
}

// The Section III-D plant with creep of a realistic size (1 % per decade per threshold,
// 4 % in all): the preview is exact, as without creep, every sample but one per
// reversal. The reversal is placed for the creep output at the extremum, forecast over
// the overshoot (math.md §8.4), not for the creep output of the reversal sample.
// The bottom is 2 um, not the 1.5 um of the cells without creep: with creep the top
// input is lower (H gives 30 - K = 29.4 um there), which leaves the lowest output after
// it at 1.74 um, above 1.5 (the test below: those samples are out of reach of any input
// and are counted).
TEST(MethodMatrix, IllConditionedPreviewWithRealisticCreep) {
  const Model m = make_model(false, Feature::creep);
  for (Motion motion : kMotions) {
    const Cell c = run_cell(m, Method::preview, motion, 2.0, 30.0);
    expect_exact(c, Method::preview, label(Method::preview, Feature::creep, motion, false));
    EXPECT_EQ(c.status.unreachable_samples, 0u);
    EXPECT_LE(c.status.unfollowed_overshoots, 1u);  // the virgin start only: each overshoot ends on E - K_E
  }
}

// Set-points below what the model reaches after the trajectory's top (the 1.5 um bottom
// of the cells without creep, with the creep above): every inexact sample other than
// the reversals' is out of reach of any input in [0, 10] V from the forward model's
// state (checked on that model by reach_bound, not by the compensator), and the preview
// counts them (unreachable_samples); none is counted that an input could reach.
TEST(MethodMatrix, IllConditionedPreviewWithCreepCountsSamplesOutOfReach) {
  const Model m = make_model(false, Feature::creep);
  for (Motion motion : kMotions) {
    const Cell c = run_cell(m, Method::preview, motion, 1.5, 30.0, true);
    const std::string what = label(Method::preview, Feature::creep, motion, false) + " to 1.5 um";
    EXPECT_GT(c.status.unreachable_samples, 0u) << what;
    EXPECT_LE(c.status.unreachable_samples, c.out_of_reach) << what;
    EXPECT_LE(c.excused + c.over_step, c.status.reversals + c.status.unreachable_samples) << what;
    EXPECT_LE(c.over_step, c.out_of_reach) << what;
    EXPECT_LE(c.max_error_exact, 1e-9 * c.span) << what;
    EXPECT_EQ(c.status.infeasible_segments, 0u) << what;
    EXPECT_EQ(c.status.late_reversals, 0u) << what;
    std::printf("%-60s max |e| %.3g, inexact %zu, out of reach %zu (counted %llu), reversals %llu\n", what.c_str(),
                c.max_error, c.excused + c.over_step, c.out_of_reach,
                static_cast<unsigned long long>(c.status.unreachable_samples),
                static_cast<unsigned long long>(c.status.reversals));
  }
}

// More of the class: creep that moves against the hysteresis (on threshold 0 only, with
// a negative weight, -1 % and -2 % of the final slope S_n per decade: before the
// forecast the extremum sample missed by the creep's drift over the overshoot), creep
// with the Section III-D dead zones (3 % per decade), and strong creep (5 % per decade,
// 20 % in all, its bottom at 3.5 um for the same reason as above).
TEST(MethodMatrix, IllConditionedPreviewWithOtherCreep) {
  const double s_n = [] {
    double s = 0;
    for (double w : pihyst::paper::sec3d_weights) s += w;
    return s;
  }();
  for (double share : {0.01, 0.02}) {
    Model m = make_model(false, Feature::creep);
    m.cr = {0.0};
    m.cu.assign(m.ctau.size(), -share * s_n);
    for (Motion motion : kMotions)
      expect_exact(run_cell(m, Method::preview, motion, 2.0, 30.0), Method::preview,
                   "preview x creep against H " + std::to_string(share) + (motion == Motion::periodic ? " periodic" : " non-periodic"));
  }
  {
    Model m = make_model(false, Feature::dead_zones);
    const Model c = make_model(false, Feature::creep);
    m.cr = c.cr;
    m.ctau = c.ctau;
    for (double wj : m.w)
      for (std::size_t i = 0; i < m.ctau.size(); ++i) m.cu.push_back(0.03 * wj);
    for (Motion motion : kMotions)
      expect_exact(run_cell(m, Method::preview, motion, 1.5, 14.0), Method::preview,
                   "preview x creep 3 % x dead zones" + std::string(motion == Motion::periodic ? " periodic" : " non-periodic"));
  }
  {
    Model m = make_model(false, Feature::creep);
    for (double& u : m.cu) u *= 5;
    for (Motion motion : kMotions) {
      const Cell c = run_cell(m, Method::preview, motion, 3.5, 30.0);
      expect_exact(c, Method::preview, "preview x creep 5 %" + std::string(motion == Motion::periodic ? " periodic" : " non-periodic"));
      EXPECT_EQ(c.status.unreachable_samples, 0u);
    }
  }
}

// What cannot work is refused at configuration, naming the method.
TEST(MethodMatrix, ImpossibleCombinationsAreRefusedByName) {
  {
    pihyst::Compensator<double> comp;
    pihyst::CompensatorOptions<double> opt;
    opt.method = Method::classical;
    const pihyst::Error e = comp.configure(make_model(false, Feature::creep).params(), opt);
    ASSERT_TRUE(e);
    EXPECT_NE(pihyst::text::to_string(e).find("play.weights"), std::string::npos) << pihyst::text::to_string(e);
  }
  for (bool wc : {true, false}) {
    Model m = make_model(wc, Feature::rate_law);
    if (!wc) m.beta.assign(m.r.size(), 1e-4), m.rate = true;
    pihyst::RateCompensator<double> comp;
    pihyst::CompensatorOptions<double> opt;
    opt.method = Method::preview;
    const pihyst::Error e = comp.configure(m.params(), opt);
    ASSERT_TRUE(e);
    const std::string msg = pihyst::text::to_string(e);
    EXPECT_NE(msg.find("preview"), std::string::npos) << msg;
    EXPECT_EQ(msg.find("= 2"), std::string::npos) << msg;  // by name, not the enum's number
  }
}
