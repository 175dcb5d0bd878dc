#!/usr/bin/env bash
# guided's splitting (its `splitting` parameter, off by default) against guided without
# it and against path: time and error (scripts/compare_variants.py), 128 x 128,
# 2 threads, three seeds each, on the project's room lit through a gap, the shared
# veach-bidir and the room with lights of several kinds.
# References: the committed docs/converge/guided_gap_reference.exr and
# guided_veach_bidir_reference.exr, and a Mitsuba 3 render of the room (made here once,
# 4 x 1024 spp, with ../shared/tools/mitsuba_reference.py, or ROOM_REFERENCE=FILE;
# `pip install mitsuba numpy OpenEXR`).
set -euo pipefail
cd "$(dirname "$0")/.."
SPP=${SPP:-256}
cargo build --release -q -p kestrel-cli
work=$(mktemp -d)
gap_on=data/scenes/guiding/.split.$$.xml
room_on=data/scenes/lights/.split.$$.xml
trap 'rm -rf "$work" "$gap_on" "$room_on"' EXIT
on() { # scene $1 with splitting="true" in its integrator, written to $2 (beside its files)
    sed -E -e 's|<integrator type="([^"]*)"/>|<integrator type="\1"></integrator>|' \
        -e 's|(<integrator type="[^"]*">)|\1<boolean name="splitting" value="true"/>|' "$1" > "$2"
    grep -q 'name="splitting"' "$2"
}

gap=data/scenes/guiding/gap.xml
on "$gap" "$gap_on"
echo "== $gap, $SPP spp"
python3 scripts/compare_variants.py docs/converge/guided_gap_reference.exr "$SPP" "-D res=128" \
    "path:$gap:path" "guided-split:$gap_on:guided" "guided-nosplit:$gap:guided"

vb=../shared/scenes/veach-bidir/scene.xml
if [ -f "$vb" ]; then
    # The shared folder may be read-only: the copy goes beside a link to its models.
    mkdir -p "$work/vb" && ln -s "$(cd "$(dirname "$vb")" && pwd)/models" "$work/vb/models"
    vb_on=$work/vb/split.xml
    on "$vb" "$vb_on"
    echo "== veach-bidir, $SPP spp"
    python3 scripts/compare_variants.py docs/converge/guided_veach_bidir_reference.exr "$SPP" \
        "-D resx=128 -D resy=128 -D max_depth=7 -D integrator=path" \
        "path:$vb:path" "guided-split:$vb_on:guided" "guided-nosplit:$vb:guided"
fi

room=data/scenes/lights/several_kinds.xml
ref=${ROOM_REFERENCE:-$work/several_kinds_ref.exr}
[ -f "$ref" ] || python3 ../shared/tools/mitsuba_reference.py "$room" -o "$ref" --spp 1024 --runs 4 -D res=128 >/dev/null
on "$room" "$room_on"
echo "== $room, $SPP spp"
python3 scripts/compare_variants.py "$ref" "$SPP" "-D res=128 -D max_depth=8" \
    "path:$room:path" "guided-split:$room_on:guided" "guided-nosplit:$room:guided"
