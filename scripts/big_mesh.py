#!/usr/bin/env python3
"""Write a scene with one wavy heightfield mesh of about N triangles (binary PLY) inside
the project's Cornell box, for the memory and load-time figures of kestrel-bench.

    python3 scripts/big_mesh.py OUT_DIR [TRIANGLES]   (default 1,000,000)
"""
import math
import struct
import sys
from pathlib import Path

out = Path(sys.argv[1])
tris = int(sys.argv[2]) if len(sys.argv) > 2 else 1_000_000
n = max(1, int(math.sqrt(tris / 2)))
out.mkdir(parents=True, exist_ok=True)
with open(out / "field.ply", "wb") as f:
    f.write(
        (
            "ply\nformat binary_little_endian 1.0\n"
            f"element vertex {(n + 1) ** 2}\nproperty float x\nproperty float y\nproperty float z\n"
            f"element face {2 * n * n}\nproperty list uchar int vertex_indices\nend_header\n"
        ).encode()
    )
    row = []
    for j in range(n + 1):
        for i in range(n + 1):
            x, z = i / n * 2 - 1, j / n * 2 - 1
            y = 0.05 * math.sin(9 * x) * math.cos(7 * z)
            row.append(struct.pack("<3f", x, y, z))
    f.write(b"".join(row))
    faces = []
    for j in range(n):
        for i in range(n):
            a = j * (n + 1) + i
            b, c, d = a + 1, a + n + 1, a + n + 2
            faces.append(struct.pack("<B3i", 3, a, c, b))
            faces.append(struct.pack("<B3i", 3, b, c, d))
    f.write(b"".join(faces))
cornell = (Path(__file__).resolve().parent.parent / "data/scenes/cornell/cornell.xml").read_text()
field = """
    <shape type="ply">
        <string name="filename" value="field.ply"/>
        <transform name="to_world"><scale value="0.8"/><translate y="0.15"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.6, 0.6, 0.7"/></bsdf>
    </shape>
</scene>"""
(out / "big.xml").write_text(cornell.replace("</scene>", field))
print(f"{out / 'big.xml'}: {2 * n * n} triangles")
