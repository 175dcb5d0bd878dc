#!/usr/bin/env bash
# Re-measure the README figures that come from single commands (the tables have
# their own scripts: converge_readme.sh, side_by_side.py, farm_*.sh, instances_memory.sh):
#  - rendering the project's Cornell box to --target-error 0.03 (rounds, spp range, time);
#  - the Sobol sampler's cost per sample against the independent one (median of 3 runs);
#  - the Sobol sampler's per-pixel variance gain at 64 spp (core/tests/estimators.rs).
# Each render runs alone on the machine's cores; figures vary a few % run to run.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q --bin kestrel
k=./target/release/kestrel
scene=data/scenes/cornell/cornell.xml
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT

echo "== --target-error 0.03 on $scene"
$k "$scene" -o "$out/adaptive.exr" --target-error 0.03 2>&1 | tail -n 2

rate() { # samples/s of one render: the closing line's "N Msamples/s"
    $k "$scene" -o "$out/r.exr" -s 64 --sampler "$1" 2>&1 | grep -o '[0-9.]* Msamples/s' | cut -d' ' -f1
}
median() { sort -g | sed -n 2p; }
echo "== cost per sample, sobol against independent ($scene, 64 spp, median of 3)"
ind=$(for _ in 1 2 3; do rate independent; done | median)
sob=$(for _ in 1 2 3; do rate sobol; done | median)
echo "independent $ind Msamples/s, sobol $sob Msamples/s: sobol costs $(python3 -c "print(f'{$ind / $sob:.2f}')")x per sample"

echo "== per-pixel variance, independent against sobol (48 x 48 Cornell box, 64 spp)"
cargo test --release -q -p kestrel-core --test estimators sobol -- --nocapture 2>/dev/null | grep "mean per-pixel variance"
