#!/usr/bin/env bash
# Peak memory of single-process renders of large images (the Cornell box, direct light,
# 1 spp, two threads): `kestrel` keeps at most two bands of exact sums (render::Banded)
# and writes the EXR as it renders. Prints wall time and peak RSS per size.
# Usage: [FORMAT=png] [ADAPTIVE="--time-budget 60"] scripts/big_image_memory.sh [SIZES...]
# (default 4096 16384); needs a release build and ~3.2 GB of disk per 16k image (EXR; a
# PNG is written band by band too). ADAPTIVE replaces "-s 1", making adaptive renders:
# sums above 1 GiB are then kept in a file beside the output (30 GB at 16k x 16k).
set -euo pipefail
cd "$(dirname "$0")/.."
DIR=$(mktemp -d)
trap 'rm -rf "$DIR"' EXIT
for res in "${@:-4096 16384}"; do
    for r in $res; do
        /usr/bin/time -f "$r x $r: %e s wall, peak %M KB" target/release/kestrel data/scenes/cornell/cornell.xml \
            -o "$DIR/out.${FORMAT:-exr}" -i direct ${ADAPTIVE:--s 1} -D res="$r" -t 2 2>&1 | grep -v WARN | tail -2
        rm -f "$DIR/out.${FORMAT:-exr}"
    done
done
