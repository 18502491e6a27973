// Many axes with a static coupling (math.md §9): the coupling matrix (inverse, condition
// number, refusals), the decoupling compensator x = Γ⁻¹(K⁻¹ z) and the forward model
// z = K Γ(x). Every reference number is computed here: K⁻¹ by Cramer's rule, singular
// values from matrices built with known ones, z = K Γ(x) with the core's per-axis forward
// models and a product written in the test.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include <pihyst/compensator.hpp>
#include <pihyst/coupled_compensator.hpp>
#include <pihyst/coupled_model.hpp>
#include <pihyst/coupling_matrix.hpp>
#include <pihyst/offline/trajectory_tools.hpp>
#include <pihyst/paper.hpp>
#include <pihyst/rate_model.hpp>
#include <pihyst/text/error_text.hpp>

#include "allocation_counter.hpp"
#include "test_support.hpp"

using pihyst::test::g_allocations;

namespace {

using Mat = std::vector<double>;  // a x a, row-major
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// K with diagonal in [0.9, 1.1] and off-diagonals of 1-5 % of it, random signs.
Mat random_coupling(std::mt19937& rng, std::size_t a) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Mat k(a * a);
  for (std::size_t i = 0; i < a; ++i)
    for (std::size_t j = 0; j < a; ++j)
      k[i * a + j] = i == j ? 0.9 + 0.2 * u(rng) : (u(rng) < 0.5 ? -1.0 : 1.0) * (0.01 + 0.04 * u(rng));
  return k;
}

std::vector<double> mat_vec(const Mat& k, std::size_t a, const std::vector<double>& x) {
  std::vector<double> y(a, 0.0);
  for (std::size_t i = 0; i < a; ++i)
    for (std::size_t j = 0; j < a; ++j) y[i] += k[i * a + j] * x[j];
  return y;
}

Mat mat_mul(const Mat& p, const Mat& q, std::size_t a) {
  Mat r(a * a, 0.0);
  for (std::size_t i = 0; i < a; ++i)
    for (std::size_t j = 0; j < a; ++j)
      for (std::size_t l = 0; l < a; ++l) r[i * a + j] += p[i * a + l] * q[l * a + j];
  return r;
}

// K⁻¹ by Cramer's rule (adjugate over determinant), a = 2 or 3.
Mat cramer_inverse(const Mat& k, std::size_t a) {
  if (a == 2) {
    const double det = k[0] * k[3] - k[1] * k[2];
    return {k[3] / det, -k[1] / det, -k[2] / det, k[0] / det};
  }
  auto m = [&](std::size_t i, std::size_t j) { return k[i * 3 + j]; };
  const double det = m(0, 0) * (m(1, 1) * m(2, 2) - m(1, 2) * m(2, 1)) - m(0, 1) * (m(1, 0) * m(2, 2) - m(1, 2) * m(2, 0)) +
                     m(0, 2) * (m(1, 0) * m(2, 1) - m(1, 1) * m(2, 0));
  Mat inv(9);
  for (std::size_t i = 0; i < 3; ++i)
    for (std::size_t j = 0; j < 3; ++j) {
      // cofactor C_ji (transposed): the minor without row j and column i
      const std::size_t r0 = j == 0 ? 1 : 0, r1 = j == 2 ? 1 : 2, c0 = i == 0 ? 1 : 0, c1 = i == 2 ? 1 : 2;
      const double minor = m(r0, c0) * m(r1, c1) - m(r0, c1) * m(r1, c0);
      inv[i * 3 + j] = ((i + j) % 2 ? -minor : minor) / det;
    }
  return inv;
}

// A 2-D rotation by angle t in the plane (p, q) of an a x a identity.
Mat rotation(std::size_t a, std::size_t p, std::size_t q, double t) {
  Mat r(a * a, 0.0);
  for (std::size_t i = 0; i < a; ++i) r[i * a + i] = 1.0;
  r[p * a + p] = r[q * a + q] = std::cos(t);
  r[p * a + q] = -std::sin(t);
  r[q * a + p] = std::sin(t);
  return r;
}

