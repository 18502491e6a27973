#include <gtest/gtest.h>

#include <atomic>
#include <cstdint>
#include <thread>
#include <vector>

#include <pihyst/runtime/spsc_ring.hpp>

using pihyst::runtime::SpscRing;

namespace {

TEST(SpscRing, RefusesCapacityThatIsNotAPowerOfTwo) {
  EXPECT_THROW(SpscRing<int>(1000), std::invalid_argument);
  EXPECT_THROW(SpscRing<int>(1), std::invalid_argument);
  EXPECT_NO_THROW(SpscRing<int>(1024));
}

TEST(SpscRing, FullRingRefusesWithoutBlockingAndKeepsOrder) {
  SpscRing<int> r(8);
  for (int i = 0; i < 8; ++i) EXPECT_TRUE(r.push(i));
  EXPECT_FALSE(r.push(99));  // full: dropped, never blocks
  EXPECT_EQ(r.size(), 8u);
  int out[16];
  ASSERT_EQ(r.pop(out, 3), 3u);
  EXPECT_EQ(out[0], 0);
  EXPECT_EQ(out[2], 2);
  for (int i = 8; i < 11; ++i) EXPECT_TRUE(r.push(i));  // wraps around
  EXPECT_FALSE(r.push(99));
  ASSERT_EQ(r.pop(out, 16), 8u);
  for (int i = 0; i < 8; ++i) EXPECT_EQ(out[i], i + 3);
  EXPECT_EQ(r.pop(out, 16), 0u);
}

// One producer, one consumer, 2 million records: everything that was accepted arrives
// once, in order; pushed + dropped = offered.
TEST(SpscRing, TwoThreadsEveryAcceptedRecordArrivesInOrder) {
  struct Rec {
    std::uint64_t seq, check;
  };
  SpscRing<Rec> r(1024);
  const std::uint64_t n = 2000000;
  std::uint64_t dropped = 0;
  std::atomic<bool> done{false};
  std::vector<std::uint64_t> accepted;
  accepted.reserve(n);
  std::thread producer([&] {
    for (std::uint64_t i = 0; i < n; ++i) {
      if (r.push(Rec{i, i * 2654435761u})) accepted.push_back(i);
      else ++dropped;
    }
    done.store(true, std::memory_order_release);
  });
  std::vector<std::uint64_t> got;
  got.reserve(n);
  Rec buf[256];
  bool bad_check = false;
  for (;;) {
    const bool finished = done.load(std::memory_order_acquire);
    const std::size_t k = r.pop(buf, 256);
    for (std::size_t i = 0; i < k; ++i) {
      got.push_back(buf[i].seq);
      bad_check = bad_check || buf[i].check != buf[i].seq * 2654435761u;
    }
    if (k == 0 && finished) break;
    if (k == 0) std::this_thread::yield();
  }
  producer.join();
  EXPECT_FALSE(bad_check);
  EXPECT_EQ(got, accepted);
  EXPECT_EQ(got.size() + dropped, n);
}

}  // namespace
