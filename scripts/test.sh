#!/usr/bin/env bash
# The test command: installs what is needed, then builds and runs the whole suite twice,
# in Release and under AddressSanitizer + UndefinedBehaviorSanitizer, through CTest; then
# the tests of concurrent code (CTest label `threads`) once more under ThreadSanitizer; then
# the runtime alone with its own tests, assertions on.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
bash scripts/setup.sh
source scripts/configure.sh

jobs="${EPC_JOBS:-$(nproc)}"
# Sanitizer builds at -O1 with line tables only: they compile about 40 % faster than -O2 -g,
# and their reports keep function names and lines.
san_flags=(-DCMAKE_BUILD_TYPE=RelWithDebInfo "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -g1 -DNDEBUG"
  -DEPC_BUILD_BENCHMARKS=OFF)

echo "== Release build and tests"
# The Python module (EPC_BUILD_PYTHON) and its pytest suite (CTest label `python`) are built and
# run in this stage only: a sanitized extension would need the sanitizer runtime preloaded into
# the interpreter, so the sanitizer trees below leave the option off.
configure build/release -DCMAKE_BUILD_TYPE=Release -DEPC_BUILD_PYTHON=ON
cmake --build build/release -j "$jobs"
ctest --test-dir build/release --output-on-failure -j "$jobs"

echo "== ASan/UBSan build and tests"
configure build/sanitize "${san_flags[@]}" -DEPC_SANITIZE=address,undefined
cmake --build build/sanitize -j "$jobs"
ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
  ctest --test-dir build/sanitize --output-on-failure -j "$jobs"

echo "== ThreadSanitizer build and the concurrency tests (label threads)"
# Only the thread test targets are built, to keep this stage short on small machines.
tsan_start=$SECONDS
configure build/tsan "${san_flags[@]}" -DEPC_SANITIZE=thread
cmake --build build/tsan -j "$jobs" --target test_threads test_learning
TSAN_OPTIONS=halt_on_error=1 \
  ctest --test-dir build/tsan -L threads --output-on-failure -j "$jobs"
echo "== ThreadSanitizer stage: $((SECONDS - tsan_start)) s"

echo "== The runtime alone (EPC_BUILD_COMPILER=OFF) and its own tests, assertions on"
# What a vehicle's build sees: the runtime, its io and snapshot libraries and the tests that
# need nothing of the compiler (tests/CMakeLists.txt selects them by their includes). Built
# at -O2 without NDEBUG, the one configuration in which assert() and Eigen's own checks
# (sizes, indices, aliasing) run: every other stage compiles them out.
runtime_start=$SECONDS
configure build/runtime-only -DCMAKE_BUILD_TYPE=Release "-DCMAKE_CXX_FLAGS_RELEASE=-O2" \
  -DEPC_BUILD_COMPILER=OFF -DEPC_BUILD_BENCHMARKS=OFF -DEPC_WITH_MPI=OFF
cmake --build build/runtime-only -j "$jobs"
ctest --test-dir build/runtime-only --output-on-failure -j "$jobs"
echo "== Runtime-only stage: $((SECONDS - runtime_start)) s"
