#!/usr/bin/env bash
# The main job (README quick start): set up, build, and run the end-to-end demo — server on the
# embedded default database, a simulated IS-900 read by the sensor agent, two subscribers.
# Arguments are passed to scripts/demo.sh (--seconds N, --out DIR).
set -euo pipefail
cd "$(dirname "$0")/.."
exec scripts/demo.sh "$@"
