#pragma once
// The C++ side of the C API (include/pihyst/pihyst.h): which compensators its handles
// hold. A model of up to 12 plays and 4 dead zones runs in the 12 x 4 capacity (a bank
// filled to it runs loops of compile-time length); larger ones, up to 128 x 8, in that.
#include <cstddef>

#include "pihyst/compensator.hpp"
#include "pihyst/compensator_bank.hpp"

namespace pihyst::capi {

inline constexpr std::size_t small_plays = 12, small_dead_zones = 4;
inline constexpr std::size_t large_plays = 128, large_dead_zones = 8;

using SmallCompensator = Compensator<double, small_plays, small_dead_zones>;
using LargeCompensator = Compensator<double, large_plays, large_dead_zones>;
using SmallBank = CompensatorBank<double, small_plays, small_dead_zones>;
using LargeBank = CompensatorBank<double, large_plays, large_dead_zones>;

}  // namespace pihyst::capi
