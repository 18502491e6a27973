#!/usr/bin/env bash
# The main job. Until ffctl exists: reproduce the paper's Fig. 11-12 feed-forward
# linearisation, print the summary and write out/fig11.{json,csv,png}.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
scripts/build.sh
mkdir -p out
"${PIHYST_BUILD_DIR:-build}/apps/pihyst" repro fig11 --csv out/fig11.csv --plot out/fig11.png | tee out/fig11.json
echo "main: summary out/fig11.json, traces out/fig11.csv, plot out/fig11.png" >&2
