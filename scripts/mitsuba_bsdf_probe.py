"""Mitsuba 3.9.1's `principled`, `principledthin`, `pplastic`, blends of delta lobes and
conductors with textured eta and k,
evaluated, with their pdf, and sampled at fixed directions and random numbers, written as the table that
core/tests/bsdf.rs (`bsdfs_match_mitsuba_point_by_point`) reads.

    pip install mitsuba numpy
    python3 scripts/mitsuba_bsdf_probe.py > core/tests/data/bsdf_probe.txt

Per BSDF a line `bsdf XML`, then `eval wi wo rgb pdf` rows (wi, wo local to the shading
frame; both sides and transmission) and `sample wi u1 u2x u2y wo weight_rgb pdf` rows
(wo 0 0 0 when Mitsuba's sample fails). The surface's uv is (0.3, 0.6), as the test's.
"""
import numpy as np
import mitsuba as mi

mi.set_variant("scalar_rgb")

P = "principled"
T = "principledthin"
PP = "pplastic"
B = "blendbsdf"
cases = [
    (P, ""),
    (P, '<rgb name="base_color" value="0.8, 0.3, 0.1"/><float name="roughness" value="0.3"/><float name="metallic" value="0.6"/><float name="spec_tint" value="0.4"/><float name="specular" value="0.7"/>'),
    (P, '<rgb name="base_color" value="0.2, 0.5, 0.9"/><float name="roughness" value="0.25"/><float name="anisotropic" value="0.7"/><float name="sheen" value="0.8"/><float name="sheen_tint" value="0.5"/><float name="flatness" value="0.6"/>'),
    (P, '<rgb name="base_color" value="0.9, 0.8, 0.6"/><float name="roughness" value="0.35"/><float name="spec_trans" value="0.7"/><float name="eta" value="1.45"/><float name="metallic" value="0.1"/>'),
    (P, '<rgb name="base_color" value="0.6, 0.1, 0.1"/><float name="roughness" value="0.6"/><float name="clearcoat" value="0.9"/><float name="clearcoat_gloss" value="0.7"/><float name="clearcoat_sampling_rate" value="2"/><float name="spec_trans" value="0.2"/>'),
    (P, '<texture type="checkerboard" name="roughness"><float name="color0" value="0.15"/><float name="color1" value="0.7"/></texture><float name="metallic" value="1"/><rgb name="base_color" value="0.95, 0.64, 0.54"/>'),
    (T, ""),
    (T, '<rgb name="base_color" value="0.3, 0.7, 0.2"/><float name="roughness" value="0.4"/><float name="spec_trans" value="0.5"/><float name="eta" value="1.3"/><float name="diff_trans" value="0.8"/><float name="spec_tint" value="0.5"/>'),
    (T, '<rgb name="base_color" value="0.7, 0.6, 0.5"/><float name="roughness" value="0.2"/><float name="anisotropic" value="0.5"/><float name="spec_trans" value="0.3"/><float name="sheen" value="0.6"/><float name="sheen_tint" value="0.3"/><float name="flatness" value="0.4"/><float name="diff_trans" value="1.5"/>'),
    (PP, ""),
    (PP, '<rgb name="diffuse_reflectance" value="0.05, 0.03, 0.1"/><float name="alpha" value="0.06"/><string name="distribution" value="ggx"/>'),
    (PP, '<rgb name="diffuse_reflectance" value="0.7, 0.4, 0.2"/><rgb name="specular_reflectance" value="0.8, 0.9, 1"/><float name="alpha_u" value="0.05"/><float name="alpha_v" value="0.3"/><float name="int_ior" value="1.8"/>'),
    (B, '<float name="weight" value="0.3"/><bsdf type="diffuse"/><bsdf type="conductor"><string name="material" value="Au"/></bsdf>'),
    (B, '<float name="weight" value="0.6"/><bsdf type="roughconductor"><float name="alpha" value="0.2"/></bsdf><bsdf type="dielectric"/>'),
    (B, '<texture type="checkerboard" name="weight"><float name="color0" value="0.2"/><float name="color1" value="0.7"/></texture><bsdf type="plastic"/><bsdf type="thindielectric"/>'),
    (B, '<float name="weight" value="0.5"/><bsdf type="blendbsdf"><float name="weight" value="0.4"/><bsdf type="conductor"/><bsdf type="diffuse"/></bsdf><bsdf type="roughplastic"/>'),
    ("conductor", '<texture type="checkerboard" name="eta"><rgb name="color0" value="0.2, 0.9, 1.0"/><rgb name="color1" value="0.5"/></texture><rgb name="k" value="3.9, 2.4, 2.1"/>'),
    ("roughconductor", '<float name="alpha" value="0.3"/><rgb name="eta" value="0.2, 0.9, 1.1"/><texture type="checkerboard" name="k"><rgb name="color0" value="0.9, 0.4, 0.1"/><rgb name="color1" value="1"/></texture>'),
    (PP, '<texture type="checkerboard" name="alpha"><float name="color0" value="0.02"/><float name="color1" value="0.4"/></texture><boolean name="sample_visible" value="false"/><string name="distribution" value="ggx"/>'),
]

rng = np.random.default_rng(11)
nrm = lambda v: v / np.linalg.norm(v)
f = lambda v: " ".join(f"{x:.8g}" for x in v)
print("# Mitsuba 3.9.1 scalar_rgb, scripts/mitsuba_principled_probe.py")
for ty, params in cases:
    xml = f'<bsdf type="{ty}">{params}</bsdf>'
    b = mi.load_string(xml.replace("<bsdf ", '<bsdf version="3.0.0" ', 1))
    print("bsdf", xml)
    si = mi.SurfaceInteraction3f()
    si.uv = mi.Point2f(0.3, 0.6)
    si.sh_frame = mi.Frame3f(mi.Vector3f(0, 0, 1))
    ctx = mi.BSDFContext()
    for k in range(14):
        wi = nrm(rng.normal(size=3) + [0, 0, 0.8])
        if k % 4 == 3:
            wi[2] = -wi[2]
        si.wi = mi.Vector3f(*wi)
        # Scattered directions: around the mirror, around the refraction, anywhere.
        for kind in range(3):
            if kind == 0:
                wo = nrm(np.array([-wi[0], -wi[1], wi[2]]) + 0.3 * rng.normal(size=3))
            elif kind == 1:
                wo = nrm(-wi + 0.4 * rng.normal(size=3))
            else:
                wo = nrm(rng.normal(size=3))
            e = np.array(b.eval(ctx, si, mi.Vector3f(*wo)))
            p = float(b.pdf(ctx, si, mi.Vector3f(*wo)))
            print("eval", f(wi), f(wo), f(e), f"{p:.8g}")
        for _ in range(3):
            u1, u2 = rng.uniform(), rng.uniform(size=2)
            bs, w = b.sample(ctx, si, u1, mi.Point2f(*u2))
            wo = np.array(bs.wo) if bs.pdf > 0 else np.zeros(3)
            print("sample", f(wi), f"{u1:.8g}", f(u2), f(wo), f(np.array(w)), f"{float(bs.pdf):.8g}")
