#!/usr/bin/env bash
# Set up, build, and run every test: unit, integration and data-driven tests (CTest), then each
# fuzz target briefly. Exits non-zero when anything fails.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
scripts/build.sh
BUILD_DIR=${POSECAST_BUILD_DIR:-build}
ctest --test-dir "$BUILD_DIR" --output-on-failure -j"$(nproc)" --timeout 600
scripts/fuzz.sh "${POSECAST_FUZZ_SECONDS:-15}"
