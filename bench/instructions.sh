#!/usr/bin/env bash
# Instructions per sample of the code bench_core times, counted by callgrind (stable on a
# noisy machine): `bench_core --count=CASE SAMPLES` runs only the batch() function that
# BM_Compensator_Step / BM_RateCompensator_Step time, and callgrind collects only inside
# it (--toggle-collect), so set-up is not counted. Beside it: the floor kernel's count
# (bench/floor_kernel.hpp, singularity-free constant law, from bench_floor) and the
# arithmetic floor, the floating-point operations one sample needs.
# valgrind 3.19 cannot run AVX-512 code: count a default or -mno-avx512f build.
# usage: bench/instructions.sh [BUILD_DIR] [SAMPLES]
set -euo pipefail
BUILD=${1:-build}
SAMPLES=${2:-10240}
CORE="$BUILD/bench/bench_core"
FLOOR="$BUILD/bench/bench_floor"
command -v valgrind >/dev/null || { echo "instructions.sh: needs valgrind (Debian: valgrind)" >&2; exit 1; }
[ -x "$CORE" ] && [ -x "$FLOOR" ] || { echo "instructions.sh: build bench_core and bench_floor first" >&2; exit 1; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
per_sample() {  # binary case -> instructions per sample inside the batch functions
  valgrind --tool=callgrind --collect-atstart=no --toggle-collect='*_batch*' --toggle-collect='*::batch()' \
    --callgrind-out-file="$tmp/cg.out" "$1" "--count=$2" "$SAMPLES" >/dev/null 2>&1 ||
    { echo "instructions.sh: $1 --count=$2 failed" >&2; exit 1; }
  awk -v n="$SAMPLES" '/^summary:/ {printf "%d", $2 / n}' "$tmp/cg.out"
}
# Arithmetic floor per sample, M = 3 dead zones: inverse plays 4n (x+r, x-r, min, max)
# + inverse sum 2n + forward plays 4n + forward sum 2n + the two dead-zone sets 2 x 4M
# (sub, max, mul, add); Table I, clamp and the checks are O(1) and not counted. The rate
# law adds per sample: weights 2n, S and |S| 2n, eq (13) n, eq (9) 5n (two running sums,
# a product, a division, r'), Table I a_i 2 x 9n, y'0 map 4n, sign pattern n: 33n.
printf "%-17s %4s %-7s %-7s %12s %12s %12s\n" method n T size instr/sample kernel flop-floor
for n in 12 128; do
  for method in classical singularity-free preview rate; do
    for variant in "double fixed" "double dynamic" "float fixed"; do
      set -- $variant
      [ "$method" = rate ] && [ "$2" = dynamic ] && continue
      [ "$method" = rate ] && [ "$1" = float ] && continue
      [ "$1" = float ] && [ "$method" != singularity-free ] && continue
      spec="$method:$n"
      [ "$1" = float ] && spec="$spec:float"
      [ "$2" = dynamic ] && spec="$spec:dynamic"
      per=$(per_sample "$CORE" "$spec")
      kernel=-
      if [ "$method" = singularity-free ] && [ "$2" = fixed ]; then
        kernel=$(per_sample "$FLOOR" "floor:$n$([ "$1" = float ] && echo :float || true)")
      fi
      floor=$(( 12 * n + 24 ))
      [ "$method" = rate ] && floor=$(( 45 * n + 24 ))
      printf "%-17s %4d %-7s %-7s %12d %12s %12d\n" "$method" "$n" "$1" "$2" "$per" "$kernel" "$floor"
    done
  done
done
