#!/usr/bin/env bash
# Builds the libFuzzer targets with clang in build-fuzz/ and runs each briefly on its seed corpus.
# Usage: scripts/fuzz.sh [seconds per target, default 20]
set -euo pipefail
cd "$(dirname "$0")/.."
SECONDS_PER_TARGET=${1:-20}
FUZZ_DIR=${POSECAST_FUZZ_DIR:-build-fuzz}
# As in build.sh: ccache keys relative to the checkout, so clones in other folders share hits.
export CCACHE_BASEDIR="$PWD" CCACHE_NOHASHDIR=1
if [ ! -f "$FUZZ_DIR/build.ninja" ]; then
  CC=clang CXX=clang++ cmake -S . -B "$FUZZ_DIR" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DPOSECAST_BUILD_FUZZERS=ON -DPOSECAST_BUILD_TESTS=OFF -DPOSECAST_BUILD_BENCHMARKS=OFF
fi
targets=$(cd tests/fuzz && ls *_fuzzer.cc | sed 's/\.cc$//')
cmake --build "$FUZZ_DIR" -- -j"$(nproc)" $targets
failed=0
for t in $targets; do
  corpus=tests/fuzz/corpus/$t
  work=$(mktemp -d)
  [ -d "$corpus" ] && cp -r "$corpus"/. "$work"/
  echo "fuzz: $t for ${SECONDS_PER_TARGET}s"
  if ! "$FUZZ_DIR/tests/fuzz/$t" -max_total_time="$SECONDS_PER_TARGET" -rss_limit_mb=2048 \
        -max_len=65536 -print_final_stats=1 "$work" > "$FUZZ_DIR/$t.log" 2>&1; then
    echo "fuzz: $t FAILED (log: $FUZZ_DIR/$t.log)"; tail -40 "$FUZZ_DIR/$t.log"; failed=1
  else
    grep -E 'stat::number_of_executed_units' "$FUZZ_DIR/$t.log" | sed "s/^/fuzz: $t /"
  fi
  rm -rf "$work"
done
exit $failed
