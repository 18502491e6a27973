#!/usr/bin/env bash
# Builds the core compensator for a Cortex-M4F (arm-none-eabi, hard float, no
# exceptions, no RTTI), reports its code size, and fails if any heap function
# (malloc, operator new) is linked. Exit 77 (ctest: skipped) without the toolchain.
# usage: tests/embedded/cortex_m4.sh SOURCE_DIR WORK_DIR
set -euo pipefail
SRC=$1
WORK=$2
CXX=arm-none-eabi-g++
if ! command -v $CXX >/dev/null; then
  echo "SKIP: $CXX not installed (Debian: gcc-arm-none-eabi libstdc++-arm-none-eabi-newlib)"
  exit 77
fi
mkdir -p "$WORK"
FLAGS=(-std=c++17 -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16 -Os
       -fno-exceptions -fno-rtti -ffunction-sections -fdata-sections
       -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Werror -I"$SRC/include")
$CXX "${FLAGS[@]}" -c "$SRC/tests/embedded/cortex_m4.cpp" -o "$WORK/compensator.o"
$CXX "${FLAGS[@]}" -DPIHYST_FW_MAIN "$SRC/tests/embedded/cortex_m4.cpp" -o "$WORK/firmware.elf" \
  --specs=nano.specs --specs=nosys.specs -Wl,--gc-sections
echo "object (Compensator<float, 12, 3> with creep 3 x 4, configure + step; CoupledCompensator of two, configure + step):"
arm-none-eabi-size "$WORK/compensator.o"
echo "linked test firmware (with newlib-nano start-up):"
arm-none-eabi-size "$WORK/firmware.elf"
heap=$(arm-none-eabi-nm "$WORK/firmware.elf" | grep -E ' (malloc|_malloc_r|free|_free_r|calloc|realloc|_Znwj|_Znaj|_ZnwjRKSt9nothrow_t)$' || true)
if [ -n "$heap" ]; then
  echo "FAIL: heap functions linked into the firmware:"
  echo "$heap"
  exit 1
fi
echo "no heap functions linked (malloc, free, operator new)"
