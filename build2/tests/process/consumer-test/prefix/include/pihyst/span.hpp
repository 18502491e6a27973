#pragma once
// A minimal non-owning view (C++17 has no std::span). storage.hpp (included here,
// since every sized type uses both) holds the owning storage.
#include <array>
#include <cstddef>
#include <type_traits>
#include <utility>
#include <vector>

#include "pihyst/storage.hpp"

namespace pihyst {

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

}  // namespace pihyst
