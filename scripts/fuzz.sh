#!/usr/bin/env bash
# Builds the libFuzzer targets (tests/fuzz, clang + ASan + UBSan) and runs each
# for SECONDS seconds; prints executions, corpus size and crashes per target and
# exits non-zero if any target found a crash (or an invariant failure, which the
# targets turn into a crash). docs/fuzzing.md says how to run longer by hand.
#
#   bash scripts/fuzz.sh [SECONDS]          (default 20 per target)
#
# Environment:
#   MEND_FUZZ_BUILD_DIR   build directory (default build-fuzz)
#   MEND_FUZZ_CXX         clang++ to use (default clang++-14, else clang++)
#   MEND_FUZZ_TARGETS     space-separated subset, e.g. "c3d_reader trc_reader"
#   MEND_FUZZ_SHARED_DATA more recordings for the seeds (default ../shared/data)
#   MEND_JOBS             build parallelism (default 2)
#
# Where things go (under $MEND_FUZZ_BUILD_DIR/tests/fuzz/):
#   seeds/<target>/    seed corpus, regenerated from the real files every run
#   corpus/<target>/   the growing working corpus (kept between runs)
#   crashes/<target>/  crash-*, leak-*, timeout-*, oom-* inputs libFuzzer saved
#   logs/<target>.log  libFuzzer's output of the last run
# An input running longer than 60 s is a failure too (timeout-*): generous,
# because on a loaded shared machine a 0.2 s input once took 11 s of wall time.
# tests/fuzz/regressions/<target>/ (checked in) is replayed as seeds every run.
set -euo pipefail
cd "$(dirname "$0")/.."

SECONDS_PER_TARGET=${1:-20}
if ! [[ "$SECONDS_PER_TARGET" =~ ^[0-9]+$ ]] || [ "$SECONDS_PER_TARGET" -lt 1 ]; then
  echo "usage: scripts/fuzz.sh [SECONDS per target, >= 1]" >&2
  exit 2
fi
BUILD=${MEND_FUZZ_BUILD_DIR:-build-fuzz}
JOBS=${MEND_JOBS:-2}
SHARED=${MEND_FUZZ_SHARED_DATA:-../shared/data}
CXX_BIN=${MEND_FUZZ_CXX:-}
if [ -z "$CXX_BIN" ]; then
  if command -v clang++-14 >/dev/null; then CXX_BIN=clang++-14; else CXX_BIN=clang++; fi
fi
if ! command -v "$CXX_BIN" >/dev/null; then
  echo "fuzz: $CXX_BIN not found (bash scripts/install-deps.sh installs clang)" >&2
  exit 2
fi

# target  -max_len (bytes): a few times the largest seed of the format.
TARGETS=(
  "ingest_decoder 8192"
  "c3d_reader 32768"
  "trc_reader 16384"
  "csv_reader 16384"
  "qtm_labels_reader 16384"
)
if [ -n "${MEND_FUZZ_TARGETS:-}" ]; then
  selected=()
  for entry in "${TARGETS[@]}"; do
    for want in $MEND_FUZZ_TARGETS; do
      [ "${entry%% *}" = "$want" ] && selected+=("$entry")
    done
  done
  if [ ${#selected[@]} -eq 0 ]; then
    echo "fuzz: no target matches MEND_FUZZ_TARGETS='$MEND_FUZZ_TARGETS'" >&2
    exit 2
  fi
  TARGETS=("${selected[@]}")
fi

echo "== fuzz build ($BUILD, $CXX_BIN)"
cmake -S . -B "$BUILD" -DCMAKE_CXX_COMPILER="$CXX_BIN" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
      -DMEND_FUZZ=ON -DMEND_WERROR=ON -DMEND_BUILD_TESTS=OFF -DMEND_BUILD_BENCHMARKS=OFF >/dev/null
cmake --build "$BUILD" -j"$JOBS" --target mend_fuzzers

FUZZ="$BUILD/tests/fuzz"
rm -rf "$FUZZ/seeds"
SEED_ARGS=("$FUZZ/seeds" "$PWD")
[ -d "$SHARED" ] && SEED_ARGS+=("$SHARED")
"$FUZZ/make_fuzz_seeds" "${SEED_ARGS[@]}"

export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1:symbolize=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}

count_artifacts() {
  find "$1" -maxdepth 1 -type f \( -name 'crash-*' -o -name 'leak-*' -o -name 'timeout-*' \
       -o -name 'oom-*' \) | wc -l
}

summary=()
failed=0
for entry in "${TARGETS[@]}"; do
  read -r name max_len <<<"$entry"
  corpus="$FUZZ/corpus/$name"
  crashes="$FUZZ/crashes/$name"
  log="$FUZZ/logs/$name.log"
  mkdir -p "$corpus" "$crashes" "$FUZZ/logs"
  seed_dirs=("$FUZZ/seeds/$name")
  [ -d "tests/fuzz/regressions/$name" ] && seed_dirs+=("tests/fuzz/regressions/$name")
  dict=()
  [ -f "tests/fuzz/dicts/$name.dict" ] && dict=(-dict="tests/fuzz/dicts/$name.dict")
  before=$(count_artifacts "$crashes")
  echo "== fuzz $name (${SECONDS_PER_TARGET} s, -max_len=$max_len)"
  rc=0
  "$FUZZ/${name}_fuzzer" -max_total_time="$SECONDS_PER_TARGET" -max_len="$max_len" \
      -timeout=60 -rss_limit_mb=2048 -print_final_stats=1 "${dict[@]}" \
      -artifact_prefix="$crashes/" "$corpus" "${seed_dirs[@]}" >"$log" 2>&1 || rc=$?
  after=$(count_artifacts "$crashes")
  new=$((after - before))
  # A non-zero exit without a saved input (e.g. a crash while loading the
  # corpus) is still a failure.
  if [ "$rc" -ne 0 ] && [ "$new" -eq 0 ]; then new=1; fi
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  cov=$(grep -oE 'cov: [0-9]+' "$log" | tail -1 | cut -d' ' -f2 || true)
  inputs=$(find "$corpus" -type f | wc -l)
  kbytes=$(find "$corpus" -type f -printf '%s\n' | awk '{ s += $1 } END { printf "%d", s / 1024 }')
  line="fuzz: $name: ${SECONDS_PER_TARGET} s, ${execs:-0} executions, coverage ${cov:-0}, corpus $inputs inputs (${kbytes} KB), crashes $new"
  echo "$line"
  summary+=("$line")
  if [ "$new" -ne 0 ]; then
    failed=1
    echo "fuzz: $name failed (exit $rc); last lines of $log:"
    grep -E 'invariant failed|ERROR: |SUMMARY: |runtime error' "$log" | head -5 || true
    ls -t "$crashes" | head -3 | sed "s|^|  $crashes/|"
  fi
done

echo "== fuzz summary"
printf '%s\n' "${summary[@]}"
if [ "$failed" -ne 0 ]; then
  echo "fuzz: FAILED (reproduce: $FUZZ/<target>_fuzzer <crash file>)"
  exit 1
fi
echo "fuzz: ${#TARGETS[@]} targets, no crashes"
