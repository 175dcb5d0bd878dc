#!/usr/bin/env bash
# Re-measure the README's guiding tables and plots (docs/converge/guided_*): `path`
# against `guided`, both samplers, 1..1024 spp (1..256 on the Cornell box), 128 x 128,
# against a reference that
# `guided` renders itself at 2048 spp (its own noise, known from its moments, is taken
# off every figure). Three scenes: the project's room lit through a gap (hard indirect
# light), the shared veach-bidir (a lamp behind glass in a metal shade) and the
# project's Cornell box (easy light, where guiding has little to find).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --bin kestrel
out=docs/converge
mkdir -p "$out"
run() {
    local name=$1 spp=$2 scene=$3
    shift 3
    ./target/release/kestrel converge "$scene" -o "$out/guided_$name" --integrators guided,path \
        --samplers independent,sobol --spp "$spp" --reference-spp 2048 "$@"
}
long=1,2,4,8,16,32,64,128,256,512,1024
run gap "$long" data/scenes/guiding/gap.xml -D res=128
run veach_bidir "$long" ../shared/scenes/veach-bidir/scene.xml -D integrator=path -D resx=128 -D resy=128
run cornell 1,2,4,8,16,32,64,128,256 data/scenes/cornell/cornell.xml -D res=128
