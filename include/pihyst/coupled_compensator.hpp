#pragma once
// Many axes with a static coupling (math.md §9): a stage whose sensors see z = K Γ(x),
// Γ_i each axis's own hysteresis model (PI, dead zone, creep, weight law) and K an a x a
// matrix. The compensator decouples, x = Γ⁻¹(K⁻¹ z) (math.md §9.2): every sample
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
#include <new>
#include <type_traits>
#include <vector>

#include "pihyst/compensator.hpp"
#include "pihyst/coupling_matrix.hpp"
#include "pihyst/error.hpp"
#include "pihyst/span.hpp"
#include "pihyst/storage.hpp"

namespace pihyst {

static_assert(std::is_trivially_destructible_v<StepResult<double>>, "CoupledCompensator builds results in place");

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
    for (Storage<T, A>* s : {&w_, &g_}) (void)resize_storage<T, A>(*s, a);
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
  // coupled output z_i; out[i] is axis i's own result (its z_model is Γ_i(x_i), the axis's
  // displacement, in the decoupled coordinates: compare it with decoupled()[i]; predict()
  // gives the sensors' K Γ(x)). The other inputs are the axis's own: target and rate_z
  // (the preview's next extremum, the rate law's displacement) in the decoupled
  // coordinates w = K⁻¹ z; lo, hi and x_offset in the axis's input units. A non-finite z on
  // any axis rejects the sample on every axis (each holds its input, step_rejected), since
  // every w_i depends on every z_j. Returns the OR of the axes' flags; step_rejected
  // alone, with out untouched, when in or out holds fewer than axes() elements.
  std::uint32_t step(Span<const StepInput<T>> in, Span<StepResult<T>> out) noexcept {
    const std::size_t a = count_;
    if (in.size() < a || out.size() < a) return step_rejected;
    if constexpr (A == 1) {
      if (a == 1 && coupling_.identity()) {  // the single-axis case: the axis's own call
        ::new (slot(out, 0)) StepResult<T>(axes_[0].step(in[0]));
        w_[0] = in[0].z;
        return out[0].flags;
      }
    }
    decouple([&](std::size_t j) { return in[j].z; });
    std::uint32_t flags = 0;
    for (std::size_t i = 0; i < a; ++i) {
      StepInput<T> s = in[i];
      s.z = w_[i];
      ::new (slot(out, i)) StepResult<T>(axes_[i].step(s));
      flags |= out[i].flags;
    }
    return flags;
  }

  // Shorthand: set-points only (no preview, no window, rates from the configured source);
  // each axis runs its own shorthand step(z), so one axis without K is that call alone.
  std::uint32_t step(Span<const T> z, Span<StepResult<T>> out) noexcept {
    const std::size_t a = count_;
    if (z.size() < a || out.size() < a) return step_rejected;
    if constexpr (A == 1) {
      if (a == 1 && coupling_.identity()) {
        ::new (slot(out, 0)) StepResult<T>(axes_[0].step(z[0]));
        w_[0] = z[0];
        return out[0].flags;
      }
    }
    decouple([&](std::size_t j) { return z[j]; });
    std::uint32_t flags = 0;
    for (std::size_t i = 0; i < a; ++i) {
      ::new (slot(out, i)) StepResult<T>(axes_[i].step(w_[i]));
      flags |= out[i].flags;
    }
    return flags;
  }

  // What the sensors will see for the inputs of the last step: z = K [Γ_i(x_i)] (math.md §9.1),
  // from each axis's z_model in out (the results of that step). Not part of step(): a
  // loop that does not trace it pays nothing.
  void predict(Span<const StepResult<T>> out, Span<T> z) noexcept {
    if (out.size() < count_ || z.size() < count_) return;
    for (std::size_t i = 0; i < count_; ++i) g_[i] = out[i].z_model;
    coupling_.apply(g_.data(), z.data());
  }

  std::size_t axes() const noexcept { return count_; }
  const Axis& axis(std::size_t i) const noexcept { return axes_[i]; }
  Axis& axis(std::size_t i) noexcept { return axes_[i]; }  // e.g. relax_creep(x)
  const CouplingMatrix<T, A>& coupling() const noexcept { return coupling_; }
  // The decoupled set-points w = K⁻¹ z of the last step (NaN when it was rejected).
  Span<const T> decoupled() const noexcept { return {w_.data(), count_}; }

 private:
  // Each axis's result is built in place in the caller's slot, `::new (slot(out, i))
  // StepResult<T>(axis.step(...))`: a prvalue initialises it (C++17's guaranteed elision).
  // An assignment would copy it from a temporary, re-reading the callee's 8-byte stores as
  // 16-byte loads, which store forwarding cannot serve (measured: 1.2x the single-axis
  // step). StepResult is trivially destructible, so no destructor is skipped.
  static void* slot(Span<StepResult<T>> out, std::size_t i) noexcept { return static_cast<void*>(&out[i]); }

  // w = K⁻¹ z (math.md §9.2), or NaN on every axis when some z_j is not finite. z_j read in place
  // (z(j)), never copied first: a copy's scalar stores re-read as the product's vector
  // loads stall store forwarding (measured: a quarter of an axis's step for 3 axes).
  template <class Z>
  void decouple(Z&& z) noexcept {
    bool finite = true;
    for (std::size_t i = 0; i < count_; ++i) finite = finite && std::isfinite(z(i));
    if (finite) {
      coupling_.solve(z, w_.data());
    } else {
      for (std::size_t i = 0; i < count_; ++i) w_[i] = std::numeric_limits<T>::quiet_NaN();
    }
  }

  AxisStorage<Axis, A> axes_{};
  CouplingMatrix<T, A> coupling_{};
  Storage<T, A> w_{}, g_{};  // decoupled set-points, predict()'s axis outputs
  std::size_t count_ = 0;
};

}  // namespace pihyst
