//! IMU measurements from the trajectory's exact derivatives, with Kalibr-convention noise.
//!
//! The IMU rides rigidly with the camera: world_from_imu = world_from_camera·camera_from_imu.
//! Its specific force is a_b = R_world_from_imuᵀ·(a_world − g) with g = (0, 0, −9.80665) and
//! a_world the acceleration of the IMU origin (including α×r and ω×(ω×r) lever-arm terms);
//! its angular velocity is ω_b = R_camera_from_imuᵀ·ω_camera. Noise per axis (Kalibr):
//! white σ_d = σ_c/√Δt, bias random walk b_{k+1} = b_k + σ_b·√Δt·N(0, 1); measured =
//! (I + M)·true + b + n with M = diag(scale) + misalignment (off-diagonal, symmetric part).
//! Samples are stamped on the IMU clock, which is the simulation time; the camera clock is
//! t_cam = t_imu − timeshift (Kalibr's sign), see [`ImuConfig::true_timeshift_s`].

use crate::error::{Result, SimError};
use crate::rng::{RandomStream, Stream};
use crate::trajectory::Trajectory;
use isotherm_sequence::{BodyState, ImuSample, Pose};
use nalgebra::{Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// Standard gravity, m/s².
pub const GRAVITY_M_S2: f64 = 9.80665;

/// `[imu]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImuConfig {
    /// Whether to simulate the IMU.
    #[serde(default = "yes")]
    pub enabled: bool,
    /// Sample rate, Hz.
    #[serde(default = "d_rate")]
    pub rate_hz: f64,
    /// Gyro white noise density, rad/s/√Hz.
    #[serde(default = "d_gn")]
    pub gyroscope_noise_density: f64,
    /// Gyro bias random walk, rad/s²/√Hz.
    #[serde(default = "d_gw")]
    pub gyroscope_random_walk: f64,
    /// Accel white noise density, m/s²/√Hz.
    #[serde(default = "d_an")]
    pub accelerometer_noise_density: f64,
    /// Accel bias random walk, m/s³/√Hz.
    #[serde(default = "d_aw")]
    pub accelerometer_random_walk: f64,
    /// Initial gyro bias, rad/s.
    #[serde(default = "d_gb")]
    pub gyroscope_bias_rad_s: [f64; 3],
    /// Initial accel bias, m/s².
    #[serde(default = "d_ab")]
    pub accelerometer_bias_m_s2: [f64; 3],
    /// Gyro scale errors (fractions) per axis.
    #[serde(default)]
    pub gyroscope_scale: [f64; 3],
    /// Gyro misalignment (xy, xz, yz), rad.
    #[serde(default)]
    pub gyroscope_misalignment: [f64; 3],
    /// Accel scale errors per axis.
    #[serde(default)]
    pub accelerometer_scale: [f64; 3],
    /// Accel misalignment (xy, xz, yz), rad.
    #[serde(default)]
    pub accelerometer_misalignment: [f64; 3],
    /// Rotation camera_from_imu, row-major 3×3 (default: IMU x forward, y left, z up).
    #[serde(default = "d_rot")]
    pub camera_from_imu_rotation: [[f64; 3]; 3],
    /// Position of the IMU origin in the camera frame, m.
    #[serde(default = "d_trans")]
    pub imu_in_camera_m: [f64; 3],
    /// Kalibr timeshift_cam_imu: t_imu = t_cam + shift, s. Written to `calibration.yaml`.
    #[serde(default)]
    pub timeshift_cam_imu_s: f64,
    /// A further camera–IMU offset in the data that the calibration does not report, s (a
    /// user's wrong calibration): the clocks really are t_imu = t_cam + timeshift_cam_imu_s +
    /// unmodelled_timeshift_s, while `calibration.yaml` says timeshift_cam_imu_s. Positive:
    /// every image is stamped this much earlier than the calibration implies.
    #[serde(default)]
    pub unmodelled_timeshift_s: f64,
    /// Intervals `[start_s, duration_s]` on the IMU clock with no measured samples (a driver
    /// gap): start ≤ t < start + duration is removed from `imu0/data.csv` and the bag; the
    /// bias walk and the ground truth go on.
    #[serde(default)]
    pub gaps: Vec<[f64; 2]>,
}