// Q1 diag(d) Q2 with Q1, Q2 products of rotations: its singular values are |d|.
Mat with_singular_values(std::mt19937& rng, const std::vector<double>& d) {
  const std::size_t a = d.size();
  std::uniform_real_distribution<double> ang(-3.0, 3.0);
  Mat q1(a * a, 0.0), q2(a * a, 0.0), dm(a * a, 0.0);
  for (std::size_t i = 0; i < a; ++i) q1[i * a + i] = q2[i * a + i] = 1.0, dm[i * a + i] = d[i];
  for (std::size_t p = 0; p + 1 < a; ++p)
    for (std::size_t q = p + 1; q < a; ++q) {
      q1 = mat_mul(q1, rotation(a, p, q, ang(rng)), a);
      q2 = mat_mul(q2, rotation(a, p, q, ang(rng)), a);
    }
  return mat_mul(mat_mul(q1, dm, a), q2, a);
}

TEST(CouplingMatrix, InverseMatchesCramer) {
  std::mt19937 rng(23);
  std::uniform_real_distribution<double> uz(-20.0, 20.0);
  for (std::size_t a : {2u, 3u})
    for (int trial = 0; trial < 50; ++trial) {
      const Mat k = random_coupling(rng, a);
      pihyst::CouplingMatrix<double, 3> c;
      ASSERT_FALSE(c.configure(k, a));
      EXPECT_FALSE(c.identity());
      const Mat inv = cramer_inverse(k, a);
      std::vector<double> z(a), w(a), back(a);
      for (double& v : z) v = uz(rng);
      c.solve(z.data(), w.data());
      const std::vector<double> ref = mat_vec(inv, a, z);
      for (std::size_t i = 0; i < a; ++i) {
        EXPECT_NEAR(w[i], ref[i], 1e-13 * 20) << "a " << a << " trial " << trial;
        for (std::size_t j = 0; j < a; ++j) EXPECT_NEAR(c.inverse_at(i, j), inv[i * a + j], 1e-14);
      }
      // apply() is the product: K (K⁻¹ z) = z
      c.apply(w.data(), back.data());
      const std::vector<double> ref_back = mat_vec(k, a, w);
      for (std::size_t i = 0; i < a; ++i) {
        EXPECT_NEAR(back[i], ref_back[i], 1e-14 * 20);
        EXPECT_NEAR(back[i], z[i], 1e-13 * 20);
      }
    }
}

// Condition numbers, 2-norm: closed form for 2 x 2 (sigma² are the eigenvalues of KᵀK,
// (s ± sqrt(s² - 4 det²)) / 2 with s the squared Frobenius norm); matrices built with known
// singular values for 3 x 3 and 5 x 5. Bound: 1e-9 relative.
TEST(CouplingMatrix, ConditionNumberIsTheSingularValueRatio) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 200; ++trial) {
    const Mat k{u(rng), u(rng), u(rng), u(rng)};
    const double s = k[0] * k[0] + k[1] * k[1] + k[2] * k[2] + k[3] * k[3], det = k[0] * k[3] - k[1] * k[2];
    const double root = std::sqrt(s * s - 4 * det * det);
    const double cond = std::sqrt((s + root) / (s - root));
    pihyst::CouplingMatrix<double> c;
    if (cond > 1e5) continue;  // the closed form itself loses digits there
    ASSERT_FALSE(c.configure(k, 2)) << trial;
    EXPECT_NEAR(c.condition_number() / cond, 1.0, 1e-9) << trial;
  }
  const std::vector<std::vector<double>> cases{{1.0, 1e-3, 30.0}, {2.0, 1.0, 0.5, 1e-2, 1e-4}, {1.0, 1.0, 1.0}, {-3.0, 2.0, 1e-5}};
  const std::vector<double> expected{3e4, 2e4, 1.0, 3e5};
  for (std::size_t n = 0; n < cases.size(); ++n) {
    const Mat k = with_singular_values(rng, cases[n]);
    pihyst::CouplingMatrix<double, 5> c;
    ASSERT_FALSE(c.configure(k, cases[n].size())) << n;
    EXPECT_NEAR(c.condition_number() / expected[n], 1.0, 1e-9) << n;
  }
}

