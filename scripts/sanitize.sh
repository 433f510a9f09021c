#!/usr/bin/env bash
# Builds posecast with AddressSanitizer, LeakSanitizer and UndefinedBehaviorSanitizer in
# build-asan/ and runs the CTest suite there: every test binary and every process a test starts
# (server, agent, tools) is instrumented, and a report from any of them fails the run.
# Usage: scripts/sanitize.sh [ctest arguments, e.g. -L server]   (docs/testing.md)
set -euo pipefail
cd "$(dirname "$0")/.."
dir=${POSECAST_SANITIZE_DIR:-build-asan}
export CCACHE_BASEDIR="$PWD" CCACHE_NOHASHDIR=1
if [ ! -f "$dir/build.ninja" ]; then
  cmake -S . -B "$dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DPOSECAST_SANITIZE=ON \
    -DPOSECAST_BUILD_BENCHMARKS=OFF
fi
cmake --build "$dir" -- -j"$(nproc)"

# Reports go to files, one per process, so that a report from a child process (a server a test
# started) fails the run even when the test itself passed.
reports="$PWD/$dir/sanitizer-reports"
rm -rf "$reports"
mkdir -p "$reports"
supp="$PWD/tests/sanitizers"
export ASAN_OPTIONS="log_path=$reports/asan:detect_leaks=1:strict_string_checks=1:detect_stack_use_after_return=1"
export LSAN_OPTIONS="suppressions=$supp/lsan.supp:print_suppressions=0"
export UBSAN_OPTIONS="log_path=$reports/ubsan:print_stacktrace=1:halt_on_error=1"
status=0
ctest --test-dir "$dir" --output-on-failure -j"$(nproc)" --timeout 1200 "$@" || status=$?
shopt -s nullglob
found=("$reports"/*)
if [ ${#found[@]} -gt 0 ]; then
  echo "sanitize.sh: ${#found[@]} sanitizer report(s) in $reports:" >&2
  for f in "${found[@]}"; do
    echo "== $f" >&2
    head -60 "$f" >&2
  done
  status=1
fi
exit "$status"
