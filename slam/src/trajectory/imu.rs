//! IMU residuals of TRGS-SLAM (§3, the two-stage IMU loss) against a camera pose spline.
//!
//! At an IMU stamp t_imu the spline is read at camera time t = t_imu − `timeshift_cam_imu`
//! (Kalibr: t_imu = t_cam + shift). With the camera–IMU extrinsic (R_ci, r) = camera_from_imu
//! (r: the IMU origin in the camera frame), the spline's R_wc, ω, ω̇ (camera frame) and a
//! (camera centre, world):
//! - gyroscope r_g = ω_meas − (R_ciᵀ·ω + b_g);
//! - accelerometer r_a = a_meas − (R_wiᵀ·(s·a + R_wc·l − g) + b_a), R_wi = R_wc·R_ci, with the
//!   lever-arm acceleration l = ω̇ × r + ω × (ω × r) (metric, so unscaled) and s the scale that
//!   takes the spline to metres (the brief's s·a_imu with the lever arm known in metres);
//! - g = 9.80665·R_g·(0, 0, −1), the gravity direction parameterised minimally by the rotation
//!   R_g perturbed as R_g ← R_g·Exp((δ_x, δ_y, 0)) (two degrees of freedom);
//! - bias random walk between bias states k and k + 1: (b_{k+1} − b_k)/(σ_b·√Δt_k).
//!
//! Residuals are normalised by the discrete Kalibr noise σ_d = σ_c·factor/√Δt (Δt the IMU
//! sample period, factor TRGS's `imu_noise_factor`), so with the true trajectory, biases, scale 1
//! and gravity they are white with unit variance. Jacobians: rotation control points
//! R_k ← R_k·Exp(δ_k), positions additive, biases additive, scale additive, gravity as above.
//! The loss ([`ImuLoss`]) is w_g·mean|r_g|² (+ w_a·mean|r_a|² after IMU initialisation) +
//! w_b·Σ|r_b|²; the official code uses the mean of unnormalised residual norms instead, with the
//! same weights (accel 1e-4, gyro 1e-2) and the noise factor 10.

use super::bspline::{UniformPoseSpline, ORDER};
use super::so3::hat;
use super::{Result, TrajectoryError};
use isotherm_sequence::{CameraCalibration, ImuCalibration, ImuSample, Pose};
use nalgebra::{Matrix3, Matrix3x2, Rotation3, Vector3};

/// Standard gravity, m/s².
pub const GRAVITY_M_S2: f64 = 9.80665;
/// TRGS-SLAM's inflation of the calibrated noise densities (`imu_noise_factor`).
pub const TRGS_IMU_NOISE_FACTOR: f64 = 10.0;

/// Gyroscope and accelerometer biases.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ImuBiases {
    /// Gyroscope bias, rad/s.
    pub gyro_rad_s: Vector3<f64>,
    /// Accelerometer bias, m/s².
    pub accel_m_s2: Vector3<f64>,
}

/// Biases valid from `timestamp_ns` (IMU clock) until the next state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BiasState {
    /// Start of validity, ns (IMU clock).
    pub timestamp_ns: i64,
    /// The biases.
    pub biases: ImuBiases,
}

/// Gravity direction in the world, a rotation of (0, 0, −1) (two degrees of freedom).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GravityDirection {
    world_from_gravity: Rotation3<f64>,
}

impl Default for GravityDirection {
    fn default() -> Self {
        Self::down()
    }
}

impl GravityDirection {
    /// Gravity along −z (the world convention).
    pub fn down() -> Self {
        Self { world_from_gravity: Rotation3::identity() }
    }

    /// Gravity along `direction` (any non-zero length).
    pub fn from_direction(direction: &Vector3<f64>) -> Result<Self> {
        let norm = direction.norm();
        if !(norm > 0.0 && norm.is_finite()) {
            return Err(TrajectoryError::Imu(format!("gravity direction must be non-zero and finite, found {direction:?}")));
        }
        let down = Vector3::new(0.0, 0.0, -1.0);
        let world_from_gravity = Rotation3::rotation_between(&down, &(direction / norm))
            .unwrap_or_else(|| Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI));
        Ok(Self { world_from_gravity })
    }

    /// Unit direction of gravity in the world.
    pub fn direction(&self) -> Vector3<f64> {
        self.world_from_gravity * Vector3::new(0.0, 0.0, -1.0)
    }

    /// Gravity vector g, m/s².
    pub fn gravity_m_s2(&self) -> Vector3<f64> {
        self.direction() * GRAVITY_M_S2
    }

    /// R_g ← R_g·Exp((δ_x, δ_y, 0)).
    pub fn perturbed(&self, delta_rad: &[f64; 2]) -> Self {
        let step = super::so3::exp(&Vector3::new(delta_rad[0], delta_rad[1], 0.0));
        Self { world_from_gravity: super::so3::renormalize(&(self.world_from_gravity * step)) }
    }

    /// ∂g/∂(δ_x, δ_y), m/s² per rad: −G·R_g·(0, 0, −1)^ restricted to its first two columns.
    pub fn gravity_jacobian(&self) -> Matrix3x2<f64> {
        let full = -(self.world_from_gravity.matrix() * hat(&Vector3::new(0.0, 0.0, -1.0))) * GRAVITY_M_S2;
        full.fixed_columns::<2>(0).into_owned()
    }
}

