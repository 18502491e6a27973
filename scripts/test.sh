#!/usr/bin/env bash
# Builds everything and runs every test (GoogleTest through ctest).
# `scripts/test.sh --quick`: the plain ctest suite and pytest only (no sanitizers, cross
# builds or fuzzing).
set -euo pipefail
cd "$(dirname "$0")/.."
QUICK=0
case "${1:-}" in
  "") ;;
  --quick) QUICK=1 ;;
  *) echo "test: usage: scripts/test.sh [--quick]" >&2; exit 2 ;;
esac
SUMMARY=$(mktemp)
trap 'rm -f "$SUMMARY"' EXIT
# Every ctest stage's closing line is kept, so the last line of this script can total them.
ctest_stage() { ctest "$@" 2>&1 | tee -a "$SUMMARY"; }
scripts/setup.sh
scripts/build.sh
ctest_stage --test-dir "${PIHYST_BUILD_DIR:-build}" --output-on-failure --parallel "$(nproc)"

# The Python package (installed into .venv by setup.sh) against the tool just built.
echo "test: Python package (pytest tests/python)" >&2
PIHYST_CLI="${PIHYST_BUILD_DIR:-build}/apps/pihyst" "${PIHYST_VENV:-.venv}/bin/python" -m pytest -q -p no:cacheprovider \
  tests/python 2>&1 | tee "$SUMMARY.py"
[ "${PIPESTATUS[0]}" -eq 0 ]
py_passed=$(grep -Eo '[0-9]+ passed' "$SUMMARY.py" | tail -1 | awk '{print $1}')
rm -f "$SUMMARY.py"
if [ "$QUICK" = 1 ]; then
  total=$(grep -Eo 'tests failed out of [0-9]+' "$SUMMARY" | awk -v py="${py_passed:-0}" '{s += $5} END {print s + py}')
  echo "test: the quick stages passed (ctest plain, pytest); scripts/test.sh runs the sanitizers, the cross builds and fuzzing too"
  echo "tests: $total passed, 0 failed"
  exit 0
fi

# The same suite under AddressSanitizer + UndefinedBehaviorSanitizer (benchmarks, the
# install/consumer check and the build without Eigen/NLopt add nothing there).
echo "test: AddressSanitizer + UndefinedBehaviorSanitizer" >&2
PIHYST_BUILD_DIR=build-asan scripts/build.sh -DCMAKE_BUILD_TYPE=RelWithDebInfo -DPIHYST_SANITIZE=address,undefined \
  -DPIHYST_BUILD_BENCH=OFF
ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1 \
  ctest_stage --test-dir build-asan --output-on-failure --parallel "$(nproc)" -E '^(Package|Layering)\.'

# The loop (one axis and several), the SPSC ring, the LCM publisher thread, ffctl end to end
# and the CAN driver (with the loop; ffctl's CAN backend against ffcan-sim) under
# ThreadSanitizer (only the targets those tests need).
echo "test: ThreadSanitizer (loop, multi-axis loop, ring, publisher, ffctl, CAN driver)" >&2
cmake -S . -B build-tsan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DPIHYST_SANITIZE=thread \
  -DPIHYST_BUILD_BENCH=OFF -DPIHYST_INSTALL=OFF >/dev/null
cmake --build build-tsan --parallel "$(nproc)" --target test_loop test_multi_axis_loop test_spsc_ring test_ffctl ffctl lcm_trace_listener \
  test_can_driver test_ffcan_sim ffcan-sim
TSAN_OPTIONS="halt_on_error=1 second_deadlock_stack=1 suppressions=$PWD/tests/tsan.supp" \
  ctest_stage --test-dir build-tsan --output-on-failure -R '^(ControlLoop|MultiAxisLoop|SpscRing|Ffctl|FfctlCommands|CanDriver|FfcanSim)\.'

# The core tests cross-built for aarch64 Linux, run under qemu-aarch64.
echo "test: aarch64 cross build under qemu" >&2
scripts/cross.sh | tee -a "$SUMMARY"

# Each libFuzzer target briefly (clang, ASan + UBSan), from its seed corpus.
echo "test: fuzzing" >&2
tests/fuzz/run.sh "${PIHYST_FUZZ_SECONDS:-20}"

total=$(grep -Eo 'tests failed out of [0-9]+' "$SUMMARY" | awk -v py="${py_passed:-0}" '{s += $5} END {print s + py}')
echo "test: every stage passed (ctest plain, pytest, ASan+UBSan, TSan, aarch64 under qemu; fuzzing found nothing)"
echo "tests: $total passed, 0 failed"
