"""Mitsuba 3.9.1's bumpmap and normalmap, evaluated at fixed surface points, printed as
a Rust table for core/tests/bsdf.rs (`bump_and_normal_maps_match_mitsuba`).

    pip install mitsuba numpy
    python3 scripts/mitsuba_adapter_probe.py /tmp/probe

It writes the height and normal images the test writes (same formulas) to the given
folder, then prints, per case: the unperturbed shading normal, dp/du, dp/dv and the
geometric normal (world), uv, wi and wo (local to the shading frame built from dp/du as
kestrel and Mitsuba build it), and Mitsuba's eval and pdf.
"""
import sys, os
import numpy as np
import mitsuba as mi

mi.set_variant("scalar_rgb")
out = sys.argv[1]
os.makedirs(out, exist_ok=True)
W, H = 6, 5
height = np.array([[((i * 7 + j * 13) % 10) / 10 for i in range(W)] for j in range(H)], np.float32)
normals = np.array([[[0.5 + 0.3 * np.sin(i + 2 * j), 0.5 + 0.3 * np.cos(3 * i - j), 0.9] for i in range(W)] for j in range(H)], np.float32)
mi.Bitmap(np.repeat(height[:, :, None], 3, axis=2)).write(os.path.join(out, "height.exr"))
mi.Bitmap(normals).write(os.path.join(out, "normals.exr"))

def nrm(v):
    v = np.array(v, float)
    return v / np.linalg.norm(v)

nested = {
    "diffuse": {"type": "diffuse", "reflectance": 0.8},
    "aniso": {"type": "roughconductor", "alpha_u": 0.08, "alpha_v": 0.35, "distribution": "ggx"},
}
adapters = []
for name, b in nested.items():
    for opts in [{}, {"flip_invalid_normals": False, "use_shadowing_function": False}]:
        adapters.append((f"bump {name} {opts}", {"type": "bumpmap", "t": {"type": "bitmap", "filename": os.path.join(out, "height.exr"), "raw": True}, "scale": 0.25, "bsdf": b, **opts}))
        adapters.append((f"normal {name} {opts}", {"type": "normalmap", "normalmap": {"type": "bitmap", "filename": os.path.join(out, "normals.exr"), "raw": True}, "bsdf": b, **opts}))

rng = np.random.default_rng(7)
f = lambda v: "[" + ", ".join(f"{x:.7}" for x in v) + "]"
for label, d in adapters:
    bsdf = mi.load_dict(d)
    print(f"    // {label}")
    for _ in range(3):
        ns = nrm(rng.normal(size=3) + [0, 0, 2])
        ng = nrm(ns + 0.15 * rng.normal(size=3))
        dpdu, dpdv = rng.normal(size=3), rng.normal(size=3)
        s0 = nrm(dpdu - ns * np.dot(ns, dpdu))
        t0 = np.cross(ns, s0)
        si = mi.SurfaceInteraction3f()
        si.n = mi.Normal3f(*ng)
        si.sh_frame = mi.Frame3f(mi.Vector3f(*s0), mi.Vector3f(*t0), mi.Vector3f(*ns))
        si.dp_du, si.dp_dv = mi.Vector3f(*dpdu), mi.Vector3f(*dpdv)
        uv = rng.uniform(0.05, 0.95, size=2)
        si.uv = mi.Point2f(*uv)
        wi = nrm(rng.normal(size=3) + [0, 0, 1.2])
        wi[2] = abs(wi[2])
        si.wi = mi.Vector3f(*wi)
        for _ in range(2):
            wo = nrm(rng.normal(size=3) + [0, 0, 1.0])
            wo[2] = abs(wo[2])
            e = np.array(bsdf.eval(mi.BSDFContext(), si, mi.Vector3f(*wo)))[0]
            p = bsdf.pdf(mi.BSDFContext(), si, mi.Vector3f(*wo))
            print(f"    ({f(ns)}, {f(dpdu)}, {f(dpdv)}, {f(ng)}, {f(uv)}, {f(wi)}, {f(wo)}, {e:.7}, {float(p):.7}),")
