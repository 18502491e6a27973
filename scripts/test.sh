#!/usr/bin/env bash
# Builds everything and runs every test (GoogleTest through ctest).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
scripts/build.sh
ctest --test-dir "${PIHYST_BUILD_DIR:-build}" --output-on-failure --parallel "$(nproc)"
