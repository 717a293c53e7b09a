#!/usr/bin/env bash
# Installs every Debian 12 package the project needs to build, test and run.
# Usage: scripts/install-deps.sh [--trainer] [--fuzz]
#   --trainer  also installs libtorch and OpenBLAS (only needed with -DLANERCNN_BUILD_TRAINER=ON).
#   --fuzz     also installs clang and its libFuzzer runtime (scripts/fuzz.sh).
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
  libproj-dev proj-data zlib1g-dev libssl-dev libgeographiclib-dev libyaml-cpp-dev
  python3 python3-venv python3-pip python3-setuptools python3-wheel
  python3-grpcio python3-protobuf python3-numpy python3-matplotlib python3-pytest
)
for arg in "$@"; do
  case "$arg" in
    --trainer) PACKAGES+=(libtorch-dev libopenblas0-openmp) ;;
    --fuzz) PACKAGES+=(clang libclang-rt-14-dev libomp-14-dev) ;;
    *) echo "install-deps: unknown option $arg" >&2; exit 2 ;;
  esac
done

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
