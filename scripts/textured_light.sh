#!/usr/bin/env bash
# Error against time of `path` on a panel light showing a sky with a small bright sun
# (data/scenes/lights/sky_panel.xml), with the textured light sampled by its radiance
# times area (this tree) and by area (BASE, default the commit before that sampling
# landed, built in a temporary worktree). Both against one reference (8192 spp, this
# tree); writes docs/converge/textured_light_{radiance,area}.{md,csv,png}.
set -euo pipefail
cd "$(dirname "$0")/.."
base=${1:-269b7a8}
cargo build --release --bin kestrel
out=docs/converge
mkdir -p "$out"
scene=data/scenes/lights/sky_panel.xml
tmp=$(mktemp -d)
trap 'git worktree remove --force "$tmp/base" 2>/dev/null || true; rm -rf "$tmp"' EXIT
git worktree add -q "$tmp/base" "$base"
(cd "$tmp/base" && CARGO_TARGET_DIR="$tmp/target" cargo build --release --bin kestrel)
./target/release/kestrel "$scene" -o "$tmp/reference.exr" -s 8192
spp=4,16,64,256,1024
./target/release/kestrel converge "$scene" -o "$out/textured_light_radiance" --integrators path \
    --spp "$spp" --reference "$tmp/reference.exr" --targets 1e-2,3e-3
"$tmp/target/release/kestrel" converge "$scene" -o "$out/textured_light_area" --integrators path \
    --spp "$spp" --reference "$tmp/reference.exr" --targets 1e-2,3e-3
cat "$out/textured_light_radiance.md" "$out/textured_light_area.md"
