#!/usr/bin/env bash
# Speed and memory on big meshes against Mitsuba 3 (issue 18's "Large scenes"): the
# heightfield of scripts/big_mesh.py at each size, 64 spp, 256 x 256, two threads,
# whole process both (kestrel's CLI; Mitsuba's load_file + render + write from Python,
# scalar_rgb). Prints wall time and peak RSS, and the peak over each renderer's own
# baseline (the Cornell box without the mesh, same settings) per triangle.
# Usage: scripts/big_mesh_memory.sh [TRIANGLES...] (default 1000000 10000000); needs a
# release build and `pip install mitsuba`.
set -euo pipefail
cd "$(dirname "$0")/.."
DIR=$(mktemp -d)
trap 'rm -rf "$DIR"' EXIT
MI='import sys, mitsuba as mi; mi.set_variant("scalar_rgb"); mi.Thread.thread().set_thread_count(2) if hasattr(mi.Thread, "set_thread_count") else None
s = mi.load_file(sys.argv[1], spp=64, res=256); mi.util.write_bitmap(sys.argv[2], mi.render(s, spp=64))'
measure() { # NAME COMMAND... -> "seconds kb"
    /usr/bin/time -f "%e %M" -o "$DIR/time" "$@" > /dev/null 2>&1
    cat "$DIR/time"
}
read -r kb_t kb_base < <(measure target/release/kestrel data/scenes/cornell/cornell.xml -o "$DIR/k.exr" -s 64 -D res=256 -t 2)
read -r mi_t mi_base < <(measure python3 -c "$MI" data/scenes/cornell/cornell.xml "$DIR/m.exr")
echo "baselines (Cornell box): kestrel ${kb_t} s, ${kb_base} KB; Mitsuba ${mi_t} s, ${mi_base} KB"
[ $# -gt 0 ] || set -- 1000000 10000000
for n in "$@"; do
    python3 scripts/big_mesh.py "$DIR/mesh" "$n" > /dev/null
    tris=$(python3 -c "import re,sys; h=open(sys.argv[1],'rb').read(400).decode('latin1'); print(re.search(r'element face (\d+)', h).group(1))" "$DIR/mesh/field.ply")
    read -r kt kk < <(measure target/release/kestrel "$DIR/mesh/big.xml" -o "$DIR/k.exr" -s 64 -D res=256 -t 2)
    read -r mt mk < <(measure python3 -c "$MI" "$DIR/mesh/big.xml" "$DIR/m.exr")
    python3 - "$tris" "$kt" "$kk" "$kb_base" "$mt" "$mk" "$mi_base" <<'PY'
import sys
tris, kt, kk, kb, mt, mk, mb = int(sys.argv[1]), *map(float, sys.argv[2:])
per = lambda peak, base: (peak - base) * 1024 / tris
print(f"{tris} triangles: kestrel {kt:.2f} s, peak {kk / 1024:.0f} MiB ({per(kk, kb):.0f} B/triangle); "
      f"Mitsuba {mt:.2f} s, peak {mk / 1024:.0f} MiB ({per(mk, mb):.0f} B/triangle); "
      f"speed {mt / kt:.2f}x Mitsuba's, memory per triangle {per(kk, kb) / per(mk, mb):.2f}x")
PY
    rm -rf "$DIR/mesh"
done
