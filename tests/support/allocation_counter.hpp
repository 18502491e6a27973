#pragma once
// Replaces the global operator new/delete of the test executable that includes it
// (include it in exactly one source file of that executable) and counts allocations,
// so a test can assert that a real-time path allocates nothing.
#include <atomic>
#include <cstddef>
#include <cstdlib>
#include <new>

// GCC cannot see that the replaced operator new is malloc-backed and warns on the
// matching free().
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
#endif

namespace pihyst::test {
inline std::atomic<long> g_allocations{0};
}  // namespace pihyst::test

void* operator new(std::size_t n) {
  pihyst::test::g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) { return operator new(n); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
