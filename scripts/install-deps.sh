#!/usr/bin/env bash
# Installs every Debian 12 package the project needs to build, test and run.
# Usage: scripts/install-deps.sh [--trainer]
#   --trainer  also installs libtorch and OpenBLAS (only needed with -DLANERCNN_BUILD_TRAINER=ON).
set -euo pipefail

SUDO=""
if [[ "$(id -u)" != "0" ]]; then SUDO="sudo"; fi

PACKAGES=(
  build-essential cmake ninja-build ccache pkg-config git
  libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler
  libsqlite3-dev sqlite3
  libeigen3-dev libboost-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  nlohmann-json3-dev libpugixml-dev libcli11-dev libspdlog-dev libfmt-dev
  libproj-dev proj-data zlib1g-dev libssl-dev
)
if [[ "${1:-}" == "--trainer" ]]; then
  PACKAGES+=(libtorch-dev libopenblas0-openmp)
fi

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [[ ${#missing[@]} -eq 0 ]]; then
  echo "install-deps: all ${#PACKAGES[@]} packages present"
  exit 0
fi
echo "install-deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
