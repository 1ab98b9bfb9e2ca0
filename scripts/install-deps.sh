#!/usr/bin/env bash
# The one list of every Debian package mend needs to build, test, fuzz and run.
# Used by the README, CI (.ci/run) and docker/Dockerfile alike. Idempotent.
set -euo pipefail

PACKAGES=(
  # toolchain
  build-essential cmake pkg-config git
  clang libclang-rt-14-dev            # libFuzzer targets and the sanitizer runtime for clang
  # libraries
  libeigen3-dev                       # streaming/: linear algebra
  libzmq3-dev cppzmq-dev              # transport: ZeroMQ and its C++ binding
  protobuf-compiler libprotobuf-dev   # wire schema
  libboost-dev libboost-system-dev    # Boost.Asio: signals and timers in mendd
  libspdlog-dev libfmt-dev            # daemon logging
  # tests and benchmarks
  libgtest-dev libgmock-dev googletest libbenchmark-dev
  # cross-language check: a subscriber written against the .proto alone
  python3 python3-zmq python3-protobuf
)

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#PACKAGES[@]} packages present"
  exit 0
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
echo "install-deps: installing ${missing[*]}"
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