// The bad-input rows of the library: each refusal's whole text.
TEST(CouplingMatrix, RefusesBadMatrices) {
  auto refuse = [](const Mat& k, std::size_t a) {
    pihyst::CouplingMatrix<double, 3> c;
    const pihyst::Error e = c.configure(k, a);
    EXPECT_TRUE(e);
    EXPECT_EQ(c.axes(), 0u);
    return pihyst::text::to_string(e);
  };
  EXPECT_EQ(refuse({1, 0.02, 0.03}, 2), "coupling.matrix has 3 elements, expected 4: has the wrong number of elements");
  EXPECT_EQ(refuse(Mat(9, 0.0), 2), "coupling.matrix has 9 elements, expected 4: has the wrong number of elements");
  EXPECT_EQ(refuse({1, 0.02, kNaN, 1}, 2), "coupling.matrix[2] = nan: must be a finite number");
  EXPECT_EQ(refuse({1, std::numeric_limits<double>::infinity(), 0, 1}, 2), "coupling.matrix[1] = inf: must be a finite number");
  const std::string singular = "the coupling matrix is singular (condition number, 2-norm, at least 1/(64 eps) of the number type)";
  EXPECT_EQ(refuse(Mat(4, 0.0), 2), "coupling.matrix = inf: " + singular + ": the axes cannot be decoupled (math.md §9.3)");
  EXPECT_NE(refuse({1, 2, 2, 4}, 2).find(singular), std::string::npos);
  EXPECT_NE(refuse({1, 0, 0, 0, 1, 0, 1, 1, 0}, 3).find(singular), std::string::npos);
  // condition number 2e6, above the bound 1e6: the message names both
  EXPECT_EQ(refuse({2, 0, 0, 1e-6}, 2),
            "coupling.matrix = 2000000: the coupling matrix's condition number (2-norm, sigma_max/sigma_min) is above "
            "the bound 1e6: decoupling would amplify set-point noise and round-off by as much (math.md §9.3)");
  EXPECT_EQ(pihyst::max_coupling_condition, 1e6);
  EXPECT_EQ(refuse({}, 4), "axes has 4 elements, more than the capacity 3 this type was compiled for");
  EXPECT_EQ(refuse({}, 0), "axes: must not be empty");
  // 5e5 is within the bound
  pihyst::CouplingMatrix<double, 3> ok;
  const Mat within{1, 0, 0, 2e-6};
  ASSERT_FALSE(ok.configure(within, 2));
  EXPECT_NEAR(ok.condition_number(), 5e5, 5e5 * 1e-12);
}

// One axis's configuration: its model (with creep when asked) and options.
struct AxisCase {
  pihyst::OwnedModel<double> om;
  std::vector<double> creep_r{0.0, 1.0, 2.5}, creep_tau{1e-3, 1e-2, 0.1}, creep_u{0.05, 0.02, 0.01};
  std::vector<double> slopes;
  bool creep = false;
  pihyst::CompensatorOptions<double> opt{};
  pihyst::RateModelParams<double> params() const {
    pihyst::RateModelParams<double> p;
    p.model = om.params();
    p.rate_slopes = slopes;
    if (creep) p.creep = {creep_r, creep_tau, creep_u, 1e-4};
    return p;
  }
  pihyst::AxisConfig<double> config() const { return {params(), opt}; }
};

AxisCase sec3d_axis(pihyst::Method method) {
  AxisCase c;
  const auto p = pihyst::paper::sec3d_model();
  c.om.play_thresholds.assign(p.play_thresholds.begin(), p.play_thresholds.end());
  c.om.play_weights.assign(p.play_weights.begin(), p.play_weights.end());
  c.om.dz_thresholds.assign(p.dz_thresholds.begin(), p.dz_thresholds.end());
  c.om.dz_weights.assign(p.dz_weights.begin(), p.dz_weights.end());
  c.opt.method = method;
  return c;
}

AxisCase random_axis(std::mt19937& rng, std::size_t n, std::size_t m, bool creep) {
  AxisCase c;
  c.om = pihyst::test::random_well_conditioned(rng, n, m, false);
  c.creep = creep;
  c.opt.method = pihyst::Method::classical;
  return c;
}

void expect_same(const pihyst::StepResult<double>& a, const pihyst::StepResult<double>& b, std::size_t i) {
  // bit for bit (NaN never occurs: a rejected sample holds the previous input)
  EXPECT_EQ(std::memcmp(&a.x, &b.x, sizeof a.x), 0) << "sample " << i;
  EXPECT_EQ(std::memcmp(&a.x_request, &b.x_request, sizeof a.x), 0) << "sample " << i;
  EXPECT_EQ(std::memcmp(&a.z_model, &b.z_model, sizeof a.x), 0) << "sample " << i;
  EXPECT_EQ(std::memcmp(&a.rate, &b.rate, sizeof a.x), 0) << "sample " << i;
  EXPECT_EQ(a.flags, b.flags) << "sample " << i;
}

