"""Writes the small textures of data/scenes/materials/ that scenes there use as height
fields and normal maps (run from the repository root; needs numpy and mitsuba for its
image writer):

    python3 scripts/material_textures.py
"""
import numpy as np
import mitsuba as mi

mi.set_variant("scalar_rgb")
n = 64
y, x = np.mgrid[0:n, 0:n] / n
# Round bumps on a grid plus a ridge: a height field with gradients in every direction.
height = 0.5 + 0.25 * np.sin(2 * np.pi * 4 * x) * np.sin(2 * np.pi * 3 * y) + 0.15 * np.cos(2 * np.pi * (x + 2 * y))
mi.Bitmap(np.repeat(height[:, :, None], 3, axis=2).astype(np.float32)).write("data/scenes/materials/bumps.exr")
# A tangent-space normal map of ripples, encoded (n + 1) / 2, 8 bits (to be read raw).
gx = 0.6 * np.cos(2 * np.pi * 5 * x) * np.sin(2 * np.pi * 2 * y)
gy = 0.4 * np.sin(2 * np.pi * 5 * x) * np.cos(2 * np.pi * 2 * y)
nrm = np.stack([-gx, -gy, np.ones_like(gx)], axis=2)
nrm /= np.linalg.norm(nrm, axis=2, keepdims=True)
rgb = np.clip(np.round((nrm + 1) / 2 * 255), 0, 255).astype(np.uint8)
mi.Bitmap(rgb, pixel_format=mi.Bitmap.PixelFormat.RGB).write("data/scenes/materials/ripples.png")
