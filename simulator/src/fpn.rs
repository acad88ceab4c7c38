//! Fixed-pattern noise of an uncooled focal plane, in counts.
//!
//! offset(x, y, t) = r_n(x, y) + ΔT_fpa(t)·[a_col·c(x) + a_shade·s(x, y) + a_pix·q(x, y) + a_global]
//! where ΔT_fpa is the focal-plane temperature change since the last shutter correction n,
//! c are column stripes, s a smooth low-frequency shading (sum of random low-order cosines
//! plus vignetting), q per-pixel offsets (all unit-RMS, from keyed random streams) and r_n the
//! small residual pattern left by correction n. Offsets grow as the sensor drifts and restart
//! from r_n after each NUC.
//!
//! The residual per-pixel gain g(x, y) = 1 + σ_g·N(0, 1) (what the factory two-point
//! correction leaves) acts on the signal's departure from the radiance the array saw at the
//! last correction: counts = G·(L + (g − 1)·(L − L_shutter)) + O. A one-point (shutter)
//! correction makes a uniform scene at the shutter temperature (the sensor temperature at the
//! correction; correction 0 is at power-on) read flat; the gain shows only in contrast, about
//! σ_g·ΔT kelvin for a surface ΔT away from it. (Until 2026-12-22 g multiplied the whole
//! count, ADC pedestal included: a static white pattern of σ_g·7000 counts, 1.4 K RMS at
//! σ_g = 0.01, which no corrected camera shows; BENCHMARKS.md, issue 14's third pass.)

use crate::rng::{RandomStream, Stream};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// `[camera.fpn]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FpnConfig {
    /// Column-stripe amplitude, counts per kelvin of focal-plane drift.
    #[serde(default = "d_col")]
    pub column_counts_per_k: f64,
    /// Low-frequency shading amplitude, counts/K.
    #[serde(default = "d_shade")]
    pub shading_counts_per_k: f64,
    /// Per-pixel offset amplitude, counts/K.
    #[serde(default = "d_pix")]
    pub pixel_counts_per_k: f64,
    /// Global offset drift, counts/K.
    #[serde(default = "d_global")]
    pub global_counts_per_k: f64,
    /// RMS of the residual pattern after a correction, counts.
    #[serde(default = "d_residual")]
    pub residual_counts: f64,
    /// Per-pixel gain non-uniformity (σ of the relative gain).
    #[serde(default = "d_gain")]
    pub gain_sigma: f64,
}

fn d_col() -> f64 {
    30.0
}
fn d_shade() -> f64 {
    60.0
}
fn d_pix() -> f64 {
    12.0
}
fn d_global() -> f64 {
    80.0
}
fn d_residual() -> f64 {
    2.0
}
fn d_gain() -> f64 {
    0.01
}

impl Default for FpnConfig {
    fn default() -> Self {
        Self {
            column_counts_per_k: d_col(),
            shading_counts_per_k: d_shade(),
            pixel_counts_per_k: d_pix(),
            global_counts_per_k: d_global(),
            residual_counts: d_residual(),
            gain_sigma: d_gain(),
        }
    }
}

/// The static patterns of one focal plane.
pub struct FixedPatternNoise {
    config: FpnConfig,
    width: usize,
    height: usize,
    drift_pattern: Vec<f64>,
    /// Per-pixel relative gain.
    pub gain: Vec<f64>,
    residual: RandomStream,
    /// The residual of the correction last asked for: (correction number, counts per pixel).
    residual_cache: Option<(u64, Vec<f64>)>,
}

impl FixedPatternNoise {
    /// Draws the patterns for `seed`.
    pub fn new(config: &FpnConfig, width: usize, height: usize, seed: u64) -> Self {
        let column = RandomStream::new(seed, Stream::FpnColumn);
        let pixel = RandomStream::new(seed, Stream::FpnPixel);
        let gain_stream = RandomStream::new(seed, Stream::FpnGain);
        let shading_stream = RandomStream::new(seed, Stream::FpnShading);
        let modes: Vec<[f64; 4]> = (0..6u64)
            .map(|k| {
                [
                    1.0 + (shading_stream.uniform(4 * k) * 2.0).floor(),
                    1.0 + (shading_stream.uniform(4 * k + 1) * 2.0).floor(),
                    std::f64::consts::TAU * shading_stream.uniform(4 * k + 2),
                    shading_stream.normal(4 * k + 3),
                ]
            })
            .collect();
        let shading_raw: Vec<f64> = (0..width * height)
            .map(|i| {
                let (x, y) = ((i % width) as f64 / width as f64, (i / width) as f64 / height as f64);
                let waves: f64 = modes.iter().map(|m| m[3] * (std::f64::consts::PI * (m[0] * x + m[1] * y) + m[2]).cos()).sum();
                let r2 = (x - 0.5).powi(2) + (y - 0.5).powi(2);
                waves + 2.0 * r2
            })
            .collect();
        let mean = shading_raw.iter().sum::<f64>() / shading_raw.len() as f64;
        let rms = (shading_raw.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / shading_raw.len() as f64).sqrt().max(1e-12);
        let drift_pattern = (0..width * height)
            .map(|i| {
                let x = i % width;
                config.column_counts_per_k * column.normal(x as u64)
                    + config.shading_counts_per_k * (shading_raw[i] - mean) / rms
                    + config.pixel_counts_per_k * pixel.normal(i as u64)
                    + config.global_counts_per_k
            })
            .collect();
        let gain = (0..width * height).map(|i| 1.0 + config.gain_sigma * gain_stream.normal(i as u64)).collect();
        Self {
            config: config.clone(),
            width,
            height,
            drift_pattern,
            gain,
            residual: RandomStream::new(seed, Stream::FpnResidual),
            residual_cache: None,
        }
    }

    /// Offsets in counts, `drift_k` after shutter correction number `nuc_index`. The residual
    /// of a correction is the same for every frame until the next one, so it is drawn once per
    /// correction (a normal per pixel is most of this function's cost).
    pub fn offsets(&mut self, drift_k: f64, nuc_index: u64) -> Vec<f64> {
        if self.residual_cache.as_ref().is_none_or(|(index, _)| *index != nuc_index) {
            let residual = self.residual.substream(nuc_index);
            let counts = self.config.residual_counts;
            let values = (0..self.width * self.height).into_par_iter().map(|i| counts * residual.normal(i as u64)).collect();
            self.residual_cache = Some((nuc_index, values));
        }
        let residual = self.residual_cache.as_ref().map_or(&[][..], |(_, v)| v.as_slice());
        residual.par_iter().zip(&self.drift_pattern).map(|(r, p)| r + drift_k * p).collect()
    }
}