// One axis without K (and with K = [1]) computes exactly what the plain compensator does:
// every method, creep, a rate law, over a random trajectory with unreachable set-points,
// a NaN and input windows, in capacities 1, 3 and dynamic.
template <class Axis, class Coupled>
void one_axis_bit_identical(const AxisCase& c, const Mat& k) {
  Axis plain;
  Coupled coupled;
  ASSERT_FALSE(plain.configure(c.params(), c.opt));
  const pihyst::AxisConfig<double> cfg[] = {c.config()};
  ASSERT_FALSE(coupled.configure(cfg, k));
  ASSERT_EQ(coupled.axes(), 1u);
  std::mt19937 rng(11);
  const auto& range = plain.reachable_z();
  std::vector<double> z = pihyst::test::random_path(rng, 6000, range.lo - 0.05 * range.span(), range.hi + 0.05 * range.span(),
                                                    range.lo);
  z[3000] = kNaN;
  const auto targets = pihyst::offline::next_extremum_targets(z);
  std::vector<pihyst::StepInput<double>> in(z.size());
  for (std::size_t i = 0; i < z.size(); ++i) {
    in[i].z = z[i];
    in[i].target = targets.value[i];
    in[i].target_known = targets.known[i] != 0;
    if (i % 700 < 20) in[i].hi = 4.0;  // a window now and then
  }
  for (std::size_t i = 0; i < z.size(); ++i) {
    pihyst::StepResult<double> out[1];
    const std::uint32_t flags = coupled.step(pihyst::Span<const pihyst::StepInput<double>>(&in[i], 1), out);
    const pihyst::StepResult<double> ref = plain.step(in[i]);
    expect_same(out[0], ref, i);
    EXPECT_EQ(flags, ref.flags);
  }
  // the shorthand too
  plain.reset();
  coupled.reset();
  for (std::size_t i = 0; i < z.size(); ++i) {
    pihyst::StepResult<double> out[1];
    (void)coupled.step(pihyst::Span<const double>(&z[i], 1), out);
    expect_same(out[0], plain.step(z[i]), i);
  }
}

TEST(CoupledCompensator, OneAxisWithoutCouplingIsBitIdentical) {
  using C = pihyst::Compensator<double, 16, 4>;
  using R = pihyst::RateCompensator<double, 16, 4>;
  std::mt19937 rng(5);
  std::vector<AxisCase> cases{sec3d_axis(pihyst::Method::singularity_free), sec3d_axis(pihyst::Method::preview),
                              random_axis(rng, 10, 3, true)};
  AxisCase sf_creep = sec3d_axis(pihyst::Method::singularity_free);
  sf_creep.creep = true;
  cases.push_back(sf_creep);
  for (std::size_t n = 0; n < cases.size(); ++n) {
    SCOPED_TRACE("case " + std::to_string(n));
    one_axis_bit_identical<C, pihyst::CoupledCompensator<C, 1>>(cases[n], {});
    one_axis_bit_identical<C, pihyst::CoupledCompensator<C, 3>>(cases[n], {});
    one_axis_bit_identical<C, pihyst::CoupledCompensator<C>>(cases[n], {});
    one_axis_bit_identical<C, pihyst::CoupledCompensator<C, 1>>(cases[n], {1.0});  // K = I given
  }
  AxisCase rate = sec3d_axis(pihyst::Method::singularity_free);
  rate.slopes.assign(12, 0.0);
  rate.slopes[0] = -2e-3;
  SCOPED_TRACE("rate law");
  one_axis_bit_identical<R, pihyst::CoupledCompensator<R, 1>>(rate, {});
}

// z = K Γ(x) with the core's per-axis forward models (creep at rest at 0, as the
// compensator's) and the test's product.
struct Reference {
  std::vector<pihyst::RateDependentPiModel<double>> axes;
  Mat k;
  explicit Reference(const std::vector<AxisCase>& cases, Mat kk) : axes(cases.size()), k(std::move(kk)) {
    for (std::size_t i = 0; i < cases.size(); ++i) {
      EXPECT_FALSE(axes[i].configure(cases[i].params()));
      axes[i].relax_creep(0.0);
    }
  }
  std::vector<double> g;  // the axes' own outputs of the last step
  std::vector<double> step(const std::vector<double>& x) {
    g.assign(x.size(), 0.0);
    for (std::size_t i = 0; i < x.size(); ++i) g[i] = axes[i].step(x[i]);
    return mat_vec(k, x.size(), g);
  }
};

