#!/usr/bin/env bash
# Reproduces the experiment results of docs/RESULTS.md (chapters 2-4): builds the databases,
# flies the committed experiments (datasets/experiments/) and runs the full-state control-loop
# benchmark. Expects a Release build with benchmarks in build/release (as
# scripts/test.sh makes); writes the databases to out/.
#   bash scripts/experiments.sh [--skip-build]
set -euo pipefail
cd "$(dirname "$0")/.."
epc=build/release/compiler/epc
[ -x "$epc" ] || { echo "experiments.sh: $epc not found: run scripts/test.sh first" >&2; exit 2; }
export SOURCE_DATE_EPOCH=${SOURCE_DATE_EPOCH:-1765584000}
mkdir -p out
if [ "${1:-}" != "--skip-build" ]; then
  "$epc" build datasets/configs/full_state.yaml -o out/full_state.h5 --threads 2
  "$epc" build datasets/configs/cascaded.yaml -o out/cascaded.h5 --threads 2
  "$epc" build datasets/configs/robust.yaml -o out/robust.h5 --threads 2
  "$epc" build datasets/configs/robust_cascaded.yaml -o out/robust_cascaded.h5 --threads 2
  "$epc" build datasets/configs/wind.yaml -o out/wind.h5 --threads 2
fi
for e in step_response polynomial_feedforward aggressive_constraints residual_path_heldout; do
  "$epc" experiment "datasets/experiments/$e.yaml"
  echo
done
"$epc" experiment datasets/experiments/step_6m.yaml --database fse_db=out/full_state.h5 \
  --database cascaded_db=out/cascaded.h5
echo
"$epc" experiment datasets/experiments/robust_velocity.yaml --database nominal=out/robust.h5 \
  --database robust=out/robust.h5 --database robust_scan=out/robust.h5 \
  --database robust_observed=out/robust.h5
echo
"$epc" experiment datasets/experiments/robust_roll_rate.yaml \
  --database nominal=out/robust_cascaded.h5 --database robust=out/robust_cascaded.h5
echo
"$epc" experiment datasets/experiments/wind_learning.yaml --database none=out/wind.h5 \
  --database lwpr=out/wind.h5 --database issgpr=out/wind.h5 --database luenberger=out/wind.h5
if [ -x build/release/tests/bench_full_state ]; then
  build/release/tests/bench_full_state --benchmark_min_time=2
fi
