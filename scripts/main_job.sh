#!/usr/bin/env bash
# The main job: installs what is needed, builds the release tree, builds the default
# vehicle's outer-loop database (exploration in closed-loop simulation) and prints its
# coverage on the held-out evaluation set (datasets/evaluation/heldout.yaml).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
bash scripts/setup.sh
source scripts/configure.sh
configure build/release -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build/release -j "${EPC_JOBS:-$(nproc)}" --target epc
config="${1:-datasets/configs/default.yaml}"
mkdir -p out
build/release/compiler/epc build "$config" -o out/default.h5
