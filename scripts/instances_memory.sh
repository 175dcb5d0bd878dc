#!/usr/bin/env bash
# Peak memory of a scene with N instances of one shape group against the same scene
# with one instance, to show that instancing stores geometry once:
#   scripts/instances_memory.sh [INSTANCES] [TRIANGLES]   (defaults 10000 and 100000)
# Each scene renders in its own process (64 x 64, 1 spp); the figure is the process's
# peak resident set from /usr/bin/time.
set -euo pipefail
cd "$(dirname "$0")/.."
n=${1:-10000}
tris=${2:-100000}
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
python3 scripts/big_mesh.py "$dir" "$tris" >/dev/null
cargo build --release -q --bin kestrel
scene() {
    local count=$1 side
    side=$(python3 -c "import math; print(math.ceil(math.sqrt($count)))")
    {
        echo '<scene version="3.0.0"><sensor type="perspective"><float name="fov" value="60"/>'
        echo '<transform name="to_world"><lookat origin="0, 80, 120" target="0, 0, 0" up="0, 1, 0"/></transform>'
        echo '<film type="hdrfilm"><integer name="width" value="64"/><integer name="height" value="64"/></film></sensor>'
        echo '<shape type="shapegroup" id="g"><shape type="ply"><string name="filename" value="field.ply"/></shape></shape>'
        python3 -c "
for i in range($count):
    x, z = (i % $side - $side / 2) * 2.2, (i // $side - $side / 2) * 2.2
    print(f'<shape type=\"instance\"><ref id=\"g\"/><transform name=\"to_world\"><rotate y=\"1\" angle=\"{i * 37 % 360}\"/><translate x=\"{x}\" z=\"{z}\"/></transform></shape>')
"
        echo '<emitter type="constant"/></scene>'
    } >"$dir/s$count.xml"
}
for count in 1 "$n"; do
    scene "$count"
    /usr/bin/time -f "%M" -o "$dir/rss" ./target/release/kestrel "$dir/s$count.xml" -o "$dir/out.exr" -s 1 -t 2 2>/dev/null >/dev/null
    echo "$count instances of $tris triangles: peak $(( $(cat "$dir/rss") / 1024 )) MiB"
done
