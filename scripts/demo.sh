#!/usr/bin/env bash
# The README demo, for real: start mendd on loopback, replay the bundled
# recording with simulated occlusions at real time, record the repaired stream,
# print its accuracy against the original and the latency summary, stop mendd.
#
#   bash scripts/demo.sh [BUILD_DIR] [PROTOCOL] [LOOKAHEAD_MS]
#
# BUILD_DIR defaults to ./build (as built by the README's build command),
# PROTOCOL to long (short, long, burst, edge, flicker), LOOKAHEAD_MS to 100.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${1:-build}
PROTOCOL=${2:-long}
LOOKAHEAD_MS=${3:-100}
MENDD="$BUILD/server/mendd"
MEND="$BUILD/client/mend"
for bin in "$MENDD" "$MEND"; do
  [ -x "$bin" ] || { echo "demo: $bin not found; build first (cmake --build $BUILD)" >&2; exit 1; }
done
OUT=$(mktemp -d /tmp/mend-demo.XXXXXX)
trap 'kill "$DAEMON" 2>/dev/null || true; wait "$DAEMON" 2>/dev/null || true' EXIT

echo "== mendd on loopback (lookahead $LOOKAHEAD_MS ms)"
"$MENDD" --ingest tcp://127.0.0.1:* --publish tcp://127.0.0.1:* --control tcp://127.0.0.1:* \
         --lookahead-ms "$LOOKAHEAD_MS" --ready-file "$OUT/ready" 2> "$OUT/mendd.log" &
DAEMON=$!
for _ in $(seq 100); do [ -f "$OUT/ready" ] && break; sleep 0.1; done
[ -f "$OUT/ready" ] || { cat "$OUT/mendd.log" >&2; exit 1; }
INGEST=$(sed -n 's/^ingest=//p' "$OUT/ready")
PUBLISH=$(sed -n 's/^publish=//p' "$OUT/ready")
CONTROL=$(sed -n 's/^control=//p' "$OUT/ready")
echo "   ingest $INGEST, publish $PUBLISH, control $CONTROL"

echo "== record the repaired stream (in the background)"
"$MEND" record --from "$PUBLISH" --stream demo --out "$OUT/repaired.c3d" --states "$OUT/states.csv" \
        --truth data/85_02.c3d --timeout-ms 60000 > "$OUT/record.txt" &
RECORD=$!
sleep 3  # let the subscription reach mendd (a SUB socket cannot tell when it has)

echo "== replay data/85_02.c3d at real time with '$PROTOCOL' occlusions"
"$MEND" replay data/85_02.c3d --to "$INGEST" --stream demo --speed 1 --occlude "$PROTOCOL" --seed 1
wait "$RECORD"

echo "== the repaired stream"
cat "$OUT/record.txt"
echo "== mendd's statistics"
"$MEND" status --control "$CONTROL"

echo "== stop mendd (SIGTERM drains and exits 0)"
kill -TERM "$DAEMON"
wait "$DAEMON"
trap - EXIT
echo "files: $OUT/repaired.c3d $OUT/states.csv"
