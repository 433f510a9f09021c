#!/usr/bin/env bash
# Prints the Debian packages that own the shared libraries the given executables load, one per
# line, so that the container's runtime stage installs exactly those (and nothing to build with).
# Usage: runtime-packages.sh BINARY...
set -euo pipefail
for bin in "$@"; do
  if ! ldd "$bin" >/dev/null 2>&1; then
    echo "runtime-packages.sh: $bin is not a dynamic executable" >&2
    exit 1
  fi
  ldd "$bin" | awk '$2 == "=>" && $3 ~ /^\// {print $3}'
done | sort -u | while read -r lib; do
  real=$(readlink -f "$lib")
  # Debian 12 is usr-merged: dpkg may know the file under /lib or under /usr/lib.
  owner=$(dpkg -S "$real" 2>/dev/null || dpkg -S "${real#/usr}" 2>/dev/null || true)
  if [ -z "$owner" ]; then
    echo "runtime-packages.sh: no package owns $real (needed by $*)" >&2
    exit 1
  fi
  echo "${owner%%:*}"
done | sort -u
