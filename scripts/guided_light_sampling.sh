#!/usr/bin/env bash
# guided's one light sample per vertex (picked by each light's reach there, the
# default) against path's rule in guided (light_sampling="each") and against path:
# time and error (scripts/compare_variants.py) on the room with lights of several
# kinds and on the shared veach-bidir, 128 x 128, 2 threads, three seeds each.
# References: a Mitsuba 3 render of the room (made here once, 4 x 1024 spp, with
# ../shared/tools/mitsuba_reference.py; `pip install mitsuba numpy OpenEXR`) and the
# committed docs/converge/guided_veach_bidir_reference.exr.
set -euo pipefail
cd "$(dirname "$0")/.."
SPP=${SPP:-256}
cargo build --release -q -p kestrel-cli
work=$(mktemp -d)
room_each=data/scenes/lights/.each.$$.xml
trap 'rm -rf "$work" "$room_each"' EXIT
each() { # scene $1 with light_sampling="each" in its integrator, written to $2 (beside its files)
    sed -E 's|(<integrator type="[^"]*">)|\1<string name="light_sampling" value="each"/>|' "$1" > "$2"
}

room=data/scenes/lights/several_kinds.xml
ref=${ROOM_REFERENCE:-$work/several_kinds_ref.exr}
[ -f "$ref" ] || python3 ../shared/tools/mitsuba_reference.py "$room" -o "$ref" --spp 1024 --runs 4 -D res=128 >/dev/null
each "$room" "$room_each"
echo "== $room, $SPP spp"
python3 scripts/compare_variants.py "$ref" "$SPP" "-D res=128 -D max_depth=8" \
    "path:$room:path" "guided-one:$room:guided" "guided-each:$room_each:guided"

vb=../shared/scenes/veach-bidir/scene.xml
if [ -f "$vb" ]; then
    # The shared folder may be read-only: the copy goes beside a link to its models.
    mkdir -p "$work/vb" && ln -s "$(cd "$(dirname "$vb")" && pwd)/models" "$work/vb/models"
    vb_each=$work/vb/each.xml
    each "$vb" "$vb_each"
    echo "== veach-bidir, $SPP spp"
    python3 scripts/compare_variants.py docs/converge/guided_veach_bidir_reference.exr "$SPP" \
        "-D resx=128 -D resy=128 -D max_depth=7 -D integrator=path" \
        "path:$vb:path" "guided-one:$vb:guided" "guided-each:$vb_each:guided"
fi
