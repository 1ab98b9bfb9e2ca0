#!/usr/bin/env bash
# Installs every dependency, builds mend with warnings as errors, runs the whole
# test suite; then does the same under AddressSanitizer + UndefinedBehaviorSanitizer,
# and gives each libFuzzer target a short budget. This is what CI runs.
set -euo pipefail
cd "$(dirname "$0")/.."

bash scripts/install-deps.sh
JOBS=${MEND_JOBS:-2}

echo "== build (release, -Werror)"
cmake -S . -B build -DCMAKE_BUILD_TYPE=RelWithDebInfo -DMEND_WERROR=ON >/dev/null
cmake --build build -j"$JOBS"
echo "== tests"
ctest --test-dir build --output-on-failure -j"$JOBS" --timeout 600

if [ "${MEND_SKIP_SANITIZE:-0}" != 1 ]; then
  echo "== build (ASan + UBSan)"
  # Debug keeps assertions (Eigen's bounds checks included); -O1 keeps the
  # numerical tests within minutes instead of hours under the sanitizers.
  cmake -S . -B build-asan -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_FLAGS_DEBUG="-g -O1" \
        -DMEND_WERROR=ON -DMEND_SANITIZE=ON \
        -DMEND_BUILD_BENCHMARKS=OFF >/dev/null
  cmake --build build-asan -j"$JOBS"
  echo "== tests under ASan + UBSan"
  ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    ctest --test-dir build-asan --output-on-failure -j"$JOBS" --timeout 900 -LE slow
fi

if [ -x scripts/fuzz.sh ] && [ "${MEND_SKIP_FUZZ:-0}" != 1 ]; then
  echo "== fuzzing (short budget)"
  bash scripts/fuzz.sh "${MEND_FUZZ_SECONDS:-20}"
fi
