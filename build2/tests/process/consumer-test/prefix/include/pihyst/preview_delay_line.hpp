#pragma once
// Preview for streamed set-points: a fixed look-ahead of K samples. Each pushed sample
// comes out K samples later together with the next extremum at or after it, when that
// extremum is already inside the window (otherwise the newest value, flagged unknown).
// K is the added latency. Allocation-free, O(1) per sample.
#include <array>
#include <cstddef>

namespace pihyst {

template <class T>
struct PreviewSample {
  T z = T(0);              // the delayed set-point
  T target = T(0);         // next extremum at or after it (or the newest value)
  bool target_known = false;
};

template <class T, std::size_t K>
class PreviewDelayLine {
  static_assert(K >= 1, "a delay line needs at least one sample of look-ahead");

 public:
  static constexpr std::size_t latency_samples = K;

  void reset() noexcept {
    count_ = 0;
    ext_head_ = ext_size_ = 0;
    run_dir_ = 0;
  }

  // Pushes the newest set-point; returns true when `out` holds the sample K pushes ago.
  bool push(T z, PreviewSample<T>& out) noexcept {
    if (count_ > 0) {
      const T last = buf_[(count_ - 1) % (K + 1)];
      const int dir = z > last ? 1 : (z < last ? -1 : 0);
      if (dir != 0 && run_dir_ != 0 && dir != run_dir_) push_extremum(count_ - 1, last);  // last was a turning point
      if (dir != 0) run_dir_ = dir;
    }
    buf_[count_ % (K + 1)] = z;
    ++count_;
    if (count_ <= K) return false;
    const std::size_t index = count_ - 1 - K;  // the sample coming out
    while (ext_size_ > 0 && ext_[ext_head_].index < index) {
      ext_head_ = (ext_head_ + 1) % (K + 1);
      --ext_size_;
    }
    out.z = buf_[index % (K + 1)];
    if (ext_size_ > 0) {
      out.target = ext_[ext_head_].value;
      out.target_known = true;
    } else {
      out.target = z;
      out.target_known = false;
    }
    return true;
  }

 private:
  struct Extremum {
    std::size_t index;
    T value;
  };
  void push_extremum(std::size_t index, T value) noexcept {
    if (ext_size_ == K + 1) {  // cannot happen: at most K + 1 turning points in the window
      ext_head_ = (ext_head_ + 1) % (K + 1);
      --ext_size_;
    }
    ext_[(ext_head_ + ext_size_) % (K + 1)] = Extremum{index, value};
    ++ext_size_;
  }

  std::array<T, K + 1> buf_{};
  std::array<Extremum, K + 1> ext_{};
  std::size_t count_ = 0;
  std::size_t ext_head_ = 0, ext_size_ = 0;
  int run_dir_ = 0;
};

}  // namespace pihyst
