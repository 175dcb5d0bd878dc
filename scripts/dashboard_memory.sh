#!/usr/bin/env bash
# Coordinator peak memory for a 16k x 16k job with the dashboard open: a coordinator
# with --http, two workers, one job (Cornell box, direct light, 1 spp), and a viewer
# fetching the job's preview every second. Prints the coordinator's peak RSS (VmHWM).
# Usage: scripts/dashboard_memory.sh [RES] (default 16384); needs a release build.
set -euo pipefail
cd "$(dirname "$0")/.."
RES=${1:-16384}
BIN=target/release
DIR=$(mktemp -d)
trap 'kill $(jobs -p) 2>/dev/null || true; rm -rf "$DIR"' EXIT
export KESTREL_TOKEN=dashboard-memory-token-0123456789
export KESTREL_LOG=warn
"$BIN/kestrel-coord" serve --listen 127.0.0.1:0 --http 127.0.0.1:0 --data-dir "$DIR/coord" > "$DIR/out" &
COORD=$!
while [ "$(wc -l < "$DIR/out")" -lt 2 ]; do sleep 0.1; done
URL=http://$(sed -n 's/^listening on //p' "$DIR/out")
DASH=$(sed -n 's/^dashboard at //p' "$DIR/out")
BASE=${DASH%%/\?*}
for i in 1 2; do "$BIN/kestrel-worker" --coordinator "$URL" --threads 1 --cache-dir "$DIR/w$i" & done
JOB=$("$BIN/kestrel-coord" submit data/scenes/cornell/cornell.xml -i direct -s 1 -D res="$RES" \
    --tile 256 --spp-per-unit 1 --coordinator "$URL")
COOKIE=$(curl -s -o /dev/null -D - "$DASH" | sed -n 's/^set-cookie: \([^;]*\).*/\1/p')
T0=$(date +%s)
until "$BIN/kestrel-coord" status "$JOB" --coordinator "$URL" | grep -q " done "; do
    curl -s -o "$DIR/preview.png" -H "Cookie: $COOKIE" "$BASE/api/jobs/$JOB/preview.png" || true
    sleep 1
done
T1=$(date +%s)
curl -s -o "$DIR/preview.png" -H "Cookie: $COOKIE" "$BASE/api/jobs/$JOB/preview.png"
echo "job ${RES}x${RES} done in $((T1 - T0)) s; preview $(file -b "$DIR/preview.png" | cut -d, -f2)"
grep VmHWM "/proc/$COORD/status"
