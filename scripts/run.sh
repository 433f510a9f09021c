#!/usr/bin/env bash
# The main job: set up, build, generate the embedded procedural default database and show it.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
scripts/build.sh posecast-db
BUILD_DIR=${POSECAST_BUILD_DIR:-build}
mkdir -p out
"$BUILD_DIR/database_tools/posecast-db" generate --out out/default.pcdb
"$BUILD_DIR/database_tools/posecast-db" info out/default.pcdb
