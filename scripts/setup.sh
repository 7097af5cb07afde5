#!/usr/bin/env bash
# Installs every Debian package the project needs. Idempotent: installs nothing when
# all are present, so it is safe to run before every build.
set -euo pipefail

PACKAGES=(
  build-essential cmake ninja-build pkg-config git
  libeigen3-dev
  coinor-libipopt-dev
  libsuitesparse-dev
  libhdf5-dev hdf5-tools
  libboost-serialization-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libyaml-cpp-dev libcli11-dev
  libopenmpi-dev openmpi-bin
  python3 python3-matplotlib python3-h5py python3-numpy
  python3-dev pybind11-dev python3-pybind11 python3-pytest
  gcc-arm-none-eabi qemu-system-arm g++-aarch64-linux-gnu qemu-user
  chromium
)

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "setup: all ${#PACKAGES[@]} packages present"
  exit 0
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  if command -v sudo >/dev/null 2>&1; then SUDO="sudo"; else
    echo "setup: missing packages (${missing[*]}) and not root; run as root or install sudo" >&2
    exit 1
  fi
fi
echo "setup: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