/// Scale and gravity: the states the accelerometer needs after IMU initialisation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuState {
    /// Metres per spline unit (1 for a metric spline).
    pub scale: f64,
    /// Gravity direction.
    pub gravity: GravityDirection,
}

impl Default for ImuState {
    fn default() -> Self {
        Self { scale: 1.0, gravity: GravityDirection::down() }
    }
}

/// The camera–IMU extrinsic and clock offset.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuExtrinsics {
    /// Maps IMU-frame points into the camera frame.
    pub camera_from_imu: Pose,
    /// Kalibr `timeshift_cam_imu`: t_imu = t_cam + shift, s.
    pub timeshift_cam_imu_s: f64,
}

impl ImuExtrinsics {
    /// The extrinsic of a Kalibr camera entry.
    pub fn from_calibration(camera: &CameraCalibration) -> Self {
        Self { camera_from_imu: camera.camera_from_imu(), timeshift_cam_imu_s: camera.timeshift_cam_imu }
    }
}

/// Discrete noise of the IMU residuals.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuNoise {
    /// Gyroscope white noise per sample, rad/s.
    pub gyro_sigma_rad_s: f64,
    /// Accelerometer white noise per sample, m/s².
    pub accel_sigma_m_s2: f64,
    /// Gyroscope bias random walk density, rad/s²/√Hz.
    pub gyro_random_walk: f64,
    /// Accelerometer bias random walk density, m/s³/√Hz.
    pub accel_random_walk: f64,
}

impl ImuNoise {
    /// σ_d = σ_c·noise_factor/√Δt with Δt = 1/update_rate (TRGS: noise_factor 10; 1 for the
    /// calibrated noise). The random walks are scaled by the same factor.
    pub fn from_calibration(imu: &ImuCalibration, noise_factor: f64) -> Result<Self> {
        let densities =
            [imu.gyroscope_noise_density, imu.accelerometer_noise_density, imu.gyroscope_random_walk, imu.accelerometer_random_walk];
        if !(imu.update_rate > 0.0
            && imu.update_rate.is_finite()
            && noise_factor > 0.0
            && densities.iter().all(|d| *d > 0.0 && d.is_finite()))
        {
            return Err(TrajectoryError::Imu(format!(
                "need a positive rate, noise factor and noise densities, found rate {} Hz, factor {noise_factor}, densities {densities:?}",
                imu.update_rate
            )));
        }
        let root_rate = imu.update_rate.sqrt();
        Ok(Self {
            gyro_sigma_rad_s: imu.gyroscope_noise_density * noise_factor * root_rate,
            accel_sigma_m_s2: imu.accelerometer_noise_density * noise_factor * root_rate,
            gyro_random_walk: imu.gyroscope_random_walk * noise_factor,
            accel_random_walk: imu.accelerometer_random_walk * noise_factor,
        })
    }
}

/// Normalised gyroscope and accelerometer residuals of one IMU sample with their Jacobians
/// (all already divided by the noise σ).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuResidual {
    /// r_g/σ_g.
    pub gyro: Vector3<f64>,
    /// r_a/σ_a.
    pub accel: Vector3<f64>,
    /// First of the 4 active control points.
    pub first_control_point: usize,
    /// ∂(r_g/σ_g)/∂δ_k (rotation control points).
    pub gyro_wrt_rotation: [Matrix3<f64>; ORDER],
    /// ∂(r_a/σ_a)/∂δ_k.
    pub accel_wrt_rotation: [Matrix3<f64>; ORDER],
    /// ∂(r_a/σ_a)/∂p_k.
    pub accel_wrt_position: [Matrix3<f64>; ORDER],
    /// ∂(r_g/σ_g)/∂b_g (= −I/σ_g).
    pub gyro_wrt_gyro_bias: Matrix3<f64>,
    /// ∂(r_a/σ_a)/∂b_a (= −I/σ_a).
    pub accel_wrt_accel_bias: Matrix3<f64>,
    /// ∂(r_a/σ_a)/∂s.
    pub accel_wrt_scale: Vector3<f64>,
    /// ∂(r_a/σ_a)/∂(δ_x, δ_y) of the gravity direction.
    pub accel_wrt_gravity: Matrix3x2<f64>,
}

