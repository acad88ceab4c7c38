//! Continuous-time camera trajectory of TRGS-SLAM (§3): uniform cumulative cubic B-splines on
//! R³ × SO(3), their least-squares fit to sampled poses and the IMU residuals they feed.
//!
//! The trajectory is two uniform splines of order 4 sharing their knots: a position spline
//! p(t) = p_i + Σ_{j=1..3} B̃_j(u)·(p_{i+j} − p_{i+j−1}) and a rotation spline
//! R(t) = R_i·Π_{j=1..3} Exp(B̃_j(u)·Log(R_{i+j−1}⁻¹·R_{i+j})), u = (t − t_i)/Δt, with B̃ the
//! cumulative basis of the uniform cubic B-spline. Both are C², so a pose, a body angular
//! velocity and a world acceleration exist at every instant: every pixel row of a rolling-shutter
//! frame gets its own pose ([`bspline::UniformPoseSpline::poses_for_rows`]) and every IMU sample
//! is compared with the spline's derivatives ([`imu`]).
//!
//! Conventions, shared by every file here:
//! - the spline represents `world_from_camera` (camera optical frame x right, y down, z forward;
//!   world z up, gravity −z). The official TRGS code splines the camera before IMU
//!   initialisation and re-parameterises onto the IMU body afterwards; here the camera is kept
//!   throughout and the IMU is reached through the camera–IMU extrinsic (rotation and lever arm);
//! - time is the camera clock: timestamps are `i64` nanoseconds at the API and f64 seconds
//!   inside; an IMU stamp t_imu maps to camera time t_imu − `timeshift_cam_imu` (Kalibr:
//!   t_imu = t_cam + shift);
//! - rotation control points are perturbed on the right, R_k ← R_k·Exp(δ_k), position control
//!   points additively, p_k ← p_k + Δ_k; a spline rotation is perturbed the same way,
//!   R(t) ← R(t)·Exp(ε), so rotation Jacobians are ∂ε/∂δ_k.
//!
//! Files: [`se3`] (the SE(3) exponential and the left perturbation the rasterizer's pose
//! gradient is taken in), [`so3`] (Exp/Log/Jacobians), [`bspline`] (evaluation, derivatives, Jacobians,
//! extension), [`banded`] (the block-banded normal equations), [`fit`] (Levenberg–Marquardt fit
//! to poses), [`imu`] (gyroscope/accelerometer residuals, bias random walk, the two-stage loss).

pub mod banded;
pub mod bspline;
pub mod fit;
pub mod imu;
pub mod se3;
pub mod so3;
#[cfg(test)]
pub(crate) mod test_support;

pub use bspline::{ControlPoint, SplineEvaluation, SplineJacobians, SplineSample, UniformPoseSpline};
pub use fit::{extend_with_predictions, fit_spline, refine_control_points, FitOptions, FitReport, SplineFit};
pub use imu::{
    bias_random_walk_residual, imu_residual, BiasRandomWalkResidual, BiasState, GravityDirection, ImuBiases, ImuExtrinsics, ImuLoss,
    ImuLossValue, ImuLossWeights, ImuNoise, ImuResidual, ImuStage, ImuState,
};

use crate::error::SlamError;

/// An error of the continuous-time trajectory.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrajectoryError {
    /// A time the spline does not cover.
    #[error("time {timestamp_ns} ns {offset_s:+e} s is outside the spline's range [{start_ns}, {end_ns}] ns")]
    OutOfRange {
        /// The requested timestamp, ns.
        timestamp_ns: i64,
        /// The sub-nanosecond offset added to it, s.
        offset_s: f64,
        /// The first covered time, ns.
        start_ns: i64,
        /// The last covered time, ns.
        end_ns: i64,
    },
    /// Invalid construction parameters (knot interval, control point count).
    #[error("invalid spline: {0}")]
    InvalidSpline(String),
    /// A fit that cannot be posed or solved (no samples, unsorted times, singular equations).
    #[error("spline fit: {0}")]
    Fit(String),
    /// Invalid IMU inputs (calibration, sample period, bias states).
    #[error("IMU residuals: {0}")]
    Imu(String),
}

impl From<TrajectoryError> for SlamError {
    fn from(error: TrajectoryError) -> Self {
        SlamError::Invalid(error.to_string())
    }
}

/// Result alias of the trajectory module.
pub type Result<T> = std::result::Result<T, TrajectoryError>;
