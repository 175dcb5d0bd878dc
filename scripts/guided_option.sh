#!/usr/bin/env bash
# One of guided's options against guided's defaults and against path: time and error
# (scripts/compare_variants.py), 128 x 128, 2 threads, three seeds each, on the
# project's room lit through a gap, the shared veach-bidir and the room with lights of
# several kinds.
#
#   scripts/guided_option.sh TYPE NAME VALUE    e.g.  string light_sampling each
#                                                     boolean splitting false
#
# The option goes into a copy of each scene's <integrator> as <TYPE name=NAME value=VALUE/>.
# References: the committed docs/converge/guided_gap_reference.exr and
# guided_veach_bidir_reference.exr, and a Mitsuba 3 render of the room (made here once,
# 4 x 1024 spp, with ../shared/tools/mitsuba_reference.py, or ROOM_REFERENCE=FILE;
# `pip install mitsuba numpy OpenEXR`). SPP (default 256) sets the samples per pixel.
set -euo pipefail
cd "$(dirname "$0")/.."
[ $# -eq 3 ] || { sed -n '2,10p' "$0"; exit 2; }
type=$1 name=$2 value=$3
label="guided-$name=$value"
SPP=${SPP:-256}
cargo build --release -q -p kestrel-cli
work=$(mktemp -d)
gap_with=data/scenes/guiding/.option.$$.xml
room_with=data/scenes/lights/.option.$$.xml
trap 'rm -rf "$work" "$gap_with" "$room_with"' EXIT
with() { # scene $1 with the option in its integrator, written to $2 (beside its files)
    sed -E -e 's|<integrator type="([^"]*)"/>|<integrator type="\1"></integrator>|' \
        -e "s|(<integrator type=\"[^\"]*\">)|\\1<$type name=\"$name\" value=\"$value\"/>|" "$1" > "$2"
    grep -q "name=\"$name\"" "$2"
}

gap=data/scenes/guiding/gap.xml
with "$gap" "$gap_with"
echo "== $gap, $SPP spp"
python3 scripts/compare_variants.py docs/converge/guided_gap_reference.exr "$SPP" "-D res=128" \
    "path:$gap:path" "guided:$gap:guided" "$label:$gap_with:guided"

vb=../shared/scenes/veach-bidir/scene.xml
if [ -f "$vb" ]; then
    # The shared folder may be read-only: the copy goes beside a link to its models.
    mkdir -p "$work/vb" && ln -s "$(cd "$(dirname "$vb")" && pwd)/models" "$work/vb/models"
    vb_with=$work/vb/option.xml
    with "$vb" "$vb_with"
    echo "== veach-bidir, $SPP spp"
    python3 scripts/compare_variants.py docs/converge/guided_veach_bidir_reference.exr "$SPP" \
        "-D resx=128 -D resy=128 -D max_depth=7 -D integrator=path" \
        "path:$vb:path" "guided:$vb:guided" "$label:$vb_with:guided"
fi

room=data/scenes/lights/several_kinds.xml
ref=${ROOM_REFERENCE:-$work/several_kinds_ref.exr}
[ -f "$ref" ] || python3 ../shared/tools/mitsuba_reference.py "$room" -o "$ref" --spp 1024 --runs 4 -D res=128 >/dev/null
with "$room" "$room_with"
echo "== $room, $SPP spp"
python3 scripts/compare_variants.py "$ref" "$SPP" "-D res=128 -D max_depth=8" \
    "path:$room:path" "guided:$room:guided" "$label:$room_with:guided"
