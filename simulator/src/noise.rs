//! Temporal noise and defective pixels.
//!
//! White temporal noise per pixel and frame with σ = NETD·dL/dT(300 K) in radiance (converted
//! to counts by the ADC gain), optional per-row noise (σ in kelvin-equivalent), and a fixed set
//! of dead (stuck at 0) and hot (large positive offset) pixels. All draws are keyed by
//! (seed, stream, frame, pixel).

use crate::error::{Result, SimError};
use crate::rng::{RandomStream, Stream};
use serde::{Deserialize, Serialize};

/// `[camera.noise]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoiseConfig {
    /// Noise-equivalent temperature difference at 300 K, K (Boson: ≤ 50 mK).
    #[serde(default = "d_netd")]
    pub netd_k: f64,
    /// Per-row noise, K-equivalent at 300 K.
    #[serde(default)]
    pub row_noise_k: f64,
    /// Fraction of dead pixels.
    #[serde(default = "d_dead")]
    pub dead_pixel_fraction: f64,
    /// Fraction of hot pixels.
    #[serde(default = "d_hot")]
    pub hot_pixel_fraction: f64,
    /// Offset of hot pixels, counts.
    #[serde(default = "d_hot_offset")]
    pub hot_pixel_offset_counts: f64,
}

fn d_netd() -> f64 {
    0.04
}
fn d_dead() -> f64 {
    2e-5
}
fn d_hot() -> f64 {
    5e-5
}
fn d_hot_offset() -> f64 {
    1500.0
}

impl Default for NoiseConfig {
    fn default() -> Self {
        Self {
            netd_k: d_netd(),
            row_noise_k: 0.0,
            dead_pixel_fraction: d_dead(),
            hot_pixel_fraction: d_hot(),
            hot_pixel_offset_counts: d_hot_offset(),
        }
    }
}

/// What a pixel is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PixelDefect {
    /// Works.
    None,
    /// Stuck at zero counts.
    Dead,
    /// Large positive offset.
    Hot,
}

/// Temporal noise generator.
pub struct TemporalNoise {
    config: NoiseConfig,
    pixels: RandomStream,
    rows: RandomStream,
    /// Defect of each pixel.
    pub defects: Vec<PixelDefect>,
}

impl TemporalNoise {
    /// Validates and draws the defect map.
    pub fn new(config: &NoiseConfig, pixel_count: usize, seed: u64) -> Result<Self> {
        if !(config.netd_k >= 0.0 && config.netd_k < 10.0 && config.row_noise_k >= 0.0) {
            return Err(SimError::config("camera.noise.netd_k", format!("must be in [0, 10) K, found {}", config.netd_k)));
        }
        if !(config.dead_pixel_fraction >= 0.0
            && config.hot_pixel_fraction >= 0.0
            && config.dead_pixel_fraction + config.hot_pixel_fraction <= 0.1)
        {
            return Err(SimError::config("camera.noise.dead_pixel_fraction", "defect fractions must be >= 0 and sum to at most 0.1"));
        }
        let stream = RandomStream::new(seed, Stream::DefectPixels);
        let defects = (0..pixel_count)
            .map(|i| {
                let u = stream.uniform(i as u64);
                if u < config.dead_pixel_fraction {
                    PixelDefect::Dead
                } else if u < config.dead_pixel_fraction + config.hot_pixel_fraction {
                    PixelDefect::Hot
                } else {
                    PixelDefect::None
                }
            })
            .collect();
        Ok(Self {
            config: config.clone(),
            pixels: RandomStream::new(seed, Stream::TemporalNoise),
            rows: RandomStream::new(seed, Stream::RowNoise),
            defects,
        })
    }

    /// Noise of pixel `i` (row `row`) in frame `frame`, in kelvin-equivalent at 300 K.
    #[inline]
    pub fn kelvin(&self, frame: u64, i: usize, row: usize, pixel_count: usize) -> f64 {
        let white = self.config.netd_k * self.pixels.normal(frame * pixel_count as u64 + i as u64);
        if self.config.row_noise_k > 0.0 {
            white + self.config.row_noise_k * self.rows.substream(frame).normal(row as u64)
        } else {
            white
        }
    }

    /// Hot-pixel offset, counts.
    pub fn hot_offset_counts(&self) -> f64 {
        self.config.hot_pixel_offset_counts
    }
}
