#pragma once
// Weight laws of the PI model: the play weights as a function of the rate v (math.md §5).
// A law provides configure() (configuration time), size(), and weights(v, w) (noexcept,
// no allocation); `rate_dependent` says at compile time whether weights() depends on v,
// so a compensator on a ConstantLaw skips the per-sample weight derivation entirely.
#include <cmath>
#include <cstddef>
#include <type_traits>

#include "pihyst/error.hpp"
#include "pihyst/span.hpp"

namespace pihyst {

// math.md §5, the affine law of Ang et al. [21]: w_k(v) = alpha_k + beta_k v.
// The one home of this equation: the law below, the identification and the simulated
// plant all evaluate it here.
template <class T>
constexpr T affine_weight(T alpha, T beta, T v) noexcept {
  return alpha + beta * v;
}

// math.md §5.7, the law's range: the rate a law is evaluated at, v within [0, max_rate]
// passed through, beyond max_rate saturated at it (so w_k(v) = w_k(max_rate) there: a
// bounded, continuous law). NaN passes through (the caller rejects it). The one home of
// this equation: the compensator, the rate-dependent model and the simulated plant call it.
template <class T>
constexpr T rate_in_law_range(T v, T max_rate) noexcept {
  return v > max_rate ? max_rate : v;
}

// Rate-independent weights (the paper's model): w_k = alpha_k. Refuses non-zero slopes.
template <class T, std::size_t N = dynamic_size>
class ConstantLaw {
 public:
  static constexpr bool rate_dependent = false;
  [[nodiscard]] Error configure(Span<const T> base, Span<const T> slopes) {
    if (!slopes.empty() && slopes.size() != base.size())
      return make_error(Errc::size_mismatch, "play.rate_slopes", base.size(), static_cast<double>(slopes.size()));
    for (std::size_t k = 0; k < slopes.size(); ++k)
      if (slopes[k] != T(0)) return make_error(Errc::needs_rate_law, "play.rate_slopes", k, static_cast<double>(slopes[k]));
    if (!resize_storage<T, N>(alpha_, base.size()))
      return make_error(Errc::over_capacity, "play.weights", N, static_cast<double>(base.size()));
    for (std::size_t k = 0; k < base.size(); ++k) {
      if (!std::isfinite(base[k])) return make_error(Errc::not_finite, "play.weights", k, static_cast<double>(base[k]));
      alpha_[k] = base[k];
    }
    return {};
  }
  std::size_t size() const noexcept { return alpha_.size(); }
  void weights(T /*v*/, Span<T> w) const noexcept {
    for (std::size_t k = 0; k < alpha_.size(); ++k) w[k] = alpha_[k];
  }
  Span<const T> base() const noexcept { return {alpha_.data(), alpha_.size()}; }
  Span<const T> slopes() const noexcept { return {}; }

 private:
  Storage<T, N> alpha_{};
};

// The affine law (math.md §5), w_k(v) = alpha_k + beta_k v. A custom law provides the same
// three members (configure at configuration time; size; weights noexcept, no allocation).
// `affine` says weights() is exactly affine_weight(base()[k], slopes()[k], v), so every S_k
// is affine in v too and a compensator derives its coefficients per sign-pattern interval
// (rate_intervals.hpp); a law that derives from this one and changes weights() must say
// `static constexpr bool affine = false`.
template <class T, std::size_t N = dynamic_size>
class AffineLaw {
 public:
  static constexpr bool rate_dependent = true;
  static constexpr bool affine = true;
  [[nodiscard]] Error configure(Span<const T> base, Span<const T> slopes) {
    if (!slopes.empty() && slopes.size() != base.size())
      return make_error(Errc::size_mismatch, "play.rate_slopes", base.size(), static_cast<double>(slopes.size()));
    if (!resize_storage<T, N>(alpha_, base.size()))
      return make_error(Errc::over_capacity, "play.weights", N, static_cast<double>(base.size()));
    (void)resize_storage<T, N>(beta_, base.size());
    for (std::size_t k = 0; k < base.size(); ++k) {
      const T b = slopes.empty() ? T(0) : slopes[k];
      if (!std::isfinite(base[k])) return make_error(Errc::not_finite, "play.weights", k, static_cast<double>(base[k]));
      if (!std::isfinite(b)) return make_error(Errc::not_finite, "play.rate_slopes", k, static_cast<double>(b));
      alpha_[k] = base[k];
      beta_[k] = b;
    }
    return {};
  }
  std::size_t size() const noexcept { return alpha_.size(); }
  void weights(T v, Span<T> w) const noexcept {
    for (std::size_t k = 0; k < alpha_.size(); ++k) w[k] = affine_weight(alpha_[k], beta_[k], v);
  }
  Span<const T> base() const noexcept { return {alpha_.data(), alpha_.size()}; }
  Span<const T> slopes() const noexcept { return {beta_.data(), beta_.size()}; }

 private:
  Storage<T, N> alpha_{};
  Storage<T, N> beta_{};
};

// Whether a law declares `static constexpr bool affine = true` (AffineLaw): a custom law
// without it is derived from its weights every sample.
template <class Law, class = void>
struct is_affine_law : std::false_type {};
template <class Law>
struct is_affine_law<Law, std::enable_if_t<Law::affine>> : std::true_type {};

}  // namespace pihyst
