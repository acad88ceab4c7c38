//! Drift correction (TRGS-SLAM §4, the official "relocalization"): before mapping a new
//! keyframe the mapping state is copied; after mapping, the keyframe's FPN-free observation
//! (y − o(t) − g(t)) is compared with the clean render by SSIM, and below the threshold
//! (0.92) the whole state — Gaussians with their optimiser moments and ids, trajectory
//! control points and their optimiser, FPN splines and theirs, biases, the step counter — is
//! restored bit for bit, the keyframe kept (with its tracked pose, as the official code keeps
//! it: later windows map it); tracking then resumes with the IMU loss weighted down and
//! densification (split, prune, opacity reset) paused until a keyframe maps well again.
//!
//! SSIM (Wang et al. 2004) with a uniform 7 × 7 window (inside the image), C₁ = (0.01)²,
//! C₂ = (0.03)² for intensities in [0, 1]; the mean over the windows.

use super::map::TrgsMap;
use crate::mapping::optim::ScalarAdam;
use crate::microbolometer::SensorOffsets;
use crate::trajectory::{ImuBiases, UniformPoseSpline};

/// Everything mapping changes.
#[derive(Debug, Clone, PartialEq)]
pub struct MappingSnapshot {
    /// Map, ids, Adam state, view-diversity moments.
    pub map: TrgsMap,
    /// The trajectory.
    pub spline: UniformPoseSpline,
    /// The control points' Adam.
    pub spline_adam: ScalarAdam,
    /// FPN and intensity splines.
    pub offsets: SensorOffsets<f32>,
    /// Their Adam.
    pub offsets_adam: ScalarAdam,
    /// IMU biases.
    pub biases: ImuBiases,
    /// Their Adam.
    pub bias_adam: ScalarAdam,
    /// Mapping steps so far.
    pub mapping_steps: usize,
}

/// Mean SSIM of two images of the same size (`width` columns).
pub fn ssim(a: &[f32], b: &[f32], width: usize) -> f64 {
    const R: usize = 3;
    let (c1, c2) = (1e-4, 9e-4);
    let height = a.len() / width.max(1);
    if width <= 2 * R || height <= 2 * R || a.len() != b.len() {
        return 0.0;
    }
    let n = ((2 * R + 1) * (2 * R + 1)) as f64;
    let (mut total, mut count) = (0.0, 0usize);
    for y in R..height - R {
        for x in R..width - R {
            let (mut ma, mut mb, mut saa, mut sbb, mut sab) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for yy in y - R..=y + R {
                for xx in x - R..=x + R {
                    let (p, q) = (a[yy * width + xx] as f64, b[yy * width + xx] as f64);
                    ma += p;
                    mb += q;
                    saa += p * p;
                    sbb += q * q;
                    sab += p * q;
                }
            }
            let (ma, mb) = (ma / n, mb / n);
            let (va, vb, cov) = (saa / n - ma * ma, sbb / n - mb * mb, sab / n - ma * mb);
            total += ((2.0 * ma * mb + c1) * (2.0 * cov + c2)) / ((ma * ma + mb * mb + c1) * (va + vb + c2));
            count += 1;
        }
    }
    total / count as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ssim_is_one_for_equal_images_and_drops_with_noise_and_structure() {
        let w = 32;
        let a: Vec<f32> = (0..w * 24).map(|i| ((i % w) as f32 / w as f32 + ((i / w) as f32 * 0.3).sin() * 0.2).clamp(0.0, 1.0)).collect();
        assert!((ssim(&a, &a, w) - 1.0).abs() < 1e-12);
        let noisy: Vec<f32> = a.iter().enumerate().map(|(i, v)| v + if (i * 7919) % 3 == 0 { 0.05 } else { -0.03 }).collect();
        let s = ssim(&a, &noisy, w);
        assert!(s < 0.95 && s > 0.3, "{s}");
        let flipped: Vec<f32> = a.iter().map(|v| 1.0 - v).collect();
        assert!(ssim(&a, &flipped, w) < 0.0);
    }
}