fn yes() -> bool {
    true
}
fn d_rate() -> f64 {
    200.0
}
fn d_gn() -> f64 {
    1.7e-4
}
fn d_gw() -> f64 {
    1.94e-5
}
fn d_an() -> f64 {
    2.0e-3
}
fn d_aw() -> f64 {
    3.0e-3
}
fn d_gb() -> [f64; 3] {
    [0.002, -0.001, 0.0015]
}
fn d_ab() -> [f64; 3] {
    [0.03, -0.02, 0.05]
}
fn d_rot() -> [[f64; 3]; 3] {
    [[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]]
}
fn d_trans() -> [f64; 3] {
    [0.015, 0.02, -0.01]
}

impl Default for ImuConfig {
    fn default() -> Self {
        toml::from_str("").unwrap_or_else(|_| unreachable!("all fields have defaults"))
    }
}

impl ImuConfig {
    /// Validates ranges.
    pub fn validate(&self) -> Result<()> {
        if !(self.rate_hz > 0.0 && self.rate_hz <= 10_000.0) {
            return Err(SimError::config("imu.rate_hz", format!("must be in (0, 10000], found {}", self.rate_hz)));
        }
        for (k, v) in [
            ("gyroscope_noise_density", self.gyroscope_noise_density),
            ("gyroscope_random_walk", self.gyroscope_random_walk),
            ("accelerometer_noise_density", self.accelerometer_noise_density),
            ("accelerometer_random_walk", self.accelerometer_random_walk),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(SimError::config(format!("imu.{k}"), format!("must be >= 0, found {v}")));
            }
        }
        let vectors = [
            self.gyroscope_bias_rad_s,
            self.accelerometer_bias_m_s2,
            self.gyroscope_scale,
            self.gyroscope_misalignment,
            self.accelerometer_scale,
            self.accelerometer_misalignment,
            self.imu_in_camera_m,
        ];
        if vectors.iter().flatten().chain([&self.timeshift_cam_imu_s]).any(|v| !v.is_finite()) {
            return Err(SimError::config("imu", "biases, scale, misalignment, lever arm and time shift must be finite"));
        }
        if !(self.unmodelled_timeshift_s.abs() <= 1.0) {
            return Err(SimError::config(
                "imu.unmodelled_timeshift_s",
                format!("must be in [-1, 1] s, found {}", self.unmodelled_timeshift_s),
            ));
        }
        for (i, &[start_s, duration_s]) in self.gaps.iter().enumerate() {
            if !(start_s.is_finite() && start_s >= 0.0 && duration_s.is_finite() && duration_s > 0.0) {
                return Err(SimError::config(
                    format!("imu.gaps[{i}]"),
                    format!("need [start_s >= 0, duration_s > 0], found [{start_s}, {duration_s}]"),
                ));
            }
        }
        let r = Matrix3::from_fn(|i, j| self.camera_from_imu_rotation[i][j]);
        if ((r * r.transpose()) - Matrix3::identity()).norm() > 1e-6 || (r.determinant() - 1.0).abs() > 1e-6 {
            return Err(SimError::config("imu.camera_from_imu_rotation", "must be a rotation matrix (orthonormal, det +1)"));
        }
        Ok(())
    }

    /// The Kalibr `imu0` entry of this IMU (`calibration.yaml`): its noise densities and rate.
    pub fn kalibr_calibration(&self) -> isotherm_sequence::ImuCalibration {
        isotherm_sequence::ImuCalibration {
            accelerometer_noise_density: self.accelerometer_noise_density,
            accelerometer_random_walk: self.accelerometer_random_walk,
            gyroscope_noise_density: self.gyroscope_noise_density,
            gyroscope_random_walk: self.gyroscope_random_walk,
            update_rate: self.rate_hz,
            rostopic: isotherm_sequence::layout::IMU0_TOPIC.into(),
        }
    }

    /// The true clock offset of the data: t_imu = t_cam + this (the calibrated shift plus the
    /// unmodelled one).
    pub fn true_timeshift_s(&self) -> f64 {
        self.timeshift_cam_imu_s + self.unmodelled_timeshift_s
    }

    /// camera_from_imu as an isometry.
    pub fn camera_from_imu(&self) -> Pose {
        let r = Matrix3::from_fn(|i, j| self.camera_from_imu_rotation[i][j]);
        Pose::from_parts(
            Translation3::from(Vector3::from(self.imu_in_camera_m)),
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r)),
        )
    }
}

