"""IMU: Allan deviation of measured − clean matches the configured noise (allantools), and the
clean IMU integrated over 10 s reproduces the ground-truth trajectory (acceptance 5)."""
import numpy as np
import allantools
from scipy.spatial.transform import Rotation

from conftest import generate, read_euroc_imu

IMU_ONLY = """
name = "imu_only"
seed = 11
duration_s = DURATION
[trajectory.orbit]
center_m = [0.0, 0.0, 1.0]
radius_m = 1.5
height_m = 1.4
period_s = 12.0
[trajectory.handheld]
translation_rms_m = 0.01
rotation_rms_deg = 2.0
bandwidth_hz = 2.0
[camera]
enabled = false
[depth]
enabled = false
[imu]
rate_hz = 200.0
[output]
rosbag = false
ground_truth_images = false
"""

GYRO_N, GYRO_K, ACCEL_N, ACCEL_K = 1.7e-4, 1.94e-5, 2.0e-3, 3.0e-3


def fit_random_walk(taus, adev, white, duration_s):
    """Weighted least-squares K in σ²(τ) = N²/τ + K²τ/3 with N known. Each τ's weight is the
    inverse variance of its overlapping Allan variance, ∝ (duration/τ)/σ⁴(τ)."""
    model_basis = taus / 3
    residual = adev**2 - white**2 / taus
    weights = (duration_s / taus) / adev**4
    k2 = np.sum(weights * residual * model_basis) / np.sum(weights * model_basis**2)
    return np.sqrt(max(k2, 0.0))


def test_allan_deviation_matches_configured_noise(tmp_path):
    seq = generate(tmp_path, IMU_ONLY.replace("DURATION", "3600.0"))
    _, gyro, accel = read_euroc_imu(seq / "imu0/data.csv")
    _, gyro_clean, accel_clean = read_euroc_imu(seq / "groundtruth/imu0_clean.csv")
    rate = 200.0
    for name, measured, clean, n_cfg, k_cfg in [("gyro", gyro, gyro_clean, GYRO_N, GYRO_K), ("accel", accel, accel_clean, ACCEL_N, ACCEL_K)]:
        diff = measured - clean
        white, walks = [], []
        for axis in range(3):
            taus, adev, _, _ = allantools.oadev(diff[:, axis], rate=rate, data_type="freq", taus=np.array([0.1]))
            white.append(adev[0] * np.sqrt(0.1))
            long_taus = np.logspace(0.0, np.log10(600.0), 24)
            t, a, _, _ = allantools.oadev(diff[:, axis], rate=rate, data_type="freq", taus=long_taus)
            walks.append(fit_random_walk(t, a, n_cfg, len(diff) / rate))
        white, walk = np.mean(white), np.mean(walks)
        assert abs(white - n_cfg) / n_cfg < 0.10, (name, "white", white, n_cfg)
        assert abs(walk - k_cfg) / k_cfg < 0.10, (name, "random walk", walk, k_cfg)


def test_clean_imu_integrates_to_ground_truth(tmp_path):
    seq = generate(tmp_path, IMU_ONLY.replace("DURATION", "10.0"))
    stamps, gyro, accel = read_euroc_imu(seq / "groundtruth/imu0_clean.csv")
    gt = np.loadtxt(seq / "groundtruth/body.csv", delimiter=",", comments="#")
    assert np.array_equal(gt[:, 0].astype(np.int64), stamps)
    g = np.array([0.0, 0.0, -9.80665])
    h = 2 * (stamps[1] - stamps[0]) * 1e-9
    p, v = gt[0, 1:4].copy(), gt[0, 8:11].copy()
    q = Rotation.from_quat(gt[0, [5, 6, 7, 4]])

    def qmul(a, b):
        w1, x1, y1, z1 = a
        w2, x2, y2, z2 = b
        return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2, w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])

    def rotate(qv, vec):
        return Rotation.from_quat(qv[[1, 2, 3, 0]] / np.linalg.norm(qv)).apply(vec)

    def f(state, w, a):
        qv, vel = state[:4], state[4:7]
        dq = 0.5 * qmul(qv, np.array([0.0, *w]))
        return np.concatenate([dq, rotate(qv, a) + g, vel])

    # Classic RK4 with step 2Δt; the middle IMU sample is the midpoint evaluation.
    state = np.concatenate([gt[0, 4:8], v, p])
    for k in range(0, len(stamps) - 2, 2):
        w0, w1, w2 = gyro[k], gyro[k + 1], gyro[k + 2]
        a0, a1, a2 = accel[k], accel[k + 1], accel[k + 2]
        k1 = f(state, w0, a0)
        k2 = f(state + 0.5 * h * k1, w1, a1)
        k3 = f(state + 0.5 * h * k2, w1, a1)
        k4 = f(state + h * k3, w2, a2)
        state = state + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        state[:4] /= np.linalg.norm(state[:4])
    p = state[7:10]
    q = Rotation.from_quat(state[[1, 2, 3, 0]])
    final = gt[len(stamps) - 1 - ((len(stamps) - 1) % 2)]
    position_error = np.linalg.norm(p - final[1:4])
    angle_error_deg = np.degrees((Rotation.from_quat(final[[5, 6, 7, 4]]).inv() * q).magnitude())
    assert position_error < 1e-3, position_error
    assert angle_error_deg < 0.01, angle_error_deg
