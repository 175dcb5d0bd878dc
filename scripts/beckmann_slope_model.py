#!/usr/bin/env python3
"""A model, in Python's f64, of the loop in core/src/bsdf/microfacet.rs that solves
F(x) = u for Beckmann's visible slope (`beckmann_slope_x`): how many evaluations of F
a sample takes with Newton's and with Halley's steps, and how far off F ends when the
Newton loop stops one step early. The README's figures for these come from here.

    python3 scripts/beckmann_slope_model.py [SAMPLES]   (default 50,000)
"""
import math
import random
import sys

INV_SQRT_PI = 0.5641895835477563


def erfinv_approx(y):
    """Giles' single-precision approximation, as `erfinv_approx`."""
    if y <= -1:
        return -math.inf
    if y >= 1:
        return math.inf
    w = -math.log((1 - y) * (1 + y))
    if w < 5:
        w -= 2.5
        p = 2.81022636e-08
        cs = [3.43273939e-07, -3.5233877e-06, -4.39150654e-06, 0.00021858087, -0.00125372503, -0.00417768164, 0.246640727, 1.50140941]
    else:
        w = math.sqrt(w) - 3
        p = -0.000200214257
        cs = [0.000100950558, 0.00134934322, -0.00367342844, 0.00573950773, -0.0076224613, 0.00943887047, 1.00167406, 2.83297682]
    for c in cs:
        p = c + p * w
    return p * y


def solve(u, cos_i, step, early=False):
    """(evaluations of F, |F(x) - u| at the end) for one sample."""
    tan_i = math.sqrt(max(0.0, 1 - cos_i * cos_i)) / cos_i
    cot_i = 1 / tan_i
    c = INV_SQRT_PI * tan_i
    maxval = math.erf(cot_i)
    norm = 1 / (1 + maxval + c * math.exp(-cot_i * cot_i))
    theta = math.acos(cos_i)
    fit = 1 + theta * (-0.876 + theta * (0.4265 - 0.0594 * theta))
    b = maxval - (1 + maxval) * (1 - u) ** fit
    lo, hi = -27.0, cot_i
    x = min(max(erfinv_approx(b), lo), hi)
    evals = 0
    for _ in range(100):
        e = math.exp(-x * x)
        value = norm * (math.erfc(-x) + c * e) - u
        evals += 1
        if abs(value) < (1e-12 if early else 1e-10):
            break
        if value > 0:
            hi = x
        else:
            lo = x
        k = norm * 2 * INV_SQRT_PI * e
        d1 = k * (1 - x * tan_i)
        if step == "halley":
            d2 = k * (-2 * x * (1 - x * tan_i) - tan_i)
            den = 2 * d1 * d1 - value * d2
            nxt = x - 2 * value * d1 / den if den != 0 else math.nan
        else:
            nxt = x - value / d1 if d1 != 0 else math.nan
        if lo < nxt < hi:
            x = nxt
            if early and abs(value) < 1e-7:
                break
        else:
            x = 0.5 * (lo + hi)
        if hi - lo <= 1e-15 * max(abs(hi), 1):
            break
    f = norm * (math.erfc(-x) + c * math.exp(-x * x))
    return evals, abs(f - u)


def main():
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 50_000
    for name, step, early in [("newton", "newton", False), ("halley", "halley", False), ("newton, one step early", "newton", True)]:
        rng = random.Random(2)
        evals, worst = 0, 0.0
        for _ in range(n):
            cos_i, u = rng.uniform(0.01, 0.99999), rng.random()
            if rng.random() < 0.1:
                u = 1 - rng.random() * 1e-6
            k, err = solve(u, cos_i, step, early)
            evals += k
            worst = max(worst, err)
        print(f"{name}: {evals / n:.2f} evaluations a sample, worst |F - u| {worst:.2e}")


if __name__ == "__main__":
    main()
