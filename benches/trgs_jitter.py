#!/usr/bin/env python3
"""Pose jitter and scale drift of a SLAM trajectory against the sequence's ground truth (the
figures of BENCHMARKS.md, "TRGS-SLAM: trajectory jitter and the IMU initialisation").

    benches/trgs_jitter.py OUT SEQUENCE [--frames N] [--file trajectory.tum|tracked.tum]

Prints, for the first N poses: the RMS of the second difference of the Sim(3)-aligned positions
per camera axis (x right, y down, z forward) against the ground truth's (per-frame jitter), the
Sim(3) ATE at the keyframes and elsewhere, and the Sim(3) scale and ATE of the first 60, 90,
150, … poses (scale drift), and the local Sim(3) scale of 1 s windows (`--window` poses). Needs numpy and scipy (the test venv has both)."""
import argparse

import numpy as np
from scipy.spatial.transform import Rotation


def umeyama(x, y):
    """s, R, t minimising |y − (s·R·x + t)|² (Umeyama 1991)."""
    mx, my = x.mean(0), y.mean(0)
    xc, yc = x - mx, y - my
    u, sv, vt = np.linalg.svd(yc.T @ xc / len(x))
    d = np.eye(3)
    if np.linalg.det(u @ vt) < 0:
        d[2, 2] = -1
    r = u @ d @ vt
    s = np.trace(np.diag(sv) @ d) / (xc**2).sum(1).mean()
    return s, r, my - s * r @ mx


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("sequence")
    ap.add_argument("--frames", type=int, default=0)
    ap.add_argument("--file", default="trajectory.tum")
    ap.add_argument("--window", type=int, default=30, help="poses per local-scale window")
    a = ap.parse_args()
    est = np.loadtxt(f"{a.out}/{a.file}", comments="#")
    gt = np.loadtxt(f"{a.sequence}/groundtruth/cam0.tum", comments="#")
    n = a.frames or len(est)
    est = est[:n]
    gt = gt[[int(np.argmin(abs(gt[:, 0] - t))) for t in est[:, 0]]]
    lines = open(f"{a.out}/frames.csv").read().splitlines()
    header = lines[0].split(",")
    rows = [l.split(",") for l in lines[1:]][:n]
    keyframe = np.array([r[header.index("keyframe")] == "1" for r in rows])
    lost = np.array([r[header.index("lost")] == "1" for r in rows])
    x, y = est[:, 1:4], gt[:, 1:4]
    s, r, t = umeyama(x, y)
    aligned = s * (r @ x.T).T + t
    second = aligned[2:] - 2 * aligned[1:-1] + aligned[:-2]
    second_gt = y[2:] - 2 * y[1:-1] + y[:-2]
    camera = Rotation.from_quat(gt[1:-1, 4:8]).as_matrix()
    in_camera = np.einsum("nji,nj->ni", camera, second)
    err = np.linalg.norm(aligned - y, axis=1)
    print(f"{a.out}/{a.file}: {n} poses, {lost.sum()} lost, {keyframe.sum()} keyframes, Sim(3) scale {s:.3f}")
    print("second difference RMS, mm (x, y, z camera):", np.round(np.sqrt((in_camera**2).mean(0)) * 1e3, 1),
          "ground truth:", np.round(np.sqrt((second_gt**2).mean(0)) * 1e3, 2))
    print(f"Sim(3) ATE: keyframes {np.sqrt((err[keyframe]**2).mean())*100:.1f} cm, "
          f"others {np.sqrt((err[~keyframe]**2).mean())*100:.1f} cm")
    drift = []
    for m in (60, 90, 150, 210, 270, 330):
        if m <= n:
            sm, rm, tm = umeyama(x[:m], y[:m])
            e = np.linalg.norm(sm * (rm @ x[:m].T).T + tm - y[:m], axis=1)
            drift.append(f"{m}: scale {sm:.2f}, ATE {np.sqrt((e**2).mean())*100:.1f} cm")
    print("first N poses:", " | ".join(drift))
    # Local scale: Sim(3) over 1 s windows (30 poses at 30 Hz) every half window. A monocular
    # trajectory whose shape is right but whose scale drifts shows a smooth trend here; swings
    # by a factor of 2 within a few windows mean the local shape itself is wrong.
    local = []
    for start in range(0, n - a.window + 1, a.window // 2):
        sl = slice(start, start + a.window)
        sw, _, _ = umeyama(x[sl], y[sl])
        local.append(f"{est[start, 0]:.1f} s: {sw:.2f}")
    print(f"local scale ({a.window}-pose windows):", ", ".join(local))


if __name__ == "__main__":
    main()
