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
  # posecast-web: three.js for the pages, and the browser its tests drive
  libjs-three chromium
  # interop tests (tests/interop, tests/python): Blender imports our BVH, liblo's oscdump and
  # oscsend speak OSC, the Python package runs on Debian's grpcio and protobuf
  blender liblo-tools python3-grpcio python3-protobuf python3-numpy
)
# Node (the browser and interop tests' clients): Debian's, unless a node with npm is already
# installed (another vendor's nodejs package bundles npm and conflicts with Debian's npm).
if ! command -v node >/dev/null 2>&1 || ! command -v npm >/dev/null 2>&1; then
  PACKAGES+=(nodejs npm)
fi

missing=()
for pkg in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$pkg")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "setup: all ${#PACKAGES[@]} packages present"
else
  echo "setup: installing ${missing[*]}"
  SUDO=""
  if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -q
  $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

# The browser tests' npm packages (puppeteer-core, no browser download: they drive Debian's
# chromium), exactly as tests/web/package-lock.json pins them; again only when the lock changed.
web_tests="$(cd "$(dirname "$0")/.." && pwd)/tests/web"
stamp="$web_tests/node_modules/.posecast-lock.sha256"
want=$(sha256sum "$web_tests/package-lock.json" | cut -d' ' -f1)
if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
  echo "setup: npm ci in tests/web"
  PUPPETEER_SKIP_DOWNLOAD=1 npm ci --prefix "$web_tests" --no-audit --no-fund --loglevel=error
  echo "$want" >"$stamp"
fi

# The interop tests' npm packages (@grpc/grpc-js, @grpc/proto-loader, osc), exactly as the
# committed package-lock.json pins them, into tests/interop/node/node_modules; again only when
# the lock changed since the last install.
NODE_DIR="$(dirname "$0")/../tests/interop/node"
if ! cmp -s "$NODE_DIR/package-lock.json" "$NODE_DIR/node_modules/.installed-lock.json"; then
  echo "setup: npm ci in tests/interop/node"
  (cd "$NODE_DIR" && npm ci --no-audit --no-fund --ignore-scripts &&
     cp package-lock.json node_modules/.installed-lock.json)
else
  echo "setup: npm packages of tests/interop/node present"
fi
