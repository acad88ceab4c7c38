#!/usr/bin/env python3
"""Does a coarse direct (radiometric counts) residual between two frames determine a camera's
motion along a low-texture wall? The check behind issue 14's seventh pass (BENCHMARKS.md).

For a frame pair (k, k + d) of a simulated sequence: the raw counts are block-averaged
(BLOCK × BLOCK), frame k's blocks are back-projected with its depth and re-projected into
frame k + d, and the residual (mean removed: a global offset is free) is evaluated

  * along the ground-truth motion scaled by s (a 1-D scan: is the minimum at s = 1?), and
  * after a 6-DOF Gauss–Newton from the identity (numerical Jacobians), with the distance and the
    two tilts pinned at the truth as the depth term would pin them: where does it converge, and
    is its cost there below the truth's?

Usage: python3 benches/coarse_direct_check.py SEQUENCE_DIR [--block 8] [--pairs 10:10,40:10]
Needs numpy, scipy and pillow. Distortion is ignored (small at the block scale).
"""
import argparse
import re

import numpy as np
from PIL import Image
from scipy.ndimage import map_coordinates
from scipy.spatial.transform import Rotation


def numbers(text, key):
    m = re.search(rf"{key}:\s*\[([^\]]*)\]", text) or re.search(rf"{key}:\s*\n((?:\s*- [-+0-9.eE]+\n)+)", text)
    return [float(x) for x in re.findall(r"[-+]?[0-9][-+0-9.eE]*", m.group(1))]


class Sequence:
    def __init__(self, path, block):
        cal = open(f"{path}/calibration.yaml").read()
        self.fx, self.fy, self.cx, self.cy = numbers(cal, "intrinsics")[:4]
        self.units_per_m = float(re.search(r"units_per_m:\s*([0-9.eE+-]+)", cal).group(1))
        self.path, self.block = path, block
        rows = [l.split() for l in open(f"{path}/groundtruth/cam0.tum") if not l.startswith("#")]
        self.gt = np.array(rows, dtype=float)
        self.stamps_s = [int(l.split(",")[1]) * 1e-9 for l in open(f"{path}/cam0/frames.csv").readlines()[1:]]

    def world_from_camera(self, i):
        j = np.argmin(np.abs(self.gt[:, 0] - self.stamps_s[i]))
        m = np.eye(4)
        m[:3, :3] = Rotation.from_quat(self.gt[j, 4:8]).as_matrix()
        m[:3, 3] = self.gt[j, 1:4]
        return m

    def coarse(self, i):
        a = np.array(Image.open(f"{self.path}/cam0/raw/{i:06d}.png"), dtype=float)
        b = self.block
        h, w = a.shape[0] // b, a.shape[1] // b
        return a[: h * b, : w * b].reshape(h, b, w, b).mean(axis=(1, 3))

    def depth_m(self, i):
        return np.array(Image.open(f"{self.path}/depth0/{i:06d}.png"), dtype=float) / self.units_per_m


def residuals(seq, k, d, current_from_reference):
    """Mean-removed residuals of frame k's blocks re-projected into frame k + d (0 outside)."""
    i0, i1, depth, b = seq.coarse(k), seq.coarse(k + d), seq.depth_m(k), seq.block
    h, w = i0.shape
    ys, xs = np.mgrid[0:h, 0:w]
    u, v = (xs + 0.5) * b, (ys + 0.5) * b
    z = depth[(v - 0.5).astype(int), (u - 0.5).astype(int)]
    ok = z > 0.3
    x = np.stack([(u - seq.cx) / seq.fx * z, (v - seq.cy) / seq.fy * z, z], -1)[ok]
    p = x @ current_from_reference[:3, :3].T + current_from_reference[:3, 3]
    cu = (seq.fx * p[:, 0] / p[:, 2] + seq.cx) / b - 0.5
    cv = (seq.fy * p[:, 1] / p[:, 2] + seq.cy) / b - 0.5
    inside = (cu >= 0) & (cu <= w - 1) & (cv >= 0) & (cv <= h - 1)
    r = np.where(inside, map_coordinates(i1, [cv, cu], order=1, mode="nearest") - i0[ok], 0.0)
    return r - r[inside].mean() * inside


def exp(x):
    m = np.eye(4)
    m[:3, :3] = Rotation.from_rotvec(x[3:]).as_matrix()
    m[:3, 3] = x[:3]
    return m


def rms(r):
    return float(np.sqrt((r**2).mean()))


def check(seq, k, d):
    truth = np.linalg.inv(seq.world_from_camera(k + d)) @ seq.world_from_camera(k)
    rotvec = Rotation.from_matrix(truth[:3, :3]).as_rotvec()
    scan = []
    for s in np.linspace(-0.5, 1.5, 9):
        t = np.eye(4)
        t[:3, :3] = Rotation.from_rotvec(s * rotvec).as_matrix()
        t[:3, 3] = s * truth[:3, 3]
        scan.append(rms(residuals(seq, k, d, t)))
    pose = np.eye(4)
    for _ in range(15):
        r0 = residuals(seq, k, d, pose)
        jac = np.stack([(residuals(seq, k, d, exp(np.eye(6)[a] * 1e-4) @ pose) - r0) / 1e-4 for a in range(6)], 1)
        left = truth @ np.linalg.inv(pose)
        want = np.concatenate([left[:3, 3], Rotation.from_matrix(left[:3, :3]).as_rotvec()])
        pin = np.zeros((3, 6))
        for row, a in enumerate([2, 3, 4]):  # distance and tilts: the depth term's directions
            pin[row, a] = 1e6
        step = np.linalg.lstsq(np.vstack([jac, pin]), np.concatenate([-r0, 1e6 * want[[2, 3, 4]]]), rcond=None)[0]
        step *= min(1.0, 0.05 / max(np.linalg.norm(step[:3]), 1e-12))
        pose = exp(step) @ pose
    error = pose @ np.linalg.inv(truth)
    print(
        f"frames {k} → {k + d}: |t| {np.linalg.norm(truth[:3, 3]) * 100:.1f} cm; 1-D scan s = -0.5 … 1.5: "
        + " ".join(f"{c:.1f}" for c in scan)
        + f"; 6-DOF from identity: error {np.linalg.norm(error[:3, 3]) * 100:.1f} cm, cost {rms(residuals(seq, k, d, pose)):.2f}"
        + f" against {rms(residuals(seq, k, d, truth)):.2f} at the truth"
    )


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("sequence")
    ap.add_argument("--block", type=int, default=8)
    ap.add_argument("--pairs", default="10:10,40:10,70:5,70:2")
    a = ap.parse_args()
    seq = Sequence(a.sequence, a.block)
    for pair in a.pairs.split(","):
        k, d = (int(v) for v in pair.split(":"))
        check(seq, k, d)


if __name__ == "__main__":
    main()
