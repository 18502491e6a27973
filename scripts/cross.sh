#!/usr/bin/env bash
# Cross-builds the core tests for aarch64 Linux and runs them under qemu-aarch64.
set -euo pipefail
cd "$(dirname "$0")/.."
cmake -S . -B build-aarch64 -G Ninja -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_TOOLCHAIN_FILE=cmake/toolchains/aarch64-linux-gnu.cmake \
  -DPIHYST_BUILD_APPS=OFF -DPIHYST_BUILD_BENCH=OFF -DPIHYST_INSTALL=OFF >/dev/null
cmake --build build-aarch64 --parallel "$(nproc)"
ctest --test-dir build-aarch64 --output-on-failure --parallel "$(nproc)"
