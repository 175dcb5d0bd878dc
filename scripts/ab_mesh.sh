#!/usr/bin/env bash
# Two kestrel builds and Mitsuba 3, alternated, on one scene: whole-process wall time and
# peak RSS of each run (64 spp, 256 x 256, two threads, as scripts/big_mesh_memory.sh),
# then each one's median. Only alternated runs are comparable on a machine whose speed
# drifts.
# Usage: scripts/ab_mesh.sh SCENE.xml RUNS KESTREL_A KESTREL_B; needs `pip install mitsuba`.
set -euo pipefail
[ $# -eq 4 ] || { echo "usage: $0 SCENE.xml RUNS KESTREL_A KESTREL_B" >&2; exit 2; }
SCENE=$1 RUNS=$2 A=$3 B=$4
DIR=$(mktemp -d)
trap 'rm -rf "$DIR"' EXIT
MI='import sys, mitsuba as mi; mi.set_variant("scalar_rgb"); mi.Thread.thread().set_thread_count(2) if hasattr(mi.Thread, "set_thread_count") else None
s = mi.load_file(sys.argv[1], spp=64, res=256); mi.util.write_bitmap(sys.argv[2], mi.render(s, spp=64))'
for _ in $(seq "$RUNS"); do
    /usr/bin/time -f "A %e %M" -a -o "$DIR/t" "$A" "$SCENE" -o "$DIR/a.exr" -s 64 -D res=256 -t 2 > /dev/null 2>&1
    /usr/bin/time -f "B %e %M" -a -o "$DIR/t" "$B" "$SCENE" -o "$DIR/b.exr" -s 64 -D res=256 -t 2 > /dev/null 2>&1
    /usr/bin/time -f "Mitsuba %e %M" -a -o "$DIR/t" python3 -c "$MI" "$SCENE" "$DIR/m.exr" > /dev/null 2>&1
done
python3 - "$DIR/t" <<'PY'
import statistics, sys
runs = {}
for line in open(sys.argv[1]):
    name, secs, kb = line.split()
    runs.setdefault(name, []).append((float(secs), int(kb)))
for name, r in runs.items():
    print(f"{name}: " + " ".join(f"{s:.2f}" for s, _ in r) + f" s; median {statistics.median(s for s, _ in r):.2f} s, "
          f"peak {max(k for _, k in r) / 1024:.0f} MiB")
PY
