//! The windowed equations of the IMU initialisation (steps 5–7 of [`super`]'s documentation):
//! box sums of consecutive samples, hat windows over the spline's positions, and hat windows
//! averaged over a box of centres. Each window's equation is Y_w = s·A_w − n_w·g + B_w·b_a
//! with the samples' weights w_k: n_w = Σ w_k, B_w = Σ w_k·R_wi,k, Y_w = Σ w_k·y_k, and A_w the
//! weighted acceleration (for hats: the second difference of positions it integrates to).

use super::{ImuInitError, SampleTerms};
use crate::trajectory::{ImuExtrinsics, UniformPoseSpline};
use isotherm_sequence::ImuSample;
use nalgebra::{Matrix3, Vector3};

/// Samples between the centres of the hats a box-smoothed window averages (20 ms at 400 Hz:
/// fine against the 0.5 s boxes it is used with, and 8× fewer spline evaluations than every
/// sample).
const BOX_STEP_SAMPLES: usize = 8;

/// Sums consecutive terms in windows of `size` (the last one may be shorter).
pub(super) fn windows(terms: &[SampleTerms], size: usize) -> Vec<SampleTerms> {
    terms
        .chunks(size.max(1))
        .map(|chunk| SampleTerms {
            count: chunk.iter().map(|t| t.count).sum(),
            noise_weight_sq: chunk.iter().map(|t| t.noise_weight_sq).sum(),
            world_from_imu: chunk.iter().map(|t| t.world_from_imu).sum(),
            acceleration: chunk.iter().map(|t| t.acceleration).sum(),
            rotated_specific_force_m_s2: chunk.iter().map(|t| t.rotated_specific_force_m_s2).sum(),
            gyro_difference_rad_s: chunk.iter().map(|t| t.gyro_difference_rad_s).sum(),
        })
        .collect()
}

/// The shape of the hat windows, in samples.
#[derive(Debug, Clone, Copy)]
pub(super) struct HatWindows {
    /// n: a hat spans 2n + 1 samples.
    pub half: usize,
    /// b: hats centred within ± b of the window's centre are averaged (0: one hat).
    pub box_half: usize,
    /// Between window centres (0: n, half-overlapping hats).
    pub stride: usize,
}

/// Hat windows (step 6): runs of 2n + 1 samples, k = 0…2n, centre c = n, weighted
/// w_k = Δt·(Δ − |t_k − t_c|) with Δ = (t_2n − t_0)/2 and Δt = Δ/n, so that Σ_k w_k·a(t_k) ≈
/// ∫ (Δ − |t − t_c|)·a(t) dt = p(t_0) − 2·p(t_c) + p(t_2n): the acceleration column is that
/// second difference of the spline's positions (no derivative of the spline), the other sums are
/// weighted by w_k. With a box (step 7) a window is the mean of the hats centred every
/// [`BOX_STEP_SAMPLES`] within ± b, symmetric about its centre: its weights and its second
/// difference are the hats' means.
/// Windows overlapping by half (the default stride) halved the gravity error in the unit test
/// with jitter (0.7° → 0.3°); their noise is then correlated, so the σ of step 4 is optimistic
/// by up to √2 (more with a shorter stride or a box).
pub(super) fn hat_windows(
    spline: &UniformPoseSpline,
    samples: &[ImuSample],
    terms: &[SampleTerms],
    shape: &HatWindows,
    extrinsics: &ImuExtrinsics,
) -> Result<Vec<SampleTerms>, ImuInitError> {
    let position = |sample: &ImuSample| {
        spline
            .sample_at(sample.timestamp_ns, -extrinsics.timeshift_cam_imu_s)
            .map(|s| s.world_from_camera.translation.vector)
            .map_err(|source| ImuInitError::SampleOutsideSpline { timestamp_ns: sample.timestamp_ns, source })
    };
    let half = shape.half.max(1);
    // Centres symmetric about the window's: 0, ±step, … up to ± b.
    let steps = (shape.box_half / BOX_STEP_SAMPLES) as isize;
    let offsets: Vec<isize> = (-steps..=steps).map(|i| i * BOX_STEP_SAMPLES as isize).collect();
    let share = 1.0 / offsets.len() as f64;
    let reach = half + steps.unsigned_abs() * BOX_STEP_SAMPLES;
    let stride = if shape.stride == 0 { half } else { shape.stride };
    let mut out = Vec::new();
    let mut weights = vec![0.0; 2 * reach + 1];
    for centre in (reach..samples.len().saturating_sub(reach)).step_by(stride) {
        weights.iter_mut().for_each(|w| *w = 0.0);
        let mut acceleration = Vector3::zeros();
        for offset in &offsets {
            let c = centre.checked_add_signed(*offset).unwrap_or(centre);
            let (first, mid, last) = (&samples[c - half], &samples[c], &samples[c + half]);
            acceleration += (position(first)? - 2.0 * position(mid)? + position(last)?) * share;
            let half_s = (last.timestamp_ns - first.timestamp_ns) as f64 * 1e-9 / 2.0;
            let dt_s = half_s / half as f64;
            for (k, sample) in samples[c - half..=c + half].iter().enumerate() {
                let weight = dt_s * (half_s - ((sample.timestamp_ns - mid.timestamp_ns) as f64 * 1e-9).abs()).max(0.0);
                weights[c - half + k + reach - centre] += weight * share;
            }
        }
        let mut w = SampleTerms {
            count: 0.0,
            noise_weight_sq: 0.0,
            world_from_imu: Matrix3::zeros(),
            acceleration,
            rotated_specific_force_m_s2: Vector3::zeros(),
            gyro_difference_rad_s: Vector3::zeros(),
        };
        for (weight, t) in weights.iter().zip(&terms[centre - reach..=centre + reach]) {
            w.count += weight;
            w.noise_weight_sq += weight * weight;
            w.world_from_imu += t.world_from_imu * *weight;
            w.rotated_specific_force_m_s2 += t.rotated_specific_force_m_s2 * *weight;
            w.gyro_difference_rad_s += t.gyro_difference_rad_s * *weight;
        }
        out.push(w);
    }
    Ok(out)
}

/// r² of the linear stage (step 8 of [`super`]'s documentation): its scale `forward_scale`
/// (IMU side on visual side) times the scale of the reverse regression (visual side on IMU
/// side, with the same nuisance unknowns g and b_a). Swapping A_w and Y_w in the equations is
/// that reverse regression: the signs of its g and b_a flip, which leaves its scale as it is.
/// 0 when the reverse problem cannot be solved.
pub(super) fn agreement_r2(terms: &[SampleTerms], forward_scale: f64) -> f64 {
    let swapped: Vec<SampleTerms> = terms
        .iter()
        .map(|t| SampleTerms { acceleration: t.rotated_specific_force_m_s2, rotated_specific_force_m_s2: t.acceleration, ..*t })
        .collect();
    super::solve_linear(&swapped, 0.0).map_or(0.0, |reverse| forward_scale * reverse.scale)
}