// The decoupling's exactness: set-points z = K Γ(x) of random inputs x (reachable by
// construction) -> x' = decouple(z) -> K Γ(x') reproduces z within 1e-9 of the largest |z|.
// Random K (1-5 % off-diagonals), random per-axis models (4-12 plays, 1-3 dead zones,
// creep on every other axis), classical inverse (exact everywhere on these models). Each
// axis flags step_unreachable exactly where its own compensator, given w_i = Γ_i(x_i)
// directly, does (reachable_z() is the major loop's envelope, which interior states of
// these models with negative weights can leave).
TEST(CoupledCompensator, DecouplingReproducesSetPoints) {
  using Axis = pihyst::Compensator<double, 16, 4>;
  std::mt19937 rng(2323);
  std::uniform_int_distribution<std::size_t> un(4, 12), um(1, 3);
  double worst = 0, worst_prediction = 0, worst_forward = 0;
  for (std::size_t a : {2u, 3u})
    for (int trial = 0; trial < 5; ++trial) {
      std::vector<AxisCase> cases;
      for (std::size_t i = 0; i < a; ++i) cases.push_back(random_axis(rng, un(rng), um(rng), i % 2 == 1));
      const Mat k = random_coupling(rng, a);
      std::vector<pihyst::AxisConfig<double>> cfg;
      std::vector<pihyst::RateModelParams<double>> params;
      for (const auto& c : cases) cfg.push_back(c.config()), params.push_back(c.params());
      pihyst::CoupledCompensator<Axis, 3> comp;
      ASSERT_FALSE(comp.configure(cfg, k));
      pihyst::CoupledModel<pihyst::RateDependentPiModel<double, 16, 4>, 3> forward;
      ASSERT_FALSE(forward.configure(pihyst::Span<const pihyst::RateModelParams<double>>(params), k));
      for (std::size_t i = 0; i < a; ++i) forward.axis(i).relax_creep(0.0);
      Reference truth(cases, k), check(cases, k);
      std::vector<Axis> alone(a);
      for (std::size_t i = 0; i < a; ++i) ASSERT_FALSE(alone[i].configure(cfg[i].model, cfg[i].options));
      std::vector<std::vector<double>> x;
      for (std::size_t i = 0; i < a; ++i) x.push_back(pihyst::test::random_path(rng, 5000, 0.0, 10.0, 0.0));
      double scale = 0;
      std::size_t flag_mismatches = 0;
      for (std::size_t s = 0; s < 5000; ++s) {
        std::vector<double> xs(a), zf(a);
        for (std::size_t i = 0; i < a; ++i) xs[i] = x[i][s];
        const std::vector<double> z = truth.step(xs);
        pihyst::StepResult<double> out[3];
        (void)comp.step(z, out);
        for (std::size_t i = 0; i < a; ++i)
          flag_mismatches += (out[i].flags & pihyst::step_unreachable) != (alone[i].step(truth.g[i]).flags & pihyst::step_unreachable);
        std::vector<double> xd(a);
        for (std::size_t i = 0; i < a; ++i) xd[i] = out[i].x;
        const std::vector<double> zr = check.step(xd);
        ASSERT_TRUE(forward.step(xs, zf));
        std::vector<double> zp(a);
        comp.predict(pihyst::Span<const pihyst::StepResult<double>>(out, a), zp);
        for (std::size_t i = 0; i < a; ++i) {
          scale = std::fmax(scale, std::fabs(z[i]));
          worst = std::fmax(worst, std::fabs(zr[i] - z[i]));
          worst_prediction = std::fmax(worst_prediction, std::fabs(zp[i] - z[i]));
          // each axis in its own frame: w_i = Γ_i(x_i), the model's output of the input applied
          worst_prediction = std::fmax(worst_prediction, std::fabs(comp.decoupled()[i] - truth.g[i]));
          worst_prediction = std::fmax(worst_prediction, std::fabs(out[i].z_model - truth.g[i]));
          worst_forward = std::fmax(worst_forward, std::fabs(zf[i] - z[i]));
        }
      }
      EXPECT_EQ(flag_mismatches, 0u) << "a " << a << " trial " << trial;
      EXPECT_LE(worst, 1e-9 * scale) << "a " << a << " trial " << trial;
      EXPECT_LE(worst_prediction, 1e-9 * scale);  // predict(): K Γ(x) of the inputs applied
      EXPECT_LE(worst_forward, 1e-12 * scale);    // CoupledModel: the same sums as the reference
    }
  std::printf("decoupling: worst |K Γ(x') - z| %.3g um, prediction %.3g, forward %.3g\n", worst, worst_prediction,
              worst_forward);
}