/// The residuals of one IMU sample against the spline.
pub fn imu_residual(
    spline: &UniformPoseSpline,
    sample: &ImuSample,
    biases: &ImuBiases,
    state: &ImuState,
    extrinsics: &ImuExtrinsics,
    noise: &ImuNoise,
) -> Result<ImuResidual> {
    let e = spline.evaluate_with_jacobians(sample.timestamp_ns, -extrinsics.timeshift_cam_imu_s)?;
    let (s, j) = (&e.sample, &e.jacobians);
    let r_ci_t = extrinsics.camera_from_imu.rotation.to_rotation_matrix().matrix().transpose();
    let lever = extrinsics.camera_from_imu.translation.vector;
    let r_wc_t = s.world_from_camera.rotation.to_rotation_matrix().matrix().transpose();
    let (omega, alpha) = (s.angular_velocity_in_camera_rad_s, s.angular_acceleration_in_camera_rad_s2);
    let lever_acceleration = alpha.cross(&lever) + omega.cross(&omega.cross(&lever));
    let gravity = state.gravity.gravity_m_s2();
    let q = r_wc_t * (s.acceleration_in_world_m_s2 * state.scale - gravity);
    let predicted_accel = r_ci_t * (q + lever_acceleration) + biases.accel_m_s2;
    let predicted_gyro = r_ci_t * omega + biases.gyro_rad_s;
    let (inv_g, inv_a) = (1.0 / noise.gyro_sigma_rad_s, 1.0 / noise.accel_sigma_m_s2);
    // ∂l/∂ω and ∂l/∂ω̇ of the lever-arm acceleration.
    let lever_wrt_omega = -hat(&omega.cross(&lever)) - hat(&omega) * hat(&lever);
    let lever_wrt_alpha = -hat(&lever);
    let world_to_imu = r_ci_t * r_wc_t;
    Ok(ImuResidual {
        gyro: (sample.gyro_rad_s - predicted_gyro) * inv_g,
        accel: (sample.accel_m_s2 - predicted_accel) * inv_a,
        first_control_point: j.first_control_point,
        gyro_wrt_rotation: std::array::from_fn(|k| -(r_ci_t * j.angular_velocity_wrt_rotation[k]) * inv_g),
        accel_wrt_rotation: std::array::from_fn(|k| {
            -(r_ci_t
                * (hat(&q) * j.rotation_wrt_rotation[k]
                    + lever_wrt_omega * j.angular_velocity_wrt_rotation[k]
                    + lever_wrt_alpha * j.angular_acceleration_wrt_rotation[k]))
                * inv_a
        }),
        accel_wrt_position: std::array::from_fn(|k| -world_to_imu * (state.scale * j.acceleration_weights_per_s2[k] * inv_a)),
        gyro_wrt_gyro_bias: -Matrix3::identity() * inv_g,
        accel_wrt_accel_bias: -Matrix3::identity() * inv_a,
        accel_wrt_scale: -(world_to_imu * s.acceleration_in_world_m_s2) * inv_a,
        accel_wrt_gravity: (world_to_imu * state.gravity.gravity_jacobian()) * inv_a,
    })
}

/// Normalised bias random-walk residual between two bias states; its Jacobians are
/// ∂/∂b_later = +I/σ and ∂/∂b_earlier = −I/σ with the σ fields below.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BiasRandomWalkResidual {
    /// (b_g,later − b_g,earlier)/σ_g.
    pub gyro: Vector3<f64>,
    /// (b_a,later − b_a,earlier)/σ_a.
    pub accel: Vector3<f64>,
    /// σ_g = gyro random walk·√Δt, rad/s.
    pub gyro_sigma_rad_s: f64,
    /// σ_a = accel random walk·√Δt, m/s².
    pub accel_sigma_m_s2: f64,
}