/// Noise-free and measured IMU streams plus the ground-truth body states.
pub struct ImuSimulation {
    /// Measured samples (those in [`ImuConfig::gaps`] left out).
    pub measured: Vec<ImuSample>,
    /// Noise- and bias-free samples.
    pub clean: Vec<ImuSample>,
    /// Ground-truth body states.
    pub body: Vec<BodyState>,
}

fn error_matrix(scale: [f64; 3], mis: [f64; 3]) -> Matrix3<f64> {
    Matrix3::new(1.0 + scale[0], mis[0], mis[1], mis[0], 1.0 + scale[1], mis[2], mis[1], mis[2], 1.0 + scale[2])
}

/// Simulates the IMU over [0, duration].
pub fn simulate(config: &ImuConfig, trajectory: &Trajectory, duration_s: f64, seed: u64) -> ImuSimulation {
    let dt = 1.0 / config.rate_hz;
    let n = (duration_s * config.rate_hz + 1e-9).floor() as usize + 1;
    let camera_from_imu = config.camera_from_imu();
    let r_ci = camera_from_imu.rotation;
    let lever_in_camera = camera_from_imu.translation.vector;
    let gravity = Vector3::new(0.0, 0.0, -GRAVITY_M_S2);
    let streams = [Stream::GyroWhite, Stream::GyroBias, Stream::AccelWhite, Stream::AccelBias].map(|s| RandomStream::new(seed, s));
    let draw = |s: RandomStream, k: usize| {
        Vector3::new(s.substream(0).normal(k as u64), s.substream(1).normal(k as u64), s.substream(2).normal(k as u64))
    };
    let (gyro_m, accel_m) = (
        error_matrix(config.gyroscope_scale, config.gyroscope_misalignment),
        error_matrix(config.accelerometer_scale, config.accelerometer_misalignment),
    );
    let mut gyro_bias = Vector3::from(config.gyroscope_bias_rad_s);
    let mut accel_bias = Vector3::from(config.accelerometer_bias_m_s2);
    let (mut measured, mut clean, mut body) = (Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n));
    for k in 0..n {
        let t = k as f64 * dt;
        let timestamp_ns = isotherm_sequence::seconds_to_ns(t);
        let s = trajectory.sample(t);
        let r_wc = s.world_from_camera.rotation;
        let omega_w = r_wc * s.angular_velocity_in_camera_rad_s;
        let alpha_w = r_wc * s.angular_acceleration_in_camera_rad_s2;
        let lever_w = r_wc * lever_in_camera;
        let accel_w = s.acceleration_in_world_m_s2 + alpha_w.cross(&lever_w) + omega_w.cross(&omega_w.cross(&lever_w));
        let world_from_imu = s.world_from_camera * camera_from_imu;
        let gyro_true = r_ci.inverse() * s.angular_velocity_in_camera_rad_s;
        let accel_true = world_from_imu.rotation.inverse() * (accel_w - gravity);
        clean.push(ImuSample { timestamp_ns, gyro_rad_s: gyro_true, accel_m_s2: accel_true });
        body.push(BodyState {
            timestamp_ns,
            world_from_body: world_from_imu,
            velocity_in_world_m_s: s.velocity_in_world_m_s + omega_w.cross(&lever_w),
            gyro_bias_rad_s: gyro_bias,
            accel_bias_m_s2: accel_bias,
        });
        let gyro = gyro_m * gyro_true + gyro_bias + draw(streams[0], k) * (config.gyroscope_noise_density / dt.sqrt());
        let accel = accel_m * accel_true + accel_bias + draw(streams[2], k) * (config.accelerometer_noise_density / dt.sqrt());
        if !crate::dropouts::in_imu_gap(&config.gaps, timestamp_ns) {
            measured.push(ImuSample { timestamp_ns, gyro_rad_s: gyro, accel_m_s2: accel });
        }
        gyro_bias += draw(streams[1], k) * (config.gyroscope_random_walk * dt.sqrt());
        accel_bias += draw(streams[3], k) * (config.accelerometer_random_walk * dt.sqrt());
    }
    ImuSimulation { measured, clean, body }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::TrajectoryConfig;

    fn orbit() -> Trajectory {
        let config: TrajectoryConfig = toml::from_str(
            "speed = \"fast\"\n[orbit]\ncenter_m = [0.0, 0.0, 0.9]\nradius_m = 2.0\nheight_m = 1.5\nperiod_s = 10.0\n[handheld]\n",
        )
        .unwrap();
        Trajectory::new(&config, 5, None).unwrap()
    }

    #[test]
    fn gaps_remove_exactly_their_samples_and_leave_the_rest_and_the_ground_truth_unchanged() {
        let trajectory = orbit();
        let plain = ImuConfig { rate_hz: 400.0, ..ImuConfig::default() };
        let gapped = ImuConfig { gaps: vec![[0.5, 0.5], [1.6, 0.1]], ..plain.clone() };
        let (a, b) = (simulate(&plain, &trajectory, 2.0, 9), simulate(&gapped, &trajectory, 2.0, 9));
        assert_eq!(a.measured.len(), 801);
        assert_eq!(b.measured.len(), 801 - 200 - 40, "0.5 s and 0.1 s at 400 Hz");
        let in_gap = |t_ns: i64| (500_000_000..1_000_000_000).contains(&t_ns) || (1_600_000_000..1_700_000_000).contains(&t_ns);
        let kept: Vec<&ImuSample> = a.measured.iter().filter(|m| !in_gap(m.timestamp_ns)).collect();
        assert_eq!(kept.len(), b.measured.len());
        for (x, y) in kept.iter().zip(&b.measured) {
            assert_eq!((x.timestamp_ns, x.gyro_rad_s, x.accel_m_s2), (y.timestamp_ns, y.gyro_rad_s, y.accel_m_s2));
        }
        assert_eq!(b.measured.iter().filter(|m| m.timestamp_ns >= 500_000_000).map(|m| m.timestamp_ns).next(), Some(1_000_000_000));
        assert_eq!((b.clean.len(), b.body.len()), (801, 801), "ground truth complete");
        assert_eq!(a.body.last().map(|s| s.gyro_bias_rad_s), b.body.last().map(|s| s.gyro_bias_rad_s), "the bias walk goes on");
    }

    #[test]
    fn new_keys_are_validated() {
        let bad_gap = ImuConfig { gaps: vec![[0.5, 0.5], [-1.0, 0.2]], ..ImuConfig::default() };
        let message = bad_gap.validate().unwrap_err().to_string();
        assert!(message.contains("imu.gaps[1]") && message.contains("[-1, 0.2]"), "{message}");
        let zero = ImuConfig { gaps: vec![[1.0, 0.0]], ..ImuConfig::default() };
        assert!(zero.validate().unwrap_err().to_string().contains("imu.gaps[0]"));
        let far = ImuConfig { unmodelled_timeshift_s: 2.0, ..ImuConfig::default() };
        assert!(far.validate().unwrap_err().to_string().contains("imu.unmodelled_timeshift_s"));
        let shifted = ImuConfig { timeshift_cam_imu_s: 0.002, unmodelled_timeshift_s: 0.005, ..ImuConfig::default() };
        assert!(shifted.validate().is_ok());
        assert!((shifted.true_timeshift_s() - 0.007).abs() < 1e-15);
    }
}