// Each axis its own size, dead zones, method and creep within one type's capacity
// (16 plays, 4 dead zones): the Section III-D plant singularity-free on its major loop
// (where Table I is exact), a 6-play classical model with creep, a 16-play model with 4
// dead zones; a 17-play model is refused naming its axis.
TEST(CoupledCompensator, PerAxisSizesAndMethodsWithinCapacity) {
  using Axis = pihyst::Compensator<double, 16, 4>;
  std::mt19937 rng(99);
  std::vector<AxisCase> cases{sec3d_axis(pihyst::Method::singularity_free), random_axis(rng, 6, 1, true),
                              random_axis(rng, 16, 4, false)};
  const Mat k = random_coupling(rng, 3);
  std::vector<pihyst::AxisConfig<double>> cfg;
  for (const auto& c : cases) cfg.push_back(c.config());
  pihyst::CoupledCompensator<Axis, 3> comp;
  ASSERT_FALSE(comp.configure(cfg, k));
  ASSERT_EQ(comp.axes(), 3u);
  EXPECT_EQ(comp.axis(0).plays(), 12u);
  EXPECT_EQ(comp.axis(0).dead_zones(), 3u);
  EXPECT_EQ(comp.axis(0).method(), pihyst::Method::singularity_free);
  EXPECT_EQ(comp.axis(1).plays(), 6u);
  EXPECT_EQ(comp.axis(1).dead_zones(), 1u);
  EXPECT_EQ(comp.axis(1).creep().size(), 9u);
  EXPECT_EQ(comp.axis(1).method(), pihyst::Method::classical);
  EXPECT_EQ(comp.axis(2).plays(), 16u);
  EXPECT_EQ(comp.axis(2).dead_zones(), 4u);
  EXPECT_TRUE(comp.axis(2).creep().empty());

  Reference truth(cases, k), check(cases, k);
  const pihyst::paper::TrianglePath tri{10.0, 2e-3, 4};
  const auto x1 = pihyst::test::random_path(rng, tri.size(), 0.0, 10.0, 0.0);
  const auto x2 = pihyst::test::random_path(rng, tri.size(), 0.0, 10.0, 0.0);
  double worst = 0, scale = 0;
  for (std::size_t s = 0; s < tri.size(); ++s) {
    const std::vector<double> z = truth.step({tri[s], x1[s], x2[s]});
    pihyst::StepResult<double> out[3];
    (void)comp.step(z, out);
    const std::vector<double> zr = check.step({out[0].x, out[1].x, out[2].x});
    for (std::size_t i = 0; i < 3; ++i) {
      worst = std::fmax(worst, std::fabs(zr[i] - z[i]));
      scale = std::fmax(scale, std::fabs(z[i]));
    }
  }
  EXPECT_LE(worst, 1e-9 * scale);
  std::printf("three axes (12/3 singularity-free, 6/1 classical + creep, 16/4 classical): worst %.3g um of %.3g\n", worst,
              scale);

  std::vector<AxisCase> too_big = cases;
  too_big[1] = random_axis(rng, 17, 1, false);
  std::vector<pihyst::AxisConfig<double>> cfg2;
  for (const auto& c : too_big) cfg2.push_back(c.config());
  const pihyst::Error e = comp.configure(cfg2, k);
  EXPECT_EQ(pihyst::text::to_string(e), "axis[1].play.weights has 17 elements, more than the capacity 16 this type was compiled for");
  EXPECT_EQ(comp.axes(), 0u);
  pihyst::StepResult<double> out[3];
  const std::vector<double> z3{1, 2, 3};
  EXPECT_EQ(comp.step(z3, out), 0u);  // nothing configured: nothing runs
}

