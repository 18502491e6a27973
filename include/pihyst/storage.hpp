#pragma once
// The storage behind every sized type. A fixed N is a capacity: BoundedArray<T, N> holds
// up to N elements in place (no heap) and knows its run-time size n <= N (N until it is
// sized), so one instantiation serves every model that fits. `dynamic_size` (0) uses std::vector
// (tools only, never the real-time loop).
#include <array>
#include <cstddef>
#include <type_traits>
#include <vector>

namespace pihyst {

inline constexpr std::size_t dynamic_size = 0;

template <class T, std::size_t N>
class BoundedArray {
  static_assert(N > 0, "a BoundedArray needs a capacity; use dynamic_size for std::vector");

 public:
  static constexpr std::size_t capacity() noexcept { return N; }
  constexpr std::size_t size() const noexcept { return size_; }
  constexpr bool empty() const noexcept { return size_ == 0; }
  constexpr T* data() noexcept { return data_.data(); }
  constexpr const T* data() const noexcept { return data_.data(); }
  constexpr T& operator[](std::size_t i) noexcept { return data_[i]; }
  constexpr const T& operator[](std::size_t i) const noexcept { return data_[i]; }
  constexpr T* begin() noexcept { return data_.data(); }
  constexpr T* end() noexcept { return data_.data() + size_; }
  constexpr const T* begin() const noexcept { return data_.data(); }
  constexpr const T* end() const noexcept { return data_.data() + size_; }

  // n value-initialised elements (like std::vector::assign(n, T{})); false when n > N.
  constexpr bool assign_zero(std::size_t n) noexcept {
    if (n > N) return false;
    size_ = n;
    for (std::size_t i = 0; i < n; ++i) data_[i] = T{};
    return true;
  }
  constexpr void fill(const T& v) noexcept {
    for (std::size_t i = 0; i < size_; ++i) data_[i] = v;
  }

 private:
  std::array<T, N> data_{};
  std::size_t size_ = N;  // like std::array until sized: N zeros
};

template <class T, std::size_t N>
using Storage = std::conditional_t<N == dynamic_size, std::vector<T>, BoundedArray<T, N>>;

// A run-time count of objects (e.g. one compensator per axis) within a capacity A: in place
// (every element constructed; the owner keeps the count), or a std::vector for dynamic_size.
template <class X, std::size_t A>
using AxisStorage = std::conditional_t<A == dynamic_size, std::vector<X>, std::array<X, A>>;

// Sizes a storage to n zero elements. A fixed capacity cannot grow: returns false when
// n > N. Configuration time only (a vector may allocate).
template <class T, std::size_t N>
bool resize_storage(Storage<T, N>& s, std::size_t n) {
  if constexpr (N == dynamic_size) {
    s.assign(n, T{});
    return true;
  } else {
    return s.assign_zero(n);
  }
}

}  // namespace pihyst
