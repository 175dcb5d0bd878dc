#!/usr/bin/env bash
# Where a render's time goes: a perf profile of the path tracer on a scene (default
# the shared Cornell box, 128 x 128, 32 spp), functions by their own share of samples.
#   scripts/profile.sh [SCENE] [kestrel args...]      (needs Debian's linux-perf)
set -euo pipefail
cd "$(dirname "$0")/.."
scene=${1:-../shared/scenes/cornell-box/scene.xml}
shift || true
args=("$@")
[ ${#args[@]} -gt 0 ] || args=(-D integrator=path -D resx=128 -D resy=128 -s 32)
cargo build --release -q --bin kestrel
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
perf record -q -g -o "$out/perf.data" ./target/release/kestrel "$scene" "${args[@]}" -o "$out/p.exr" >/dev/null 2>&1
perf report -i "$out/perf.data" --no-children --sort symbol --stdio 2>/dev/null |
    grep -E '^ +[0-9]' | head -n 15 | sed -E 's/ +- +- *$//; s/ {2,}/ /g'
