#!/usr/bin/env bash
# Farm overhead: wall time of a coordinator + 2 one-thread worker processes against
# `kestrel -t 2`, same scene, spp and seed (the images are bit-identical).
# Usage: scripts/farm_overhead.sh [SCENE] [SPP] [RUNS]
set -euo pipefail
cd "$(dirname "$0")/.."
scene=${1:-data/scenes/cornell/cornell.xml}
spp=${2:-256}
runs=${3:-2}
cargo build --release --workspace -q
bin=target/release
dir=$(mktemp -d)
trap 'kill $(jobs -p) 2>/dev/null || true; rm -rf "$dir"' EXIT
export KESTREL_TOKEN=overhead-test-token
$bin/kestrel-coord serve --listen 127.0.0.1:0 --data-dir "$dir/coord" > "$dir/coord.out" 2> "$dir/coord.err" &
for _ in $(seq 100); do grep -q listening "$dir/coord.out" && break; sleep 0.05; done
url="http://$(awk '/listening on/ {print $3}' "$dir/coord.out")"
for w in 1 2; do
    $bin/kestrel-worker --coordinator "$url" --threads 1 --name "w$w" --cache-dir "$dir/w$w" 2> "$dir/w$w.err" &
done
sleep 1
# Alternating runs; this machine's speed wanders, so the summary compares the fastest
# run of each (the least disturbed), next to the median ratio of the pairs.
singles=(); farms=(); ratios=()
for r in $(seq "$runs"); do
    t0=$(date +%s.%N)
    $bin/kestrel "$scene" -o "$dir/single.exr" -s "$spp" -t 2 > /dev/null
    t1=$(date +%s.%N)
    $bin/kestrel-coord submit "$scene" -o "$dir/farm.exr" -s "$spp" --coordinator "$url" > /dev/null 2>&1
    t2=$(date +%s.%N)
    s=$(echo "$t1 - $t0" | bc); f=$(echo "$t2 - $t1" | bc)
    singles+=("$s"); farms+=("$f"); ratios+=("$(echo "scale=4; $f / $s" | bc)")
    echo "run $r: single $s s, farm $f s, ratio ${ratios[-1]}"
done
min() { printf '%s\n' "$@" | sort -g | head -1; }
median() { printf '%s\n' "$@" | sort -g | awk '{a[NR]=$1} END {print (NR%2 ? a[(NR+1)/2] : (a[NR/2]+a[NR/2+1])/2)}'; }
ms=$(min "${singles[@]}"); mf=$(min "${farms[@]}")
echo "fastest: single $ms s, farm $mf s, ratio $(echo "scale=3; $mf / $ms" | bc); median pair ratio $(median "${ratios[@]}")"
