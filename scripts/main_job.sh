#!/usr/bin/env bash
# The main job: installs what is needed, builds the release tree and flies the default
# vehicle's outer-loop MPC along the reference circle and line, printing tracking and
# solve-time figures.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
bash scripts/setup.sh
cmake -S . -B build/release -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build/release -j "${EPC_JOBS:-$(nproc)}" --target epc
config="${1:-datasets/configs/default.yaml}"
build/release/compiler/epc simulate "$config" --trajectory circle --steps 2000
build/release/compiler/epc simulate "$config" --trajectory line --steps 2000
