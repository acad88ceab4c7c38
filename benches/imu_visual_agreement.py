#!/usr/bin/env python3
"""How much of the IMU's acceleration a SLAM trajectory explains: the test behind "no scale from
the IMU initialisation" in BENCHMARKS.md (TRGS-SLAM, "the IMU initialisation's regression").

    benches/imu_visual_agreement.py TRAJECTORY.tum SEQUENCE [--until-s 10] [--half-width-s 0.5,0.75,1.0] [--box-s 0.25]

Per hat window of half-width Δ centred on every third pose (as `imu.position_windows` of the
initialisation): the visual second difference Dv = p(t−Δ) − 2p(t) + p(t+Δ) (the trajectory's
units; positions interpolated linearly) and the IMU's hat integral Y = ∫ (Δ − |τ|)·R_wi·a_meas dτ
(m; R_wi from the trajectory's rotations, slerped, and the calibration's T_cam_imu). The model
Y = s·Dv − Δ²·g + B·b_a (B = ∫ hat·R_wi) is fitted by least squares both ways:
  forward  Y on Dv (what the initialisation solves): attenuated by noise in Dv, s_f → r²·s;
  reverse  Dv on Y: inflated by what Dv does not follow, s_r → s/r²  (for exact data both = s);
and r² = s_f / s_r, the share of the windows' variance the two sides have in common (1 for the
ground truth). Printed with the Sim(3) scale of the same span against groundtruth/cam0.tum. Run
it on the ground truth scaled by ¼ (`--scale-gt 0.25`) to see the method's own error (≈ 1 %).
Needs numpy, scipy and PyYAML (the test venv has them)."""
import argparse

import numpy as np
import yaml
from scipy.spatial.transform import Rotation, Slerp


def load_tum(path):
    a = np.loadtxt(path, comments="#")
    return a[:, 0], a[:, 1:4], Rotation.from_quat(a[:, 4:8])


def sim3_scale(t, p, sequence):
    gt = np.loadtxt(f"{sequence}/groundtruth/cam0.tum", comments="#")
    y = gt[[int(np.argmin(abs(gt[:, 0] - x))) for x in t], 1:4]
    xc, yc = p - p.mean(0), y - y.mean(0)
    u, sv, vt = np.linalg.svd(yc.T @ xc / len(p))
    d = np.eye(3)
    if np.linalg.det(u @ vt) < 0:
        d[2, 2] = -1
    return np.trace(np.diag(sv) @ d) / (xc**2).sum(1).mean()


def windows(t, p, rot, sequence, half_s, box_s=0.0):
    imu = np.loadtxt(f"{sequence}/imu0/data.csv", delimiter=",", comments="#")
    ti, acc = imu[:, 0] * 1e-9, imu[:, 4:7]
    cal = yaml.safe_load(open(f"{sequence}/calibration.yaml"))
    camera_from_imu = np.array(cal["cam0"]["T_cam_imu"])[:3, :3]
    keep = (ti >= t[0]) & (ti <= t[-1])
    ti, acc = ti[keep], acc[keep]
    world_from_imu = Slerp(t, rot)(ti).as_matrix() @ camera_from_imu
    force = np.einsum("nij,nj->ni", world_from_imu, acc)
    dt = np.median(np.diff(ti))
    at = lambda x: np.array([np.interp(x, t, p[:, j]) for j in range(3)])

    def row(c):
        m = (ti >= t[c] - half_s) & (ti <= t[c] + half_s)
        w = (half_s - abs(ti[m] - t[c])) * dt
        return (at(t[c] - half_s) - 2 * p[c] + at(t[c] + half_s), (w[:, None] * force[m]).sum(0),
                (w[:, None, None] * world_from_imu[m]).sum(0), w.sum())

    rows = []
    for c in range(0, len(t), 3):
        # --box-s: the mean of the windows centred within ±box_s (the model is linear, so this
        # is one window whose kernel is the hat convolved with a box: the positions are then
        # box-averaged, which divides white per-frame jitter by √(poses in the box)).
        near = [k for k in range(len(t)) if abs(t[k] - t[c]) <= box_s + 1e-9]
        if t[near[0]] - half_s < t[0] or t[near[-1]] + half_s > t[-1]:
            continue
        parts = [row(k) for k in near]
        rows.append(tuple(sum(x[i] for x in parts) / len(parts) for i in range(4)))
    return rows


def fit(rows):
    fwd_a, fwd_b, rev_a, rev_b = [], [], [], []
    for dv, y, b, w in rows:
        for j in range(3):
            fwd_a.append(np.concatenate([[dv[j]], -w * np.eye(3)[j], b[j]]))
            fwd_b.append(y[j])
            rev_a.append(np.concatenate([[y[j]], w * np.eye(3)[j], -b[j]]))
            rev_b.append(dv[j])
    s_f = np.linalg.lstsq(np.array(fwd_a), np.array(fwd_b), rcond=None)[0][0]
    k = np.linalg.lstsq(np.array(rev_a), np.array(rev_b), rcond=None)[0][0]
    return s_f, 1.0 / k


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("trajectory")
    ap.add_argument("sequence")
    ap.add_argument("--until-s", type=float, default=1e9, help="use poses up to this time")
    ap.add_argument("--half-width-s", default="0.5,0.75,1.0")
    ap.add_argument("--box-s", type=float, default=0.0, help="average the windows centred within ± this (s)")
    ap.add_argument("--scale-gt", type=float, default=0.0, help="instead, the ground truth × this factor")
    a = ap.parse_args()
    if a.scale_gt:
        t, p, rot = load_tum(f"{a.sequence}/groundtruth/cam0.tum")
        p = p * a.scale_gt
    else:
        t, p, rot = load_tum(a.trajectory)
    keep = t <= a.until_s
    t, p, rot = t[keep], p[keep], rot[keep]
    print(f"{len(t)} poses, {t[0]:.2f}–{t[-1]:.2f} s; Sim(3) scale against the ground truth {sim3_scale(t, p, a.sequence):.3f}")
    print("| hat half-width | windows | forward s (the initialisation's) | reverse s | r² |\n|---|---|---|---|---|")
    for half in (float(x) for x in a.half_width_s.split(",")):
        rows = windows(t, p, rot, a.sequence, half, a.box_s)
        s_f, s_r = fit(rows)
        print(f"| {half:.2f} s | {len(rows)} | {s_f:.3f} | {s_r:.3f} | {s_f / s_r:.3f} |")


if __name__ == "__main__":
    main()
