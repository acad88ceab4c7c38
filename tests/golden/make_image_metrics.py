#!/usr/bin/env python3
"""Regenerates tests/golden/image_metrics.json: two small images and their PSNR and SSIM with
the 3D Gaussian Splatting conventions (11×11 Gaussian window, σ = 1.5, zero padding, "same"
output, C1 = 0.01², C2 = 0.03², mean over the map), computed with scipy as an independent
implementation.  Run: .venv/bin/python tests/golden/make_image_metrics.py"""
import json
from pathlib import Path

import numpy as np
from scipy.signal import convolve2d

H, W = 20, 24
rng = np.random.default_rng(42)
y, x = np.mgrid[0:H, 0:W]
a = np.round(0.5 + 0.3 * np.sin(x / 3.0) * np.cos(y / 4.0) + 0.1 * (x / W), 6)
b = np.round(np.clip(a + rng.normal(0, 0.05, a.shape) + 0.03 * (y / H), 0, 1), 6)

g = np.exp(-((np.arange(11) - 5) ** 2) / (2 * 1.5**2))
g /= g.sum()
window = np.outer(g, g)
blur = lambda img: convolve2d(img, window, mode="same", boundary="fill", fillvalue=0)
mu_a, mu_b = blur(a), blur(b)
var_a, var_b, cov = blur(a * a) - mu_a**2, blur(b * b) - mu_b**2, blur(a * b) - mu_a * mu_b
c1, c2 = 0.01**2, 0.03**2
ssim = np.mean(((2 * mu_a * mu_b + c1) * (2 * cov + c2)) / ((mu_a**2 + mu_b**2 + c1) * (var_a + var_b + c2)))
psnr = 20 * np.log10(1.0 / np.sqrt(np.mean((a - b) ** 2)))

out = {"width": W, "height": H, "a": a.ravel().tolist(), "b": b.ravel().tolist(), "psnr_db": float(psnr), "ssim": float(ssim)}
Path(__file__).with_name("image_metrics.json").write_text(json.dumps(out) + "\n")
print(f"psnr {psnr:.6f} dB, ssim {ssim:.6f}")
