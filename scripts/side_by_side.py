#!/usr/bin/env python3
"""Render one scene file with Mitsuba 3 (scalar_rgb) and with kestrel at the same
resolution, spp, max_depth and thread count, and compare their speed and efficiency.

    pip install mitsuba numpy          # optional dependency, from PyPI
    cargo build --release --bin kestrel
    python3 scripts/side_by_side.py data/scenes/cornell/cornell.xml --spp 64 --res 256 \
        [-D key=value ...] [--max-depth 8] [--threads 2] [--ref-spp 1024] [--sampler sobol]
        [--integrator guided] [--reference REF.exr] [--runs N]

Prints, for each renderer: wall time, paths/s (one path per sample), and relMSE against
a common reference (Mitsuba at --ref-spp, or --reference: an EXR of the same size,
e.g. one `kestrel converge` wrote); then the ratio of paths/s and the ratio of
time to reach equal error, taking error to fall as 1/time: (t_m * e_m) / (t_k * e_k).
"""
import argparse, os, subprocess, sys, tempfile, time

def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("scene")
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--res", type=int, default=256, help="square film size, set through -D resx/resy/res when the scene declares them, else via Mitsuba's film")
    ap.add_argument("--max-depth", type=int, default=8)
    ap.add_argument("--threads", type=int, default=os.cpu_count())
    ap.add_argument("--ref-spp", type=int, default=1024)
    ap.add_argument("-D", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--sampler", help="kestrel's sampler (independent or sobol; default: the scene's)")
    ap.add_argument("--integrator", help="kestrel's integrator (-i; default: the scene's, which Mitsuba renders)")
    ap.add_argument("--reference", help="reference EXR instead of a Mitsuba render at --ref-spp")
    ap.add_argument("--runs", type=int, default=1, help="render each this many times, alternating, seeds 1..N; print medians")
    ap.add_argument("--kestrel", default=os.path.join(os.path.dirname(__file__), "..", "target", "release", "kestrel"))
    a = ap.parse_args()

    import mitsuba as mi, numpy as np
    mi.set_variant("scalar_rgb")
    mi.Thread.thread().set_thread_count(a.threads) if hasattr(mi.Thread, "set_thread_count") else None
    text = open(a.scene).read()
    params = dict(kv.split("=", 1) for kv in a.D)
    for k in ("resx", "resy", "res"):
        if f'name="{k}"' in text:
            params.setdefault(k, str(a.res))
    if 'name="max_depth"' in text:
        params.setdefault("max_depth", str(a.max_depth))
    if 'name="integrator"' in text:
        params.setdefault("integrator", "path")

    def mitsuba(spp, seed):
        scene = mi.load_file(a.scene, **params)
        t = time.time()
        img = np.array(mi.render(scene, spp=spp, seed=seed), dtype=np.float64)[..., :3]
        return img, time.time() - t

    def kestrel(spp, seed):
        with tempfile.TemporaryDirectory() as d:
            out = os.path.join(d, "k.exr")
            cmd = [a.kestrel, a.scene, "-o", out, "-s", str(spp), "--seed", str(seed), "-t", str(a.threads)]
            for k, v in params.items():
                cmd += ["-D", f"{k}={v}"]
            if a.sampler:
                cmd += ["--sampler", a.sampler]
            if a.integrator:
                cmd += ["-i", a.integrator]
            t = time.time()
            subprocess.run(cmd, check=True, capture_output=True)
            dt = time.time() - t
            return np.array(mi.Bitmap(out), dtype=np.float64)[..., :3], dt

    if a.reference:
        ref, tref = np.array(mi.Bitmap(a.reference), dtype=np.float64)[..., :3], 0.0
    else:
        ref, tref = mitsuba(a.ref_spp, 12345)
    den = ref * ref + 1e-4
    rel = lambda x: float(np.mean((x - ref) ** 2 / den))
    h, w = ref.shape[:2]
    paths = w * h * a.spp
    runs_m, runs_k = [], []
    for seed in range(1, a.runs + 1):
        img, t = mitsuba(a.spp, seed)
        runs_m.append((t, rel(img)))
        img, t = kestrel(a.spp, seed)
        runs_k.append((t, rel(img)))
    median = lambda xs: float(np.median(xs))
    t_m, e_m = median([t for t, _ in runs_m]), median([e for _, e in runs_m])
    t_k, e_k = median([t for t, _ in runs_k]), median([e for _, e in runs_k])
    what = a.reference or f"Mitsuba, {a.ref_spp} spp, {tref:.1f} s"
    print(f"{a.scene}: {w}x{h}, {a.spp} spp, {a.threads} threads (reference: {what})")
    if a.runs > 1:
        print(f"  medians of {a.runs} alternating runs; paths/s ratio per pair: "
              + " ".join(f"{m[0] / k[0]:.2f}" for m, k in zip(runs_m, runs_k)))
    print(f"  mitsuba {t_m:7.2f} s  {paths / t_m / 1e6:7.3f} Mpaths/s  relMSE {e_m:.4e}")
    print(f"  kestrel {t_k:7.2f} s  {paths / t_k / 1e6:7.3f} Mpaths/s  relMSE {e_k:.4e}  (wall time, scene loading included{', ' + a.integrator if a.integrator else ''})")
    print(f"  paths/s ratio (kestrel / mitsuba): {t_m / t_k:.2f}")
    print(f"  time to equal error ratio (mitsuba / kestrel): {(t_m * e_m) / (t_k * e_k):.2f}")

if __name__ == "__main__":
    sys.exit(main())
