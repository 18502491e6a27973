#pragma once
// Many axes with a static coupling (math.md §9): a stage whose sensors see z = K Γ(x),
// Γ_i each axis's own hysteresis model (PI, dead zone, creep, weight law) and K an a x a
// matrix. The compensator decouples, x = Γ⁻¹(K⁻¹ z) (math.md eq 9.2): every sample
// w = K⁻¹ z (K⁻¹ computed at configuration), then axis i's own inverse on w_i.
//
// `Axis` is the per-axis compensator type, e.g. Compensator<double, 16, 4> or
// RateCompensator<double, 16, 4>: each axis has its own model and options within that
// type's capacities (its own n, m, method, creep; a rate law on a rate-law type). A is
// the capacity in axes (a <= A at run time; A = 1 is the single-axis case), or
// dynamic_size for tools. One axis without K computes exactly what Axis computes, bit for
// bit (tests/core/test_coupled_compensator.cpp), at the same speed (bench_core's
// BM_CoupledCompensator_Step<1> beside BM_Compensator_Step).
//
// Configuration validates every axis and K and may allocate (dynamic sizes only); step()
// is noexcept, allocation-free and loops over the axes and K's a² entries.
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <type_traits>
#include <vector>

#include "pihyst/compensator.hpp"
#include "pihyst/coupling_matrix.hpp"
#include "pihyst/error.hpp"
#include "pihyst/span.hpp"
#include "pihyst/storage.hpp"

namespace pihyst {

// One axis's model and compensator options.
template <class T>
struct AxisConfig {
  RateModelParams<T> model{};  // model.model: the ModelParams; rate slopes and creep optional
  CompensatorOptions<T> options{};
};

template <class Axis, std::size_t A = dynamic_size>
class CoupledCompensator {
  using T = typename Axis::value_type;

 public:
  using value_type = T;
  using axis_type = Axis;
  static constexpr std::size_t axis_capacity = A;

  // axes: one AxisConfig per axis (a = axes.size()); coupling: K, a x a row-major, or
  // empty for none. An error in an axis's model names that axis (Error::axis); K's errors
  // name "coupling.matrix" (coupling_matrix.hpp). After an error axes() is 0 and step()
  // does nothing until a configuration succeeds.
  [[nodiscard]] Error configure(Span<const AxisConfig<T>> axes, Span<const T> coupling = {}) {
    count_ = 0;
    const std::size_t a = axes.size();
    if (Error e = coupling_.configure(coupling, a)) return e;
    if constexpr (A == dynamic_size) axes_.resize(a);
    for (Storage<T, A>* s : {&z_, &w_, &g_}) (void)resize_storage<T, A>(*s, a);
    for (std::size_t i = 0; i < a; ++i)
      if (Error e = axes_[i].configure(axes[i].model, axes[i].options)) {
        e.axis = i;
        return e;
      }
    count_ = a;
    return {};
  }

  // Every axis back to its initial state (Compensator::reset()).
  void reset() noexcept {
    for (std::size_t i = 0; i < count_; ++i) axes_[i].reset();
  }

  // One sample of every axis: in[i] is axis i's StepInput with in[i].z the desired
  // coupled output z_i; out[i] gets axis i's result, its z_model the coupled prediction
  // (K Γ(x))_i. The other inputs are the axis's own: target and rate_z (the preview's next
  // extremum, the rate law's displacement) are in the decoupled coordinates w = K⁻¹ z; lo,
  // hi and x_offset in the axis's input units. A non-finite z on any axis rejects the
  // sample on every axis (each holds its input, step_rejected), since every w_i depends
  // on every z_j. Returns the OR of the axes' flags; step_rejected alone, with out
  // untouched, when in or out holds fewer than axes() elements.
  std::uint32_t step(Span<const StepInput<T>> in, Span<StepResult<T>> out) noexcept {
    if (in.size() < count_) return step_rejected;
    return run(out, [&](std::size_t i) -> const StepInput<T>& { return in[i]; });
  }

  // Shorthand: set-points only (no preview, no window, rates from the configured source).
  std::uint32_t step(Span<const T> z, Span<StepResult<T>> out) noexcept {
    if (z.size() < count_) return step_rejected;
    return run(out, [&](std::size_t i) {
      StepInput<T> s;
      s.z = z[i];
      return s;
    });
  }

  std::size_t axes() const noexcept { return count_; }
  const Axis& axis(std::size_t i) const noexcept { return axes_[i]; }
  Axis& axis(std::size_t i) noexcept { return axes_[i]; }  // e.g. relax_creep(x)
  const CouplingMatrix<T, A>& coupling() const noexcept { return coupling_; }

 private:
  template <class Input>
  std::uint32_t run(Span<StepResult<T>> out, Input&& input) noexcept {
    const std::size_t a = count_;
    if (out.size() < a) return step_rejected;
    bool finite = true;
    for (std::size_t i = 0; i < a; ++i) finite = finite && std::isfinite(input(i).z);
    const T nan = std::numeric_limits<T>::quiet_NaN();
    std::uint32_t flags = 0;
    if (coupling_.identity()) {
      for (std::size_t i = 0; i < a; ++i) {
        if (finite) {
          out[i] = axes_[i].step(input(i));
        } else {
          StepInput<T> s = input(i);
          s.z = nan;
          out[i] = axes_[i].step(s);
        }
        flags |= out[i].flags;
      }
      return flags;
    }
    for (std::size_t i = 0; i < a; ++i) z_[i] = input(i).z;
    coupling_.solve(z_.data(), w_.data());  // eq (9.2)
    for (std::size_t i = 0; i < a; ++i) {
      StepInput<T> s = input(i);
      s.z = finite ? w_[i] : nan;
      out[i] = axes_[i].step(s);
      g_[i] = out[i].z_model;
      flags |= out[i].flags;
    }
    coupling_.apply(g_.data(), z_.data());  // eq (9.1): what the sensors will see
    for (std::size_t i = 0; i < a; ++i) out[i].z_model = z_[i];
    return flags;
  }

  AxisStorage<Axis, A> axes_{};
  CouplingMatrix<T, A> coupling_{};
  Storage<T, A> z_{}, w_{}, g_{};  // set-points, decoupled set-points, the axes' own outputs
  std::size_t count_ = 0;
};

}  // namespace pihyst
