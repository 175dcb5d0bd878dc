#!/usr/bin/env bash
# Re-measure the README's speed-against-accuracy tables and plots (docs/converge/).
# Every integrator with both samplers, 1..1024 spp, against a self-rendered reference
# at 4096 spp. veach_mi runs with max_depth 2, so that all three integrators estimate
# the same image (direct lighting only) and differ only in noise.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --bin kestrel
out=docs/converge
mkdir -p "$out"
spp=1,2,4,8,16,32,64,128,256,512,1024
./target/release/kestrel converge data/scenes/veach_mi/mi.xml -o "$out/veach_mi" -D max_depth=2 \
    --samplers independent,sobol --spp "$spp" --reference-spp 4096 \
    --region plate_rough --region plate_glossy --region plate_shiny --region plate_mirrorlike "$@"
./target/release/kestrel converge data/scenes/cornell/cornell.xml -o "$out/cornell" \
    --samplers independent,sobol --spp "$spp" --reference-spp 4096 "$@"