// Refusals of the multi-axis types: more axes than the capacity, an axis's bad model (its
// index named), K's errors (as CouplingMatrix's) -- and nothing runs after any of them.
TEST(CoupledCompensator, RefusesBadConfigurations) {
  using Axis = pihyst::Compensator<double, 12, 3>;
  std::vector<AxisCase> cases{sec3d_axis(pihyst::Method::singularity_free), sec3d_axis(pihyst::Method::classical),
                              sec3d_axis(pihyst::Method::singularity_free)};
  cases[1].opt.allow_ill_conditioned = true;
  std::vector<pihyst::AxisConfig<double>> cfg;
  for (const auto& c : cases) cfg.push_back(c.config());
  auto refuse = [](auto& comp, pihyst::Span<const pihyst::AxisConfig<double>> axes, const Mat& k) {
    const pihyst::Error e = comp.configure(axes, k);
    EXPECT_TRUE(e);
    EXPECT_EQ(comp.axes(), 0u);
    return pihyst::text::to_string(e);
  };
  pihyst::CoupledCompensator<Axis, 2> two;
  EXPECT_EQ(refuse(two, cfg, {}), "axes has 3 elements, more than the capacity 2 this type was compiled for");
  EXPECT_EQ(refuse(two, {}, {}), "axes: must not be empty");
  const pihyst::Span<const pihyst::AxisConfig<double>> first_two(cfg.data(), 2);
  EXPECT_EQ(refuse(two, first_two, {1, 0.02, 0.01}), "coupling.matrix has 3 elements, expected 4: has the wrong number of elements");
  EXPECT_EQ(refuse(two, first_two, {1, 0.02, 0.01, kNaN}), "coupling.matrix[3] = nan: must be a finite number");
  EXPECT_NE(refuse(two, first_two, {1, 1, 1, 1}).find("is singular"), std::string::npos);
  EXPECT_NE(refuse(two, first_two, {1, 0, 0, 1e-7}).find("= 10000000: the coupling matrix's condition number (2-norm, "
                                                         "sigma_max/sigma_min) is above the bound 1e6"),
            std::string::npos);
  AxisCase bad = cases[1];
  bad.om.play_weights[2] = kNaN;
  const pihyst::AxisConfig<double> with_bad[] = {cases[0].config(), bad.config()};
  EXPECT_EQ(refuse(two, with_bad, {}), "axis[1].play.weights[2] = nan: must be a finite number");
  AxisCase ill = cases[1];
  ill.opt.allow_ill_conditioned = false;  // classical on the ill-conditioned plant
  const pihyst::AxisConfig<double> with_ill[] = {ill.config(), cases[0].config()};
  EXPECT_EQ(refuse(two, with_ill, {}).rfind("axis[0].play.weights (S_k)[0] = -1.603: ", 0), 0u);
  // the dynamic capacity takes any number of axes; the forward model refuses alike
  pihyst::CoupledCompensator<Axis> any;
  std::mt19937 rng(1);
  const Mat k3 = random_coupling(rng, 3);
  EXPECT_FALSE(any.configure(cfg, k3));
  EXPECT_EQ(any.axes(), 3u);
  pihyst::CoupledModel<pihyst::PiModel<double, 12, 3>, 2> fwd;
  const pihyst::ModelParams<double> models[] = {pihyst::paper::sec3d_model(), bad.om.params()};
  EXPECT_EQ(pihyst::text::to_string(fwd.configure(pihyst::Span<const pihyst::ModelParams<double>>(models), {})),
            "axis[1].play.weights[2] = nan: must be a finite number");
  EXPECT_EQ(fwd.axes(), 0u);
}

