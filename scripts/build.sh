#!/usr/bin/env bash
# Configures and builds posecast into build/ with Ninja (and ccache when present).
# Usage: scripts/build.sh [ninja targets...]
# POSECAST_CMAKE_ARGS adds cmake options (e.g. -DPOSECAST_CPU=baseline, -DPOSECAST_WERROR=ON); they
# are applied to an existing build folder too.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${POSECAST_BUILD_DIR:-build}
# ccache: key on paths relative to the checkout, so clones in other folders share the cache.
export CCACHE_BASEDIR="$PWD" CCACHE_NOHASHDIR=1
if [ ! -f "$BUILD_DIR/build.ninja" ]; then
  # shellcheck disable=SC2086  # word splitting of the options is wanted
  cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo ${POSECAST_CMAKE_ARGS:-}
elif [ -n "${POSECAST_CMAKE_ARGS:-}" ]; then
  # shellcheck disable=SC2086
  cmake "$BUILD_DIR" ${POSECAST_CMAKE_ARGS} >/dev/null
fi
cmake --build "$BUILD_DIR" -- -j"$(nproc)" "$@"
