#!/usr/bin/env python3
"""Where the IMU initialisation's error comes from on a tracked trajectory: the test behind
"the tilt of the initialisation" in BENCHMARKS.md (TRGS-SLAM, "the bias prior").

    benches/imu_init_error_sources.py TRAJECTORY.tum SEQUENCE [--until-s 9.95]

Solves the initialisation's model on hat windows (half-width 1 s, centres box-averaged over
± 0.5 s, as the running system's defaults) with |g| = 9.80665 m/s² by nonlinear least squares,
(s, gravity direction, b_a) free, four times: the trajectory's positions and rotations as they
are, then each replaced by the ground truth brought into the trajectory's frame (positions by
the Umeyama similarity, rotations by the mean of R_est·R_gtᵀ). The gravity error is measured
against the true gravity in the trajectory's frame through that mean rotation; for the ground
truth in both the solve recovers the simulator's scale, gravity and bias (the method's own
error). Then the tilt error of the trajectory's rotations against the truth and that of the
gyroscope integrated from the true first pose with zero bias, each after its mean rotation (what the
system's gyroscope loss follows before the initialisation, its biases held at zero), every
second. Needs numpy, scipy, PyYAML."""
import argparse
import sys
from pathlib import Path

import numpy as np
import yaml
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

sys.path.insert(0, str(Path(__file__).resolve().parent))
from imu_visual_agreement import load_tum, windows  # noqa: E402
from trgs_jitter import umeyama  # noqa: E402

GRAVITY_M_S2 = 9.80665


def solve(t, p, rot, sequence, metres_per_unit):
    rows = windows(t, p, rot, sequence, 1.0, 0.5)
    norm = rows[0][3]

    def direction(theta, phi):
        return np.array([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)])

    def residuals(x):
        g = GRAVITY_M_S2 * direction(x[1], x[2])
        return np.concatenate([y - (x[0] * dv - w * g + b @ x[3:6]) for dv, y, b, w in rows]) / norm

    g0 = -np.mean([y / w for dv, y, b, w in rows], 0)
    g0 /= np.linalg.norm(g0)
    x = least_squares(residuals, np.array([metres_per_unit, np.arccos(g0[2]), np.arctan2(g0[1], g0[0]), 0, 0, 0])).x
    return x[0], direction(x[1], x[2]), x[3:6]


def tilt_deg(error):
    return np.degrees(np.arccos(np.clip(error.apply([0.0, 0.0, 1.0])[:, 2], -1, 1)))


def zero_bias_gyro(sequence, t_gt, r_gt):
    """world_from_camera at t_gt from the gyroscope alone, integrated from r_gt[0] (bias 0)."""
    imu = np.loadtxt(f"{sequence}/imu0/data.csv", delimiter=",", comments="#")
    ti, gyro = imu[:, 0] * 1e-9, imu[:, 1:4]
    cal = yaml.safe_load(open(f"{sequence}/calibration.yaml"))
    camera_from_imu = Rotation.from_matrix(np.array(cal["cam0"]["T_cam_imu"])[:3, :3])
    k = np.searchsorted(ti, t_gt[0])
    steps = Rotation.from_rotvec(gyro[k:-1] * np.diff(ti[k:])[:, None])
    world_from_imu = [r_gt[0] * camera_from_imu]
    for step in steps:
        world_from_imu.append(world_from_imu[-1] * step)
    at = np.clip(np.searchsorted(ti[k:], t_gt), 0, len(world_from_imu) - 1)
    return Rotation.concatenate([world_from_imu[i] for i in at]) * camera_from_imu.inv()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("trajectory")
    ap.add_argument("sequence")
    ap.add_argument("--until-s", type=float, default=9.95, help="use the poses of this first span (s)")
    a = ap.parse_args()
    t, p, rot = load_tum(a.trajectory)
    keep = t - t[0] <= a.until_s
    t, p, rot = t[keep], p[keep], rot[keep]
    gt = np.loadtxt(f"{a.sequence}/groundtruth/cam0.tum", comments="#")
    nearest = [int(np.argmin(abs(gt[:, 0] - x))) for x in t]
    p_gt, r_gt = gt[nearest, 1:4], Rotation.from_quat(gt[nearest, 4:8])
    scale, r_pos, shift = umeyama(p_gt, p)
    r_rot = (rot * r_gt.inv()).mean()
    tilt = np.degrees((Rotation.from_matrix(r_pos) * r_rot.inv()).magnitude())
    truth_gravity = r_rot.apply([0.0, 0.0, -1.0])
    print(f"{len(t)} poses; metres per trajectory unit {1 / scale:.3f}; position and rotation alignments differ by {tilt:.2f}°")
    p_true = (scale * (r_pos @ p_gt.T)).T + shift
    r_true = r_rot * r_gt
    print("| positions | rotations | scale (true) | gravity error | b_a (m/s²) |\n|---|---|---|---|---|")
    for name_p, pp, name_r, rr in [("tracked", p, "tracked", rot), ("true", p_true, "tracked", rot),
                                   ("tracked", p, "true", r_true), ("true", p_true, "true", r_true)]:
        s, g, b = solve(t, pp, rr, a.sequence, 1 / scale)
        error = np.degrees(np.arccos(np.clip(g @ truth_gravity, -1, 1)))
        print(f"| {name_p} | {name_r} | {s:.3f} ({1 / scale:.3f}) | {error:.2f}° | {np.round(b, 3).tolist()} (|b| {np.linalg.norm(b):.2f}) |")
    tracked = tilt_deg(r_rot.inv() * rot * r_gt.inv())
    gyro_error = zero_bias_gyro(a.sequence, t, r_gt) * r_gt.inv()
    gyro = tilt_deg(gyro_error.mean().inv() * gyro_error)
    every = max(1, int(round(1.0 / np.median(np.diff(t)))))
    print("| t (s) | " + " | ".join(f"{t[k] - t[0]:.0f}" for k in range(0, len(t), every)) + " |")
    print("|---|" + "---|" * len(range(0, len(t), every)))
    print("| tracked rotations' tilt error (°) | " + " | ".join(f"{tracked[k]:.2f}" for k in range(0, len(t), every)) + " |")
    print("| zero-bias gyroscope's tilt error (°) | " + " | ".join(f"{gyro[k]:.2f}" for k in range(0, len(t), every)) + " |")


if __name__ == "__main__":
    main()
