//! Radiometric counts and AGC.
//!
//! counts = clip(round(g(x, y)·(G·m + O₀) + offset_fpn + noise), 0, 2^bits − 1): linear in the
//! band radiance m, with G and O₀ chosen from `counts_at_300k` and `counts_per_k_at_300k`.
//! The FLIR constants (R, B, F, O) fitted to G·L(T) + O₀ over 250–340 K are published so that
//! T = B / ln(R/(S − O) + F). Optional 8-bit AGC output: min-max or histogram equalisation.

use crate::error::{Result, SimError};
use crate::radiometry::{fit_flir_constants, BandRadiance};
use serde::{Deserialize, Serialize};

/// 8-bit AGC kinds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Agc {
    /// No AGC output.
    #[default]
    None,
    /// Linear min-max stretch.
    Minmax,
    /// Histogram equalisation.
    Histeq,
}

/// `[camera.adc]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdcConfig {
    /// Bits (14 for Boson/Lepton radiometric output).
    #[serde(default = "d_bits")]
    pub bits: u32,
    /// Counts of a 300 K blackbody.
    #[serde(default = "d_c300")]
    pub counts_at_300k: f64,
    /// Slope at 300 K, counts per kelvin.
    #[serde(default = "d_slope")]
    pub counts_per_k_at_300k: f64,
    /// Optional 8-bit AGC images.
    #[serde(default)]
    pub agc: Agc,
}

fn d_bits() -> u32 {
    14
}
fn d_c300() -> f64 {
    7000.0
}
fn d_slope() -> f64 {
    50.0
}

impl Default for AdcConfig {
    fn default() -> Self {
        Self { bits: d_bits(), counts_at_300k: d_c300(), counts_per_k_at_300k: d_slope(), agc: Agc::None }
    }
}

/// The linear radiance→counts map and its FLIR fit.
#[derive(Debug, Clone, Copy)]
pub struct Adc {
    /// Counts per W·m⁻²·sr⁻¹.
    pub gain: f64,
    /// Counts at zero radiance.
    pub offset: f64,
    /// Largest count.
    pub max_count: f64,
    /// dL/dT at 300 K.
    pub radiance_per_k_300: f64,
    /// Fitted FLIR constants.
    pub radiometry: isotherm_sequence::Radiometry,
}

impl Adc {
    /// Validates and fits.
    pub fn new(config: &AdcConfig, band: &BandRadiance) -> Result<Self> {
        if !(8..=16).contains(&config.bits) {
            return Err(SimError::config("camera.adc.bits", format!("must be in 8..=16, found {}", config.bits)));
        }
        let max_count = f64::from((1u32 << config.bits) - 1);
        if !(config.counts_at_300k > 0.0 && config.counts_at_300k < max_count && config.counts_per_k_at_300k > 0.0) {
            return Err(SimError::config("camera.adc.counts_at_300k", "need 0 < counts_at_300k < 2^bits − 1 and a positive slope"));
        }
        let (l300, dl300) = band.radiance_and_derivative(300.0);
        let gain = config.counts_per_k_at_300k / dl300;
        let offset = config.counts_at_300k - gain * l300;
        let radiometry = fit_flir_constants(band, gain, offset, [250.0, 340.0]);
        Ok(Self { gain, offset, max_count, radiance_per_k_300: dl300, radiometry })
    }

    /// Quantises a count value.
    #[inline]
    pub fn quantise(&self, counts: f64) -> u16 {
        counts.round().clamp(0.0, self.max_count) as u16
    }
}

/// 8-bit AGC of a count image.
pub fn agc(kind: Agc, counts: &[u16], max_count: u16) -> Option<Vec<u8>> {
    match kind {
        Agc::None => None,
        Agc::Minmax => {
            let lo = *counts.iter().min()?;
            let hi = *counts.iter().max()?;
            let span = f64::from(hi.saturating_sub(lo).max(1));
            Some(counts.iter().map(|&c| (f64::from(c - lo) / span * 255.0).round() as u8).collect())
        }
        Agc::Histeq => {
            let mut hist = vec![0usize; usize::from(max_count) + 1];
            for &c in counts {
                hist[usize::from(c.min(max_count))] += 1;
            }
            let mut cdf = Vec::with_capacity(hist.len());
            let mut acc = 0usize;
            for h in &hist {
                acc += h;
                cdf.push(acc);
            }
            let first = cdf.iter().copied().find(|&c| c > 0).unwrap_or(0);
            let denom = (counts.len() - first).max(1) as f64;
            Some(counts.iter().map(|&c| ((cdf[usize::from(c.min(max_count))] - first) as f64 / denom * 255.0).round() as u8).collect())
        }
    }
}
