#!/usr/bin/env bash
# Builds the libFuzzer targets with clang (+ ASan/UBSan) and runs each for SECONDS,
# starting from its seed corpus in tests/fuzz/corpus/<target>. A crash fails the run
# and leaves the reproducer in build-fuzz/findings/. The seed is fixed (PIHYST_FUZZ_SEED, 1 by
# default) so that a CI run is repeatable; set another seed to explore further.
# usage: tests/fuzz/run.sh SECONDS
set -euo pipefail
SECONDS_EACH=${1:?usage: tests/fuzz/run.sh SECONDS}
SEED=${PIHYST_FUZZ_SEED:-1}
cd "$(dirname "$0")/../.."
command -v clang++ >/dev/null || { echo "fuzz: needs clang (Debian: clang)" >&2; exit 1; }
CC=clang CXX=clang++ cmake -S . -B build-fuzz -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DPIHYST_FUZZ=ON \
  -DPIHYST_SANITIZE=address,undefined,fuzzer-no-link -DPIHYST_BUILD_TESTS=OFF -DPIHYST_BUILD_BENCH=OFF \
  -DPIHYST_INSTALL=OFF >/dev/null
targets=(model_file csv ffctl_config lcm_command can_frame text)
cmake --build build-fuzz --parallel "$(nproc)" --target "${targets[@]/#/fuzz_}"
mkdir -p build-fuzz/findings
for t in "${targets[@]}"; do
  work=build-fuzz/corpus/$t
  mkdir -p "$work"
  cp -n tests/fuzz/corpus/$t/* "$work/" 2>/dev/null || true
  echo "fuzz: $t for ${SECONDS_EACH}s, seed $SEED" >&2
  set +e
  build-fuzz/tests/fuzz/fuzz_$t -max_total_time="$SECONDS_EACH" -seed="$SEED" -artifact_prefix=build-fuzz/findings/$t- \
    -print_final_stats=1 "$work" >build-fuzz/$t.log 2>&1
  status=$?
  set -e
  grep -E "^(Done|stat::number_of_executed_units|==[0-9]+==ERROR|SUMMARY|artifact_prefix)" build-fuzz/$t.log || true
  if [ "$status" -ne 0 ]; then
    echo "fuzz: $t FAILED (status $status); log build-fuzz/$t.log, reproducer in build-fuzz/findings/" >&2
    tail -40 build-fuzz/$t.log >&2
    exit 1
  fi
done
