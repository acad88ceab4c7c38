//! From the focal plane's signal to counts, frame by frame: the residual gain non-uniformity,
//! the FPN offsets, temporal noise, dead and hot pixels and quantisation. The residual gain g
//! acts on the signal's departure from the radiance of the shutter at the correction in force
//! (see [`crate::fpn`]):
//!
//! counts = G·(L + (g − 1)·(L − L_shutter)) + O + offsets + noise.
//!
//! A frame frozen by a shutter correction repeats the last counts. Invariant: frames pass
//! through in order (the FPN residual is drawn once per correction and frozen frames repeat
//! their predecessor), and nothing here depends on how or when the signal was rendered — so the
//! camera may finish a frame while later ones are planned and rendered.

use crate::adc::Adc;
use crate::fpn::FixedPatternNoise;
use crate::noise::{PixelDefect, TemporalNoise};
use crate::nuc::NucEvent;
use crate::radiometry::BandRadiance;
use rayon::prelude::*;

/// The per-frame sensor models after the focal plane, with the state they carry.
pub struct SensorChain<'a> {
    /// Radiance → counts.
    pub adc: Adc,
    /// Fixed-pattern noise (gain and offsets).
    fpn: FixedPatternNoise,
    /// Temporal noise and defects.
    noise: TemporalNoise,
    /// Band radiance (the shutter's, at its temperature).
    band: &'a BandRadiance,
    /// Image width, px (the noise's column key).
    width: usize,
    /// Counts of the last frame (a frozen frame repeats them).
    last_counts: Option<Vec<u16>>,
}

/// What one frame hands the chain.
pub struct SignalFrame<'s> {
    /// Frame index (the noise stream's key).
    pub k: usize,
    /// Frozen by a shutter correction.
    pub frozen: bool,
    /// Microbolometer signal at each pixel's readout time, radiance units.
    pub signal: &'s [f64],
    /// The shutter correction in force at the frame's start.
    pub event: NucEvent,
    /// The focal plane's drift since that correction at mid-readout, K.
    pub drift_k: f64,
}

/// The chain's outputs for one frame.
pub struct FrameCounts {
    /// FPN offsets applied, counts.
    pub offsets: Vec<f64>,
    /// The quantised counts.
    pub counts: Vec<u16>,
}

impl<'a> SensorChain<'a> {
    /// A chain with no frame yet, for images `width` pixels wide.
    pub fn new(adc: Adc, fpn: FixedPatternNoise, noise: TemporalNoise, band: &'a BandRadiance, width: usize) -> Self {
        Self { adc, fpn, noise, band, width, last_counts: None }
    }

    /// The next frame's offsets and counts.
    pub fn counts(&mut self, frame: &SignalFrame) -> FrameCounts {
        let offsets = self.fpn.offsets(frame.drift_k, frame.event.index);
        let counts = match (&self.last_counts, frame.frozen) {
            (Some(last), true) => last.clone(),
            _ => self.quantise(frame, &offsets),
        };
        self.last_counts = Some(counts.clone());
        FrameCounts { offsets, counts }
    }

    /// Gain, offsets, temporal noise, defects and quantisation of every pixel.
    fn quantise(&self, frame: &SignalFrame, offsets: &[f64]) -> Vec<u16> {
        let (signal, n_pixels, w) = (frame.signal, frame.signal.len(), self.width);
        let (adc, noise, fpn) = (&self.adc, &self.noise, &self.fpn);
        let shutter_radiance = self.band.radiance(frame.event.sensor_k);
        let noise_counts_per_k = adc.gain * adc.radiance_per_k_300;
        (0..n_pixels)
            .into_par_iter()
            .map(|i| match noise.defects[i] {
                PixelDefect::Dead => 0,
                defect => {
                    let hot = if defect == PixelDefect::Hot { noise.hot_offset_counts() } else { 0.0 };
                    let value = adc.gain * (signal[i] + (fpn.gain[i] - 1.0) * (signal[i] - shutter_radiance))
                        + adc.offset
                        + offsets[i]
                        + noise_counts_per_k * noise.kelvin(frame.k as u64, i, i / w, n_pixels)
                        + hot;
                    adc.quantise(value)
                }
            })
            .collect()
    }
}
