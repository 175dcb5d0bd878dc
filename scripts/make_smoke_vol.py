"""Write data/scenes/media/smoke.vol: a 16^3 single-channel density grid in Mitsuba's
binary volume format (a soft blob with a hole, values 0 to 1), for the media scene.

    python3 scripts/make_smoke_vol.py
"""
import struct, math, os

n = 16
out = os.path.join(os.path.dirname(__file__), "..", "data", "scenes", "media", "smoke.vol")
vals = []
for z in range(n):
    for y in range(n):
        for x in range(n):
            p = [(c + 0.5) / n - 0.5 for c in (x, y, z)]
            r = math.sqrt(sum(c * c for c in p))
            blob = max(0.0, 1.0 - r / 0.5)
            hole = math.exp(-((p[0] - 0.15) ** 2 + (p[2] + 0.1) ** 2) / 0.01)
            vals.append(max(0.0, blob * (1.0 - hole)) * (0.6 + 0.4 * math.sin(7 * p[1] + 3 * p[0]) ** 2))
with open(out, "wb") as f:
    f.write(b"VOL" + bytes([3]))
    f.write(struct.pack("<iiiii", 1, n, n, n, 1))
    f.write(struct.pack("<6f", 0, 0, 0, 1, 1, 1))
    f.write(struct.pack(f"<{len(vals)}f", *vals))
print(out, len(vals))
