#!/usr/bin/env bash
# Set up, build (warnings are errors), check the component rules, and run every test: unit,
# integration and data-driven tests (CTest), then each fuzz target briefly. Exits non-zero when
# anything fails.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
BUILD_DIR=${POSECAST_BUILD_DIR:-build}
POSECAST_CMAKE_ARGS="-DPOSECAST_WERROR=ON ${POSECAST_CMAKE_ARGS:-}" scripts/build.sh
# Includes and link dependencies against the rules of docs/architecture.md.
scripts/check_layering.py --build-dir "$BUILD_DIR"
ctest --test-dir "$BUILD_DIR" --output-on-failure -j"$(nproc)" --timeout 600
scripts/fuzz.sh "${POSECAST_FUZZ_SECONDS:-15}"
