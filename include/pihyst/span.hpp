#pragma once
// A minimal non-owning view (C++17 has no std::span) and the storage choice
// behind every sized type: std::array for a fixed size, std::vector for
// `dynamic_size` (tools only, never the real-time loop).
#include <array>
#include <cstddef>
#include <type_traits>
#include <utility>
#include <vector>

namespace pihyst {

inline constexpr std::size_t dynamic_size = 0;

template <class T>
class Span {
 public:
  constexpr Span() noexcept = default;
  constexpr Span(T* data, std::size_t size) noexcept : data_(data), size_(size) {}
  // Any lvalue container with data()/size() (std::array, std::vector, Span).
  template <class C, class = std::enable_if_t<
                         std::is_convertible_v<decltype(std::declval<C&>().data()), T*> &&
                         !std::is_same_v<std::remove_cv_t<C>, Span>>>
  constexpr Span(C& c) noexcept : data_(c.data()), size_(c.size()) {}  // NOLINT(implicit)
  template <std::size_t K>
  constexpr Span(T (&a)[K]) noexcept : data_(a), size_(K) {}  // NOLINT(implicit)
  template <class U, class = std::enable_if_t<std::is_same_v<const U, T>>>
  constexpr Span(Span<U> other) noexcept : data_(other.data()), size_(other.size()) {}  // NOLINT

  constexpr T* data() const noexcept { return data_; }
  constexpr std::size_t size() const noexcept { return size_; }
  constexpr bool empty() const noexcept { return size_ == 0; }
  constexpr T& operator[](std::size_t i) const noexcept { return data_[i]; }
  constexpr T* begin() const noexcept { return data_; }
  constexpr T* end() const noexcept { return data_ + size_; }

 private:
  T* data_ = nullptr;
  std::size_t size_ = 0;
};

template <class T, std::size_t N>
using Storage = std::conditional_t<N == dynamic_size, std::vector<T>, std::array<T, N>>;

// Sizes a storage to n elements. A fixed size cannot change: returns false when
// n differs from N. Configuration time only (a vector may allocate).
template <class T, std::size_t N>
bool resize_storage(Storage<T, N>& s, std::size_t n) {
  if constexpr (N == dynamic_size) {
    s.assign(n, T{});
    return true;
  } else {
    (void)s;
    return n == N;
  }
}

}  // namespace pihyst
