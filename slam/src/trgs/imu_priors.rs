//! Zero-mean Gaussian priors on the IMU biases in the analytic initialisation (step 9 of
//! [`super`]'s documentation).
//!
//! Why: the accelerometer bias and the gravity direction are told apart only by how the IMU's
//! orientation changes over the span. On a tracked walk the visual trajectory's errors are far
//! larger than the IMU's white noise, and the solution trades one for the other: on the medium
//! indoor walk (10 s, BENCHMARKS.md, TRGS-SLAM, "the bias prior") gravity came out 3.46° off and
//! b_a 0.62 m/s² off — 9.81·sin 3.46° = 0.59 m/s², the tilt absorbed into the bias. Mapping then
//! pulls b_a to zero (the bias loss, `mapping.bias_accel_weight`) while the tilt stays in the
//! world alignment: an unmodelled horizontal 0.6 m/s² that runs the speed away. The tilt itself
//! comes from the tracked rotations (bent by ±2° over the 10 s by the gyroscope, whose bias is
//! held at zero before the initialisation); on the ground truth the solve is within 0.14°. The
//! official code weighs a b_a prior of precision 1e5 (σ ≈ 3.2 mm/s² in its units) into the same
//! solve; with σ = 3 mm/s² the walk's tilt is 2.26° and b_a 0.13 m/s².
//!
//! The priors, in the white-noise-normalised units of the refinement (σ_a, σ_g per sample):
//! - accelerometer, cost |b_a|²/σ_pa²: in the linear stage (unweighted rows, each of noise
//!   variance σ_a²·Σw²) the normal matrix's b_a block gains σ_a²·mean(Σw²)/σ_pa²·I; in the
//!   Gauss–Newton refinement H gains I/σ_pa² and the gradient b_a/σ_pa². The conditioning of
//!   step 4 includes the prior, so a prior makes a yaw-only motion well-posed (its bias then
//!   stays at the prior's zero along the rotation axis).
//! - gyroscope, cost |b_g|²/σ_pg²: the closed form of step 1 becomes the ridge estimate
//!   b_g = Σ_k d_k / (N + σ_g²/σ_pg²), d_k = ω_meas,k − R_ciᵀ·ω_k.
//!
//! σ = ∞ (the default of [`super::ImuInitOptions`]) is no prior: every formula reduces to the
//! unregularised one exactly.

use nalgebra::{SMatrix, SVector, Vector3};

/// Unknowns of the linear stage and the index of its first bias unknown.
const LINEAR_BIAS_START: usize = 4;
/// Index of the refinement's first bias unknown.
const REFINED_BIAS_START: usize = 3;

/// Zero-mean priors on the biases, 1σ per axis (∞: none).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct BiasPriors {
    /// Accelerometer bias prior σ, m/s².
    pub accel_sigma_m_s2: f64,
    /// Gyroscope bias prior σ, rad/s.
    pub gyro_sigma_rad_s: f64,
}

impl BiasPriors {
    /// The accelerometer prior's precision in the normalised units of the refinement, 1/σ_pa².
    pub fn accel_precision(&self) -> f64 {
        precision(self.accel_sigma_m_s2)
    }

    /// The linear stage's ridge on the b_a block: σ_a²·mean noise weight/σ_pa² (see the module
    /// documentation; 0 without a prior).
    pub fn linear_ridge(&self, accel_sigma_m_s2: f64, mean_noise_weight_sq: f64) -> f64 {
        accel_sigma_m_s2 * accel_sigma_m_s2 * mean_noise_weight_sq * self.accel_precision()
    }

    /// The gyroscope bias of step 1 with the prior: Σ d_k / (N + σ_g²/σ_pg²).
    pub fn gyro_bias(&self, sum_differences_rad_s: &Vector3<f64>, count: f64, gyro_sigma_rad_s: f64) -> Vector3<f64> {
        sum_differences_rad_s / (count + gyro_sigma_rad_s * gyro_sigma_rad_s * precision(self.gyro_sigma_rad_s))
    }

    /// 1σ of that gyroscope bias per axis (white noise and prior): σ_g/√(N + σ_g²/σ_pg²).
    pub fn gyro_bias_sigma(&self, count: f64, gyro_sigma_rad_s: f64) -> f64 {
        gyro_sigma_rad_s / (count + gyro_sigma_rad_s * gyro_sigma_rad_s * precision(self.gyro_sigma_rad_s)).sqrt()
    }
}

/// 1/σ², 0 for σ = ∞.
fn precision(sigma: f64) -> f64 {
    if sigma.is_finite() {
        1.0 / (sigma * sigma)
    } else {
        0.0
    }
}

/// Adds the linear stage's ridge to its normal matrix's b_a block (zero prior mean: the
/// right-hand side is unchanged).
pub(super) fn add_linear_ridge<const N: usize>(h: &mut SMatrix<f64, N, N>, ridge: f64) {
    for i in LINEAR_BIAS_START..LINEAR_BIAS_START + 3 {
        h[(i, i)] += ridge;
    }
}

/// Adds the accelerometer prior to the refinement's normal equations at bias `accel_m_s2`:
/// H += I/σ², gradient += b_a/σ² (the derivatives of ½·|b_a|²/σ² scaled as the data's).
pub(super) fn add_refinement_prior<const N: usize>(
    h: &mut SMatrix<f64, N, N>,
    gradient: &mut SVector<f64, N>,
    accel_m_s2: &Vector3<f64>,
    priors: &BiasPriors,
) {
    let p = priors.accel_precision();
    for axis in 0..3 {
        h[(REFINED_BIAS_START + axis, REFINED_BIAS_START + axis)] += p;
        gradient[REFINED_BIAS_START + axis] += p * accel_m_s2[axis];
    }
}
