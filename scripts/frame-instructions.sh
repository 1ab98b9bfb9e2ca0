#!/usr/bin/env bash
# The instructions each frame's Push executes (callgrind), as quantiles over
# the frames of one replay: a machine-independent measure of the per-frame
# path for comparing builds (see tests/benchmarks/frame_instructions.cc).
#
#   bash scripts/frame-instructions.sh BUILD RECORDING PROTOCOL [WINDOW [LOOKAHEAD]]
#
# e.g. bash scripts/frame-instructions.sh build data/85_02.c3d flicker
# Needs valgrind (Debian package valgrind), which scripts/install-deps.sh does
# not install: the tests do not need it.
set -euo pipefail
if [ $# -lt 3 ]; then
  echo "usage: $0 BUILD RECORDING PROTOCOL [WINDOW [LOOKAHEAD]]" >&2
  exit 2
fi
build=$1
shift
bin="$build/tests/benchmarks/frame_instructions"
if ! command -v valgrind > /dev/null; then
  echo "frame-instructions: valgrind not found (apt-get install valgrind)" >&2
  exit 1
fi
if [ ! -x "$bin" ]; then
  echo "frame-instructions: $bin not built (needs valgrind/callgrind.h when configuring)" >&2
  exit 1
fi
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
valgrind --tool=callgrind --collect-atstart=no --callgrind-out-file="$dir/cg.%p" "$bin" "$@" 2> "$dir/valgrind.log"
# One dump per counted frame: its "part" number and its instruction total
# (the dump at exit, with collection off, counts none and is left out).
for f in "$dir"/cg.*; do
  awk '/^part:/ { p = $2 } /^(summary|totals):/ { t = $2 } END { if (p != "" && t > 0) print p, t }' "$f"
done | sort -k2,2n | awk -v what="$*" '
  { v[NR] = $2; sum += $2 }
  END {
    n = NR
    if (n == 0) { print "frame-instructions: no frames counted" > "/dev/stderr"; exit 1 }
    split("p50 0.5 p90 0.9 p95 0.95 p99 0.99", a, " ")
    line = sprintf("%s: %d frames, instructions per frame:", what, n)
    for (i = 1; i < 8; i += 2) {
      k = int(n * a[i + 1]) + 1
      if (k > n) k = n
      line = line sprintf(" %s %.1fk", a[i], v[k] / 1000)
    }
    printf "%s max %.1fk, sum %.2fM\n", line, v[n] / 1000, sum / 1e6
  }'
