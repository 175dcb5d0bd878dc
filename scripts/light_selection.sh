#!/usr/bin/env bash
# Error against time of `path` picking area lights by power (kestrel's default) and
# uniformly (as Mitsuba), on one bright light among eighteen dim ones. Both measured
# against one reference (8192 spp, power); writes docs/converge/light_selection_*.{md,csv,png}.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --bin kestrel
out=docs/converge
mkdir -p "$out"
scene=data/scenes/lights/one_bright_many_dim.xml
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
sed 's|<integer name="max_depth" value="5"/>|<integer name="max_depth" value="5"/><string name="light_selection" value="uniform"/>|' \
    "$scene" > "$tmp/uniform.xml"
./target/release/kestrel "$scene" -o "$tmp/reference.exr" -s 8192
spp=4,16,64,256,1024
./target/release/kestrel converge "$scene" -o "$out/light_selection_power" --integrators path \
    --spp "$spp" --reference "$tmp/reference.exr" --targets 1e-2,3e-3 "$@"
./target/release/kestrel converge "$tmp/uniform.xml" -o "$out/light_selection_uniform" --integrators path \
    --spp "$spp" --reference "$tmp/reference.exr" --targets 1e-2,3e-3 "$@"
cat "$out/light_selection_power.md" "$out/light_selection_uniform.md"
