#!/usr/bin/env bash
# Peak memory of the farm on a huge image: a coordinator and 2 one-thread workers render
# the Cornell box at RES x RES, 1 spp, direct lighting; prints each process's peak
# resident memory (VmHWM) and the disk the partials took. Needs ~RES^2 x 115 bytes of
# free disk for the partials (31 GB at 16384).
# Usage: [ADAPTIVE="--time-budget 60"] scripts/farm_memory.sh [RES] [TILE]
# ADAPTIVE replaces "-s 1 --tile TILE --spp-per-unit 1": an adaptive job (32-pixel tiles),
# whose sums above the coordinator's --max-adaptive-sums-bytes (1 GiB) stay on disk.
set -euo pipefail
cd "$(dirname "$0")/.."
res=${1:-16384}
tile=${2:-128}
cargo build --release --workspace -q
bin=target/release
dir=$(mktemp -d "${TMPDIR:-/tmp}/kestrel-mem.XXXXXX")
trap 'kill $(jobs -p) 2>/dev/null || true; rm -rf "$dir"' EXIT
export KESTREL_TOKEN=farm-memory-test-token
$bin/kestrel-coord serve --listen 127.0.0.1:0 --data-dir "$dir/coord" > "$dir/coord.out" 2> "$dir/coord.err" &
coord=$!
for _ in $(seq 100); do grep -q listening "$dir/coord.out" && break; sleep 0.05; done
url="http://$(awk '/listening on/ {print $3}' "$dir/coord.out")"
workers=()
for w in 1 2; do
    $bin/kestrel-worker --coordinator "$url" --threads 1 --name "w$w" --cache-dir "$dir/w$w" 2> "$dir/w$w.err" &
    workers+=($!)
done
base=$(df --output=used -B1 "$dir" | tail -1)
( while sleep 1; do df --output=used -B1 "$dir" | tail -1; done > "$dir/disk.log" ) &
t0=$(date +%s.%N)
$bin/kestrel-coord submit data/scenes/cornell/cornell.xml -o "$dir/out.exr" -D res="$res" -i direct \
    ${ADAPTIVE:--s 1 --tile $tile --spp-per-unit 1} --coordinator "$url" 2>&1 | tail -1
t1=$(date +%s.%N)
hwm() { awk '/VmHWM/ {printf "%.0f MiB", $2 / 1024}' "/proc/$1/status"; }
echo "${res}x${res}, tiles of $tile: $(echo "$t1 - $t0" | bc) s"
echo "coordinator peak: $(hwm $coord)"
for p in "${workers[@]}"; do echo "worker peak: $(hwm "$p")"; done
echo "disk used at most (partials, scene cache, result): $(sort -n "$dir/disk.log" | tail -1 | awk -v b="$base" '{printf "%.2f GB", ($1 - b) / 1e9}')"
echo "result: $(stat -c %s "$dir/out.exr" | awk '{printf "%.2f GB", $1 / 1e9}')"
