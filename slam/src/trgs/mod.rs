//! TRGS-SLAM, the thermal-inertial system (being built): Carmichael et al., "TRGS-SLAM"
//! (2026), a 3D Gaussian splatting SLAM on raw microbolometer images with a continuous-time
//! trajectory and an IMU.
//!
//! What exists, and where:
//! - the continuous-time trajectory (cubic B-spline of `world_from_camera`, its fit to poses and
//!   extension by prediction) and the two-stage IMU loss: [`crate::trajectory`];
//! - the microbolometer-aware render (τ blur, rolling shutter, FPN and intensity splines):
//!   [`crate::microbolometer`];
//! - the analytic IMU initialisation (§4: gravity direction, scale, gyroscope and accelerometer
//!   biases from the visual spline and the IMU samples, with a degeneracy test so that it can be
//!   retried when the motion excites too little): [`imu_init`]. In brief, with R_wi = R_wc·R_ci,
//!   the lever-arm acceleration l = ω̇ × r + ω × (ω × r) and the spline acceleration a:
//!   b_g = mean(ω_meas − R_ciᵀ·ω); R_wi·a_meas − R_wc·l = s·a − g + R_wi·b_a solved linearly
//!   for (s, g, b_a); then Gauss–Newton on (s, 2-dof gravity direction, b_a) with |g| = 9.80665,
//!   per sample or on the equations summed over windows of samples (an integrated model that
//!   averages out the acceleration noise of a spline fitted to jittery poses).
//!
//! - the view-diversity opacity reset (§4: the second moment of each Gaussian's viewing
//!   directions; ln κ > 8 resets its opacity): [`view_diversity`].
//!
//! Not yet here: tracking and mapping loops, keyframing, relocalisation, and the system's
//! life cycle ([`crate::system`]).

pub mod imu_init;
pub mod view_diversity;

pub use imu_init::{
    initialise, linear_solution, ImuInitConditioning, ImuInitError, ImuInitOptions, ImuInitialisation, LinearSolution, WorldAlignment,
};
pub use view_diversity::{ViewDiversity, ViewDiversityParams};
