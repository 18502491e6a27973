#pragma once
// The forward model of a coupled multi-axis stage (math.md §9.1): z = K [Γ_i(x_i)], each
// axis's own hysteresis model Γ_i (PiModel, or RateDependentPiModel with creep) and the
// coupling K (coupling_matrix.hpp). For a simulated stage and for identification; its
// inverse is coupled_compensator.hpp. A is the capacity in axes, or dynamic_size.
#include <cstddef>
#include <vector>

#include "pihyst/coupling_matrix.hpp"
#include "pihyst/error.hpp"
#include "pihyst/span.hpp"
#include "pihyst/storage.hpp"

namespace pihyst {

template <class Model, std::size_t A = dynamic_size>
class CoupledModel {
  using T = typename Model::value_type;

 public:
  using value_type = T;
  using axis_type = Model;
  static constexpr std::size_t axis_capacity = A;

  // axes: one parameter set per axis, of the type Model::configure takes (ModelParams
  // for PiModel, RateModelParams for RateDependentPiModel); coupling: K, a x a
  // row-major, or empty for none. Errors as CoupledCompensator::configure.
  template <class Params>
  [[nodiscard]] Error configure(Span<const Params> axes, Span<const T> coupling = {}) {
    count_ = 0;
    const std::size_t a = axes.size();
    if (Error e = coupling_.configure(coupling, a)) return e;
    if constexpr (A == dynamic_size) axes_.resize(a);
    (void)resize_storage<T, A>(g_, a);
    for (std::size_t i = 0; i < a; ++i)
      if (Error e = axes_[i].configure(axes[i])) {
        e.axis = i;
        return e;
      }
    count_ = a;
    return {};
  }

  void reset() noexcept {
    for (std::size_t i = 0; i < count_; ++i) axes_[i].reset();
  }

  // One sample: every axis advances with its input x[i]; z = K [Γ_i(x_i)]. False, with z
  // untouched, when x or z holds fewer than axes() elements.
  bool step(Span<const T> x, Span<T> z) noexcept {
    if (x.size() < count_ || z.size() < count_) return false;
    for (std::size_t i = 0; i < count_; ++i) g_[i] = axes_[i].step(x[i]);
    coupling_.apply(g_.data(), z.data());
    return true;
  }

  std::size_t axes() const noexcept { return count_; }
  const Model& axis(std::size_t i) const noexcept { return axes_[i]; }
  Model& axis(std::size_t i) noexcept { return axes_[i]; }  // e.g. relax_creep(x)
  const CouplingMatrix<T, A>& coupling() const noexcept { return coupling_; }
  // The axes' own outputs Γ_i(x_i) of the last step (before K).
  Span<const T> axis_outputs() const noexcept { return {g_.data(), count_}; }

 private:
  AxisStorage<Model, A> axes_{};
  CouplingMatrix<T, A> coupling_{};
  Storage<T, A> g_{};
  std::size_t count_ = 0;
};

}  // namespace pihyst
