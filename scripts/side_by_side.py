#!/usr/bin/env python3
"""Render one scene file with Mitsuba 3 (scalar_rgb) and with kestrel at the same
resolution, spp, max_depth and thread count, and compare their speed and efficiency.

    pip install mitsuba numpy          # optional dependency, from PyPI
    cargo build --release --bin kestrel
    python3 scripts/side_by_side.py data/scenes/cornell/cornell.xml --spp 64 --res 256 \
        [-D key=value ...] [--max-depth 8] [--threads 2] [--ref-spp 1024] [--sampler sobol]
        [--integrator guided] [--reference REF.exr] [--runs N] [--kestrel BIN ...]

Prints, for each renderer: wall time, paths/s (one path per sample), and relMSE against
a common reference (Mitsuba at --ref-spp, or --reference: an EXR of the same size,
e.g. one `kestrel converge` wrote); then the ratio of paths/s and the ratio of
time to reach equal error, taking error to fall as 1/time: (t_m * e_m) / (t_k * e_k).
With --runs N each renderer runs N times, alternating (seeds 1..N), and the medians are
compared; each is also timed in CPU seconds (all threads; Mitsuba's render call, the
whole kestrel process), which this machine's wandering speed disturbs less than the
wall clock. --kestrel may be given several times (two builds, say): each joins the
alternation and is compared with Mitsuba.
"""
import argparse, os, resource, subprocess, sys, tempfile, time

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
    ap.add_argument("--kestrel", action="append", help="kestrel binary (default target/release/kestrel); repeat to compare builds")
    a = ap.parse_args()
    a.kestrel = a.kestrel or [os.path.join(os.path.dirname(__file__), "..", "target", "release", "kestrel")]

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
        t, c = time.time(), time.process_time()
        img = np.array(mi.render(scene, spp=spp, seed=seed), dtype=np.float64)[..., :3]
        return img, time.time() - t, time.process_time() - c

    def children_cpu():
        r = resource.getrusage(resource.RUSAGE_CHILDREN)
        return r.ru_utime + r.ru_stime

    def kestrel(binary, spp, seed):
        with tempfile.TemporaryDirectory() as d:
            out = os.path.join(d, "k.exr")
            cmd = [binary, a.scene, "-o", out, "-s", str(spp), "--seed", str(seed), "-t", str(a.threads)]
            for k, v in params.items():
                cmd += ["-D", f"{k}={v}"]
            if a.sampler:
                cmd += ["--sampler", a.sampler]
            if a.integrator:
                cmd += ["-i", a.integrator]
            t, c = time.time(), children_cpu()
            subprocess.run(cmd, check=True, capture_output=True)
            dt, dc = time.time() - t, children_cpu() - c
            return np.array(mi.Bitmap(out), dtype=np.float64)[..., :3], dt, dc

    if a.reference:
        ref, tref = np.array(mi.Bitmap(a.reference), dtype=np.float64)[..., :3], 0.0
    else:
        ref, tref, _ = mitsuba(a.ref_spp, 12345)
    den = ref * ref + 1e-4
    rel = lambda x: float(np.mean((x - ref) ** 2 / den))
    h, w = ref.shape[:2]
    paths = w * h * a.spp
    # Per renderer: (wall s, CPU s, relMSE) for each run.
    runs_m, runs_k = [], [[] for _ in a.kestrel]
    for seed in range(1, a.runs + 1):
        img, t, c = mitsuba(a.spp, seed)
        runs_m.append((t, c, rel(img)))
        for i, binary in enumerate(a.kestrel):
            img, t, c = kestrel(binary, a.spp, seed)
            runs_k[i].append((t, c, rel(img)))
    med = lambda runs, k: float(np.median([r[k] for r in runs]))
    t_m, c_m, e_m = (med(runs_m, k) for k in range(3))
    what = a.reference or f"Mitsuba, {a.ref_spp} spp, {tref:.1f} s"
    print(f"{a.scene}: {w}x{h}, {a.spp} spp, {a.threads} threads (reference: {what})")
    if a.runs > 1:
        print(f"  medians of {a.runs} alternating runs")
    print(f"  mitsuba {t_m:7.2f} s  {paths / t_m / 1e6:7.3f} Mpaths/s  CPU {c_m:7.2f} s  relMSE {e_m:.4e}")
    for binary, runs in zip(a.kestrel, runs_k):
        t_k, c_k, e_k = (med(runs, k) for k in range(3))
        name = "kestrel" if len(a.kestrel) == 1 else binary
        print(f"  {name} {t_k:7.2f} s  {paths / t_k / 1e6:7.3f} Mpaths/s  CPU {c_k:7.2f} s  relMSE {e_k:.4e}  (wall time, scene loading included{', ' + a.integrator if a.integrator else ''})")
        if a.runs > 1:
            print("    paths/s ratio per pair (wall): " + " ".join(f"{m[0] / k[0]:.2f}" for m, k in zip(runs_m, runs)))
        print(f"    paths/s ratio (kestrel / mitsuba): {t_m / t_k:.2f} wall, {c_m / c_k:.2f} CPU")
        print(f"    time to equal error ratio (mitsuba / kestrel): {(t_m * e_m) / (t_k * e_k):.2f} wall, {(c_m * e_m) / (c_k * e_k):.2f} CPU")

if __name__ == "__main__":
    sys.exit(main())