/// The random-walk residual between consecutive bias states (`later` strictly after `earlier`).
pub fn bias_random_walk_residual(earlier: &BiasState, later: &BiasState, noise: &ImuNoise) -> Result<BiasRandomWalkResidual> {
    let dt_s = (later.timestamp_ns - earlier.timestamp_ns) as f64 * 1e-9;
    if !(dt_s > 0.0) {
        return Err(TrajectoryError::Imu(format!("bias states must be in increasing time, found Δt = {dt_s} s")));
    }
    let (gyro_sigma_rad_s, accel_sigma_m_s2) = (noise.gyro_random_walk * dt_s.sqrt(), noise.accel_random_walk * dt_s.sqrt());
    Ok(BiasRandomWalkResidual {
        gyro: (later.biases.gyro_rad_s - earlier.biases.gyro_rad_s) / gyro_sigma_rad_s,
        accel: (later.biases.accel_m_s2 - earlier.biases.accel_m_s2) / accel_sigma_m_s2,
        gyro_sigma_rad_s,
        accel_sigma_m_s2,
    })
}

/// Which IMU terms the loss uses (TRGS's two stages).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ImuStage {
    /// Before IMU initialisation (scale and gravity unknown): gyroscope only.
    GyroOnly,
    /// After it: gyroscope and accelerometer.
    GyroAndAccel,
}

/// Loss weights (TRGS defaults: accel 1e-4, gyro 1e-2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuLossWeights {
    /// Weight of mean |r_a/σ_a|².
    pub accel: f64,
    /// Weight of mean |r_g/σ_g|².
    pub gyro: f64,
    /// Weight of Σ|r_b|² over consecutive bias states.
    pub bias_random_walk: f64,
}

impl Default for ImuLossWeights {
    fn default() -> Self {
        Self { accel: 1e-4, gyro: 1e-2, bias_random_walk: 1.0 }
    }
}

/// The IMU loss and its parts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuLossValue {
    /// Weighted sum of the parts below.
    pub total: f64,
    /// mean |r_g/σ_g|².
    pub gyro_mean_square: f64,
    /// mean |r_a/σ_a|² (0 in [`ImuStage::GyroOnly`]).
    pub accel_mean_square: f64,
    /// Σ|r_b|² over consecutive bias states.
    pub bias_random_walk: f64,
}

/// The two-stage IMU loss.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuLoss {
    /// Weights.
    pub weights: ImuLossWeights,
    /// Gyro only, or gyro and accel.
    pub stage: ImuStage,
}

/// The bias state in force at `timestamp_ns`: the latest one not after it, else the first.
fn bias_at(states: &[BiasState], timestamp_ns: i64) -> &ImuBiases {
    let after = states.partition_point(|s| s.timestamp_ns <= timestamp_ns);
    &states[after.saturating_sub(1)].biases
}

impl ImuLoss {
    /// Evaluates the loss over `samples` (each must map into the spline's range) with the bias
    /// states in force at each sample (non-empty, increasing times).
    pub fn evaluate(
        &self,
        spline: &UniformPoseSpline,
        samples: &[ImuSample],
        bias_states: &[BiasState],
        state: &ImuState,
        extrinsics: &ImuExtrinsics,
        noise: &ImuNoise,
    ) -> Result<ImuLossValue> {
        if samples.is_empty() || bias_states.is_empty() {
            return Err(TrajectoryError::Imu("the loss needs IMU samples and at least one bias state".into()));
        }
        let (mut gyro, mut accel) = (0.0, 0.0);
        for sample in samples {
            let r = imu_residual(spline, sample, bias_at(bias_states, sample.timestamp_ns), state, extrinsics, noise)?;
            gyro += r.gyro.norm_squared();
            accel += r.accel.norm_squared();
        }
        let mut bias_random_walk = 0.0;
        for pair in bias_states.windows(2) {
            let r = bias_random_walk_residual(&pair[0], &pair[1], noise)?;
            bias_random_walk += r.gyro.norm_squared() + r.accel.norm_squared();
        }
        let n = samples.len() as f64;
        let gyro_mean_square = gyro / n;
        let accel_mean_square = if self.stage == ImuStage::GyroAndAccel { accel / n } else { 0.0 };
        Ok(ImuLossValue {
            total: self.weights.gyro * gyro_mean_square
                + self.weights.accel * accel_mean_square
                + self.weights.bias_random_walk * bias_random_walk,
            gyro_mean_square,
            accel_mean_square,
            bias_random_walk,
        })
    }
}

#[cfg(test)]
#[path = "imu_tests.rs"]
mod tests;
