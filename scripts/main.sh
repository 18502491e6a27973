#!/usr/bin/env bash
# The main job: ffctl runs the singularity-free feed-forward loop at 10 kHz on the
# simulated plant (8 Hz triangle) for a few seconds, prints its summary, writes the LCM
# log and plots desired vs measured and the error from that log:
#   out/ffctl-summary.json, out/ffctl.lcmlog, out/ffctl.png
# It installs and builds only what that needs (scripts/setup.sh main; ffctl and its LCM
# types in ${PIHYST_MAIN_BUILD_DIR:-build-main}, without the tests, the benchmarks or the
# identification): scripts/test.sh builds everything.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh main
B=${PIHYST_MAIN_BUILD_DIR:-build-main}
if command -v ccache >/dev/null 2>&1; then export CMAKE_CXX_COMPILER_LAUNCHER=${CMAKE_CXX_COMPILER_LAUNCHER:-ccache}; fi
cmake -S . -B "$B" -G Ninja -DCMAKE_BUILD_TYPE=Release -DPIHYST_BUILD_TESTS=OFF -DPIHYST_BUILD_BENCH=OFF \
  -DPIHYST_BUILD_IDENTIFY=OFF -DPIHYST_INSTALL=OFF >/dev/null
cmake --build "$B" --parallel "$(nproc)" --target ffctl pihyst_lcm_gen
DURATION=${PIHYST_MAIN_DURATION:-3}
mkdir -p out
"$B/apps/ffctl" --config configs/sim.toml --duration "$DURATION" --summary json \
  --lcm-log out/ffctl.lcmlog | tee out/ffctl-summary.json
# the same plant and trajectory without hysteresis compensation (a straight-line model), for the plot
"$B/apps/ffctl" --config configs/sim-linear.toml --duration 0.6 --summary json \
  --lcm-log out/ffctl-linear.lcmlog > out/ffctl-linear-summary.json
"${PIHYST_VENV:-.venv}/bin/python" python/ffctl_plot.py out/ffctl.lcmlog --baseline out/ffctl-linear.lcmlog \
  --types "$B/lcm_gen/python" --png out/ffctl.png --from 0 --to 0.5 > out/ffctl-log.json
echo "main: summary out/ffctl-summary.json (uncompensated: out/ffctl-linear-summary.json), LCM logs out/ffctl.lcmlog" \
  "and out/ffctl-linear.lcmlog (decoded: out/ffctl-log.json), plot out/ffctl.png" >&2