// A non-finite set-point on one axis rejects the sample on every axis: each holds its
// input, and the next sample continues as if the rejected one had not come.
TEST(CoupledCompensator, NonFiniteSetPointRejectsEveryAxis) {
  using Axis = pihyst::Compensator<double, 12, 3>;
  const std::vector<AxisCase> cases{sec3d_axis(pihyst::Method::singularity_free), sec3d_axis(pihyst::Method::singularity_free)};
  const pihyst::AxisConfig<double> cfg[] = {cases[0].config(), cases[1].config()};
  const Mat k{1.0, 0.03, -0.02, 0.98};
  pihyst::CoupledCompensator<Axis, 2> comp, twin;
  ASSERT_FALSE(comp.configure(cfg, k));
  ASSERT_FALSE(twin.configure(cfg, k));
  pihyst::StepResult<double> out[2], out_twin[2];
  for (int s = 0; s < 400; ++s) {
    const std::vector<double> z{0.02 * s, 0.015 * s};
    (void)comp.step(z, out);
    (void)twin.step(z, out_twin);
  }
  const double held[] = {out[0].x, out[1].x};
  for (double bad : {kNaN, std::numeric_limits<double>::infinity()}) {
    const std::vector<double> z{3.0, bad};
    const std::uint32_t flags = comp.step(z, out);
    EXPECT_EQ(flags, pihyst::step_rejected);
    for (std::size_t i = 0; i < 2; ++i) {
      EXPECT_EQ(out[i].flags, pihyst::step_rejected);
      EXPECT_EQ(out[i].x, held[i]);
    }
  }
  for (int s = 400; s < 600; ++s) {
    const std::vector<double> z{0.02 * s, 0.015 * s};
    (void)comp.step(z, out);
    (void)twin.step(z, out_twin);
    for (std::size_t i = 0; i < 2; ++i) EXPECT_EQ(out[i].x, out_twin[i].x) << s;
  }
  // spans shorter than the axes: nothing runs
  pihyst::StepResult<double> untouched[2];
  untouched[0].x = 42;
  const std::vector<double> z1{1.0}, z2{1.0, 2.0};
  EXPECT_EQ(comp.step(z1, untouched), pihyst::step_rejected);
  EXPECT_EQ(comp.step(z2, pihyst::Span<pihyst::StepResult<double>>(untouched, 1)), pihyst::step_rejected);
  EXPECT_EQ(untouched[0].x, 42);
}

// The real-time claim: step() of the coupled compensator and of the forward model
// allocate nothing (fixed capacities, three coupled axes, creep, clamped and rejected
// samples included).
TEST(CoupledCompensator, StepAllocatesNothing) {
  using Axis = pihyst::Compensator<double, 16, 4>;
  std::mt19937 rng(3);
  const std::vector<AxisCase> cases{sec3d_axis(pihyst::Method::singularity_free), random_axis(rng, 6, 2, true),
                                    sec3d_axis(pihyst::Method::preview)};
  std::vector<pihyst::AxisConfig<double>> cfg;
  std::vector<pihyst::RateModelParams<double>> params;
  for (const auto& c : cases) cfg.push_back(c.config()), params.push_back(c.params());
  const Mat k = random_coupling(rng, 3);
  pihyst::CoupledCompensator<Axis, 3> comp;
  pihyst::CoupledModel<pihyst::RateDependentPiModel<double, 16, 4>, 3> plant;
  ASSERT_FALSE(comp.configure(cfg, k));
  ASSERT_FALSE(plant.configure(pihyst::Span<const pihyst::RateModelParams<double>>(params), k));
  static_assert(noexcept(comp.step(pihyst::Span<const double>(), pihyst::Span<pihyst::StepResult<double>>())));
  static_assert(noexcept(plant.step(pihyst::Span<const double>(), pihyst::Span<double>())));
  const pihyst::paper::TrianglePath tri{10.0, 1e-3, 4};
  double z[3] = {0, 0, 0}, x[3];
  pihyst::StepInput<double> in[3];
  pihyst::StepResult<double> out[3];
  double sink = 0;
  const long before = g_allocations.load();
  for (std::size_t s = 0; s < tri.size(); ++s) {
    for (std::size_t i = 0; i < 3; ++i) in[i].z = z[i] * 1.001;
    in[2].target = in[2].z;
    sink += static_cast<double>(comp.step(in, out));
    for (std::size_t i = 0; i < 3; ++i) x[i] = out[i].x;
    x[0] = tri[s];
    (void)plant.step(x, z);
  }
  in[1].z = kNaN;
  sink += static_cast<double>(comp.step(in, out));  // rejected
  in[1].z = 1e9;
  sink += static_cast<double>(comp.step(in, out));  // clamped
  EXPECT_EQ(g_allocations.load() - before, 0);
  EXPECT_TRUE(std::isfinite(sink + out[0].x + z[0]));
}

}  // namespace
