#!/usr/bin/env bash
# Installs every Debian package posecast needs, but only those that are missing, so it is cheap
# to run before every build. Works on a fresh Debian 12 machine (as root, or with sudo).
set -euo pipefail

PACKAGES=(
  # toolchain
  g++ cmake ninja-build ccache pkg-config git clang clang-format libclang-rt-14-dev
  # core
  libeigen3-dev libabsl-dev zlib1g-dev
  # synthesis engine
  libceres-dev libflann-dev
  # service, agent, client SDK
  libgrpc++-dev libprotobuf-dev protobuf-compiler protobuf-compiler-grpc libhidapi-dev
  libspdlog-dev libcpp-httplib-dev libcairo2-dev nlohmann-json3-dev
  # the command lines of posecast-db, -server, -agent and the client tools (header-only)
  libcli11-dev
  # the cluster (docs/scale-out.md): the NATS C client; nats-server for its tests and installs
  libnats-dev nats-server
  # tests and benchmarks
  libgtest-dev libgmock-dev googletest libbenchmark-dev python3 python3-matplotlib
  # service integration tests (self-signed TLS certificates)
  openssl
  # the start-up CPU check's test (an older CPU, emulated by qemu-user)
  qemu-user
  # operations tests (tests/ops: prometheus, promtool)
  prometheus
)

missing=()
for pkg in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$pkg")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "setup: all ${#PACKAGES[@]} packages present"
  exit 0
fi

echo "setup: installing ${missing[*]}"
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -q
$SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
