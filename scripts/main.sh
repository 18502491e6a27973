#!/usr/bin/env bash
# The main job: ffctl runs the singularity-free feed-forward loop at 10 kHz on the
# simulated plant (8 Hz triangle) for a few seconds, prints its summary, writes the LCM
# log and plots desired vs measured and the error from that log:
#   out/ffctl-summary.json, out/ffctl.lcmlog, out/ffctl.png
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
scripts/build.sh
B=${PIHYST_BUILD_DIR:-build}
DURATION=${PIHYST_MAIN_DURATION:-3}
mkdir -p out
"$B/apps/ffctl" --config configs/sim.toml --duration "$DURATION" --summary json \
  --lcm-log out/ffctl.lcmlog | tee out/ffctl-summary.json
"${PIHYST_VENV:-.venv}/bin/python" python/ffctl_plot.py out/ffctl.lcmlog --types "$B/lcm_gen/python" \
  --png out/ffctl.png --from 0 --to 0.5 > out/ffctl-log.json
echo "main: summary out/ffctl-summary.json, LCM log out/ffctl.lcmlog (decoded: out/ffctl-log.json), plot out/ffctl.png" >&2
