#!/usr/bin/env python3
"""Time and error of kestrel variants on one scene, against a reference image.

    python3 scripts/compare_variants.py REF.exr SPP "EXTRA KESTREL ARGS" NAME:SCENE.xml:INTEGRATOR ... [--seeds 3]
        [--kestrel BIN ...]

Renders each variant with seeds 1..N (2 threads; seed by seed, the variants
alternated) and prints, per run, the wall time, relMSE against REF ((x - ref)^2 /
(ref^2 + 1e-4), the mean over pixels and channels, as scripts/side_by_side.py) and its
median over pixels (fireflies rule the mean on scenes with caustics; the median is the
typical pixel), and time x median (lower is better: the time to reach a given typical
error scales with it). Needs numpy and
OpenEXR (`pip install numpy OpenEXR`). A variant that needs a scene parameter the
scene does not declare (e.g. `light_sampling`) takes a copy of the scene with it.
With `--kestrel` given several times (two builds, say), every variant runs under
every build, alternated too, each row named `variant@build` (the binary's file name).
"""
import argparse, os, subprocess, sys, tempfile, time

import numpy as np
import OpenEXR


def read(path):
    c = OpenEXR.File(path).channels()
    if "RGB" in c:
        return np.array(c["RGB"].pixels, dtype=np.float64)
    return np.stack([c[k].pixels for k in "RGB"], -1).astype(np.float64)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("reference")
    ap.add_argument("spp")
    ap.add_argument("extra", help="more kestrel arguments, one string (e.g. \"-D res=128\")")
    ap.add_argument("variants", nargs="+", help="NAME:SCENE:INTEGRATOR")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--kestrel", action="append", help="kestrel binary (default target/release/kestrel); repeat to compare builds")
    a = ap.parse_args()
    builds = a.kestrel or [os.path.join(os.path.dirname(__file__), "..", "target", "release", "kestrel")]
    ref = read(a.reference)
    den = ref * ref + 1e-4
    variants = [spec.rsplit(":", 2) for spec in a.variants]
    if len(builds) > 1:
        variants = [(f"{name}@{os.path.basename(b)}", scene, i, b) for name, scene, i in variants for b in builds]
    else:
        variants = [(name, scene, i, builds[0]) for name, scene, i in variants]
    rows = {v[0]: [] for v in variants}
    with tempfile.TemporaryDirectory() as d:
        out = os.path.join(d, "v.exr")
        # Seed by seed, each variant in turn: the machine's speed drifts over minutes,
        # so alternated runs keep the drift out of the comparison.
        for seed in range(1, a.seeds + 1):
            for name, scene, integrator, kestrel in variants:
                cmd = [kestrel, scene, "-o", out, "-s", a.spp, "--seed", str(seed), "-t", "2", "-i", integrator]
                cmd += a.extra.split()
                t = time.time()
                subprocess.run(cmd, check=True, capture_output=True)
                dt = time.time() - t
                err = (read(out) - ref) ** 2 / den
                mean, median = float(err.mean()), float(np.median(err.mean(-1)))
                rows[name].append((dt, mean, median))
                print(f"{name:14s} seed {seed}  {dt:6.2f} s  relMSE {mean:.3e}  median {median:.3e}  time x median {dt * median:.3e}", flush=True)
    for name, runs in rows.items():
        dt, mean, median = (float(np.median([r[i] for r in runs])) for i in range(3))
        print(f"{name:14s} median of {len(runs)}: {dt:6.2f} s  relMSE {mean:.3e}  median {median:.3e}  time x median {dt * median:.3e}", flush=True)

if __name__ == "__main__":
    sys.exit(main())
