//! A depth sensor registered to the thermal camera (same intrinsics and frame), global
//! shutter at the frame timestamp. Exact depth is z along the optical axis; the measurement
//! adds N(0, σ(z)²) with σ(z) = a + b·z², quantises to 1/5000 m (TUM PNG), and is invalid
//! (0) outside [min, max] range, at incidence angles beyond `max_incidence_deg`, and at depth
//! discontinuities (a 4-neighbour differing by more than `discontinuity_rel`·z).

use crate::error::{Result, SimError};
use crate::rng::{RandomStream, Stream};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// `[depth]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DepthConfig {
    /// Whether to simulate depth.
    #[serde(default = "yes")]
    pub enabled: bool,
    /// σ(z) = a + b·z²: a, m.
    #[serde(default = "d_a")]
    pub noise_a_m: f64,
    /// σ(z) = a + b·z²: b, 1/m.
    #[serde(default = "d_b")]
    pub noise_b_per_m: f64,
    /// Minimum range, m.
    #[serde(default = "d_min")]
    pub min_range_m: f64,
    /// Maximum range, m.
    #[serde(default = "d_max")]
    pub max_range_m: f64,
    /// Largest valid incidence angle, degrees.
    #[serde(default = "d_incidence")]
    pub max_incidence_deg: f64,
    /// Relative jump marking a discontinuity.
    #[serde(default = "d_disc")]
    pub discontinuity_rel: f64,
}

fn yes() -> bool {
    true
}
fn d_a() -> f64 {
    0.0015
}
fn d_b() -> f64 {
    0.0019
}
fn d_min() -> f64 {
    0.3
}
fn d_max() -> f64 {
    8.0
}
fn d_incidence() -> f64 {
    80.0
}
fn d_disc() -> f64 {
    0.06
}

impl Default for DepthConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            noise_a_m: d_a(),
            noise_b_per_m: d_b(),
            min_range_m: d_min(),
            max_range_m: d_max(),
            max_incidence_deg: d_incidence(),
            discontinuity_rel: d_disc(),
        }
    }
}

impl DepthConfig {
    /// Validates ranges.
    pub fn validate(&self) -> Result<()> {
        if !(self.min_range_m >= 0.0 && self.max_range_m > self.min_range_m && self.max_range_m <= 13.0) {
            return Err(SimError::config("depth.max_range_m", "need 0 <= min_range_m < max_range_m <= 13 m (16-bit PNG at 5000/m)"));
        }
        if !(self.noise_a_m >= 0.0 && self.noise_b_per_m >= 0.0) {
            return Err(SimError::config("depth.noise_a_m", "noise coefficients must be >= 0"));
        }
        if !(self.max_incidence_deg > 0.0 && self.max_incidence_deg <= 90.0 && self.discontinuity_rel > 0.0) {
            return Err(SimError::config("depth.max_incidence_deg", "need 0 < max_incidence_deg <= 90 and discontinuity_rel > 0"));
        }
        Ok(())
    }
}

/// Converts exact depth into the measured 16-bit image.
pub fn measure(
    config: &DepthConfig,
    exact_z_m: &[f32],
    cos_incidence: &[f32],
    width: usize,
    seed: u64,
    frame: u64,
    units_per_m: f64,
) -> Vec<u16> {
    let stream = RandomStream::new(seed, Stream::DepthNoise).substream(frame);
    let min_cos = config.max_incidence_deg.to_radians().cos();
    let height = exact_z_m.len() / width;
    (0..exact_z_m.len())
        .into_par_iter()
        .map(|i| {
            let z = f64::from(exact_z_m[i]);
            if !z.is_finite() || z < config.min_range_m || z > config.max_range_m || f64::from(cos_incidence[i]) < min_cos {
                return 0;
            }
            let (x, y) = (i % width, i / width);
            let neighbours =
                [(x > 0).then(|| i - 1), (x + 1 < width).then(|| i + 1), (y > 0).then(|| i - width), (y + 1 < height).then(|| i + width)];
            let jump = neighbours.iter().flatten().any(|&j| {
                let zj = f64::from(exact_z_m[j]);
                !zj.is_finite() || (zj - z).abs() > config.discontinuity_rel * z
            });
            if jump {
                return 0;
            }
            let sigma = config.noise_a_m + config.noise_b_per_m * z * z;
            let noisy = z + sigma * stream.normal(i as u64);
            (noisy * units_per_m).round().clamp(1.0, 65535.0) as u16
        })
        .collect()
}
