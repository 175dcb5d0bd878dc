#!/usr/bin/env python3
"""How much of a scene's noise one part of it causes: the relative variance of kestrel
renders from two seeds, as given and with a piece of the scene's text replaced (a glass
sphere made diffuse, say), so no reference image is needed.

    python3 scripts/two_seed_variance.py SCENE.xml --spp N [-i INTEGRATOR] [-D key=value ...]
        [--replace OLD NEW ...] [--kestrel BIN]

For each variant (the scene as given, then the scene with every --replace applied) it
renders seeds 1 and 2 (2 threads) and prints the wall time, the relative variance
((a - b)^2 / 2 over m^2 + 1e-4, m the two renders' mean blurred over 5 x 5 pixels, the
mean over pixels and channels: the relMSE a render of that spp would have against a
perfect reference, fireflies included), its median over pixels (the typical pixel),
and the share of the sum in its worst 1% of pixels (fireflies). The difference between
the variants is the part the replaced text causes. Needs numpy and OpenEXR.
"""
import argparse, os, subprocess, sys, tempfile, time

import numpy as np

from compare_variants import read  # scripts/ is on the path when run as a script


def blur5(x):
    # A 5 x 5 box (edges clamped): the denominator should be the image, not its noise.
    p = np.pad(x, ((2, 2), (2, 2), (0, 0)), mode="edge")
    h, w = x.shape[:2]
    return sum(p[i:i + h, j:j + w] for i in range(5) for j in range(5)) / 25.0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("scene")
    ap.add_argument("--spp", required=True)
    ap.add_argument("-i", "--integrator")
    ap.add_argument("-D", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--replace", nargs=2, action="append", default=[], metavar=("OLD", "NEW"))
    ap.add_argument("--kestrel", default=os.path.join(os.path.dirname(__file__), "..", "target", "release", "kestrel"))
    a = ap.parse_args()
    text = open(a.scene).read()
    variants = [("as given", a.scene)]
    with tempfile.TemporaryDirectory() as d:
        if a.replace:
            changed = text
            for old, new in a.replace:
                if old not in changed:
                    sys.exit(f"not in {a.scene}: {old}")
                changed = changed.replace(old, new)
            # Beside the original, so that its relative paths still resolve.
            path = os.path.join(os.path.dirname(os.path.abspath(a.scene)), f".two_seed_variance_{os.getpid()}.xml")
            open(path, "w").write(changed)
            variants.append(("replaced", path))
        try:
            for name, scene in variants:
                images, times = [], []
                for seed in (1, 2):
                    out = os.path.join(d, f"{seed}.exr")
                    cmd = [a.kestrel, scene, "-o", out, "-s", a.spp, "--seed", str(seed), "-t", "2"]
                    cmd += [x for kv in a.D for x in ("-D", kv)]
                    cmd += ["-i", a.integrator] if a.integrator else []
                    t = time.time()
                    subprocess.run(cmd, check=True, capture_output=True)
                    times.append(time.time() - t)
                    images.append(read(out))
                x, y = images
                rel = ((x - y) ** 2 / 2 / (blur5((x + y) / 2) ** 2 + 1e-4)).mean(-1)
                worst = np.sort(rel.ravel())[::-1]
                top = worst[: max(1, len(worst) // 100)].sum() / max(worst.sum(), 1e-300)
                print(f"{name:9s} {np.mean(times):6.2f} s  relative variance {rel.mean():.3e}  median {np.median(rel):.3e}  worst 1% of pixels {top:.0%}", flush=True)
        finally:
            if len(variants) > 1:
                os.remove(variants[1][1])


if __name__ == "__main__":
    sys.exit(main())
