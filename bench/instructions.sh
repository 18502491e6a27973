#!/usr/bin/env bash
# Instructions per sample of the compensator methods, counted by callgrind (stable on a
# noisy machine): total instructions at 20000 samples minus at 10000, over 10000.
# Beside it, the arithmetic floor: floating-point operations one sample needs.
# usage: bench/instructions.sh [BUILD_DIR]
set -euo pipefail
BUILD=${1:-build}
DRIVER="$BUILD/bench/bench_instructions"
command -v valgrind >/dev/null || { echo "instructions.sh: needs valgrind (Debian: valgrind)" >&2; exit 1; }
[ -x "$DRIVER" ] || { echo "instructions.sh: build first ($DRIVER missing)" >&2; exit 1; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
total() {  # method N samples -> instruction total
  valgrind --tool=callgrind --callgrind-out-file="$tmp/cg.out" "$DRIVER" "$1" "$2" "$3" >/dev/null 2>&1
  awk '/^summary:/ {print $2}' "$tmp/cg.out"
}
# Floor per sample, M = 3 dead zones: inverse plays 3N (add, sub, min/max pair counted
# as 2) + inverse dot 2N + forward plays 4N + two dot products 4N + dead zones 4 x 2M.
printf "%-17s %5s %14s %12s\n" method N instr/sample flop-floor
for method in classical singularity-free preview; do
  for n in 12 128; do
    a=$(total "$method" "$n" 10000)
    b=$(total "$method" "$n" 20000)
    per=$(( (b - a) / 10000 ))
    floor=$(( 13 * n + 24 ))
    printf "%-17s %5d %14d %12d\n" "$method" "$n" "$per" "$floor"
  done
done
