//! Raster times and per-pixel weights w_{p,l} of the microbolometer-aware render.
//!
//! **Readout.** Raw pixel (x, y) is read at t_p = first_row + y·line_time + x·pixel_time (the
//! simulator's `rolling_shutter::Readout`); times here are offsets from the first pixel's
//! readout, in seconds.
//!
//! **Raster times.** L ≥ 2: t_l = t_max − Δ + l·Δ/(L − 1), l = 0 … L − 1, where t_max is the
//! readout time of the last raw pixel and Δ the integration window (TRGS-SLAM's
//! `time_offsets`, which end at the latest readout). L = 1 is the sharp mode: one raster at
//! mid-readout, ½(t(0, 0) + t(W − 1, H − 1)) (the simulator's frame timestamp), weight 1 for
//! every pixel: no blur and no rolling shutter.
//!
//! **Temporal weights.** Between raster times the radiance is interpolated linearly, p̂(s) =
//! Σ_l h_l(s)·R_l with hat functions h_l; the exponential response k(s) = (1/τ)·exp((s − t_p)/τ)
//! is truncated to [t_0, t_p] and renormalised, so
//! w_{p,l} = ∫_{t_0}^{t_p} k(s)·h_l(s) ds / ∫_{t_0}^{t_p} k(s) ds, Σ_l w_{p,l} = 1, w ≥ 0.
//! The integrals are closed-form: with E(s) = exp((s − t_p)/τ), ∫ k = E and ∫ k·s = E·(s − τ).
//!
//! **Undistortion.** The rendered image lives in the raw (distorted) pixel grid; each raw pixel
//! samples the pinhole rasters bilinearly at its undistorted position (edge-clamped), 4 taps.
//! The transpose of the tap table (raster pixel → raw pixels) is kept so that the backward pass
//! is a gather, parallel over raster rows and in a fixed order.

use super::{MicrobolometerError, Result};
use crate::raster::camera::Intrinsics;
use isotherm_sequence::lens::Radtan;
use isotherm_sequence::CameraCalibration;

/// Sensor timing and the blur model's settings (TRGS-SLAM defaults).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MicrobolometerParams {
    /// Thermal time constant τ, s.
    pub tau_s: f64,
    /// Length Δ of the integration window, s (ignored when `num_rasters` is 1).
    pub integration_window_s: f64,
    /// Rasters L per rendered frame; 1 is the sharp mode.
    pub num_rasters: usize,
    /// Row-to-row readout delay, ns (0: global shutter).
    pub line_time_ns: f64,
    /// Column-to-column readout delay, ns.
    pub pixel_time_ns: f64,
}

impl Default for MicrobolometerParams {
    fn default() -> Self {
        Self { tau_s: 8e-3, integration_window_s: 36e-3, num_rasters: 5, line_time_ns: 27_800.0, pixel_time_ns: 0.0 }
    }
}

fn positive(name: &'static str, value: f64) -> Result<()> {
    if value > 0.0 && value.is_finite() {
        Ok(())
    } else {
        Err(MicrobolometerError::NotPositive { name, value })
    }
}

impl MicrobolometerParams {
    /// The same timing in the sharp mode (L = 1).
    pub fn sharp(&self) -> Self {
        Self { num_rasters: 1, ..*self }
    }

    /// Checks the ranges: L ≥ 1, τ > 0, Δ > 0, readout delays ≥ 0 and finite.
    pub fn validate(&self) -> Result<()> {
        if self.num_rasters == 0 {
            return Err(MicrobolometerError::NoRasters);
        }
        positive("tau_s", self.tau_s)?;
        positive("integration_window_s", self.integration_window_s)?;
        for (name, value) in [("line_time_ns", self.line_time_ns), ("pixel_time_ns", self.pixel_time_ns)] {
            if !(value >= 0.0 && value.is_finite()) {
                return Err(MicrobolometerError::Negative { name, value });
            }
        }
        Ok(())
    }

    /// Readout time of raw pixel (x, y) after the first pixel's, s.
    pub fn readout_offset_s(&self, x: usize, y: usize) -> f64 {
        (y as f64 * self.line_time_ns + x as f64 * self.pixel_time_ns) * 1e-9
    }
}

/// When the L rasters of a frame are taken.
#[derive(Debug, Clone, PartialEq)]
pub struct RasterSchedule {
    /// Raster times after the first pixel's readout, s (increasing).
    pub offsets_s: Vec<f64>,
    /// Readout time of the last raw pixel after the first pixel's, s.
    pub readout_duration_s: f64,
    /// True in the sharp mode (one raster at mid-readout).
    pub sharp: bool,
}

impl RasterSchedule {
    /// The schedule of a `width × height` raw image. Errors on bad parameters, on an empty
    /// image and on a window shorter than the readout (with L ≥ 2).
    pub fn new(params: &MicrobolometerParams, width: usize, height: usize) -> Result<Self> {
        params.validate()?;
        if width == 0 || height == 0 {
            return Err(MicrobolometerError::EmptyImage { width, height });
        }
        let duration = params.readout_offset_s(width - 1, height - 1);
        let l = params.num_rasters;
        if l == 1 {
            return Ok(Self { offsets_s: vec![0.5 * duration], readout_duration_s: duration, sharp: true });
        }
        if params.integration_window_s < duration {
            return Err(MicrobolometerError::WindowShorterThanReadout { window_s: params.integration_window_s, readout_s: duration });
        }
        let start = duration - params.integration_window_s;
        let step = params.integration_window_s / (l - 1) as f64;
        let offsets_s = (0..l).map(|i| if i + 1 == l { duration } else { start + i as f64 * step }).collect();
        Ok(Self { offsets_s, readout_duration_s: duration, sharp: false })
    }

    /// Number of rasters L.
    pub fn len(&self) -> usize {
        self.offsets_s.len()
    }

    /// Never true (L ≥ 1); for clippy's `len_without_is_empty`.
    pub fn is_empty(&self) -> bool {
        self.offsets_s.is_empty()
    }

    /// Absolute raster times of a frame whose first pixel is read at `first_row_ns`, ns (rounded).
    pub fn times_ns(&self, first_row_ns: i64) -> Vec<i64> {
        self.offsets_s.iter().map(|&o| first_row_ns + isotherm_sequence::seconds_to_ns(o)).collect()
    }
}

/// Temporal weights of one pixel read at `t_p` (offset, s) for raster times `t` (L ≥ 2),
/// written to `out` (L values summing to 1).
pub fn temporal_weights(t: &[f64], tau_s: f64, t_p: f64, out: &mut [f64]) {
    out.iter_mut().for_each(|w| *w = 0.0);
    let e = |s: f64| ((s - t_p) / tau_s).exp();
    let mut total = 0.0;
    for j in 0..t.len() - 1 {
        let (a, b) = (t[j], t[j + 1].min(t_p));
        if b <= a {
            break;
        }
        let h = t[j + 1] - t[j];
        let (ea, eb) = (e(a), e(b));
        let k0 = eb - ea; // ∫ k
        let k1 = eb * (b - tau_s) - ea * (a - tau_s); // ∫ k·s
        out[j] += (t[j + 1] * k0 - k1) / h;
        out[j + 1] += (k1 - t[j] * k0) / h;
        total += k0;
    }
    if total > 0.0 {
        out.iter_mut().for_each(|w| *w /= total);
    } else {
        out[0] = 1.0; // read at t_0: the limit of the normalised kernel
    }
}

/// Where each raw pixel lies in the pinhole rasters.
#[derive(Debug, Clone, PartialEq)]
pub struct UndistortionMap {
    /// Raw columns.
    pub raw_width: usize,
    /// Raw rows.
    pub raw_height: usize,
    /// Raster columns.
    pub raster_width: usize,
    /// Raster rows.
    pub raster_height: usize,
    /// Per raw pixel (row-major), its position in raster pixel coordinates (raster pixel (i, j)
    /// has its centre at (i + ½, j + ½), the rasterizer's convention).
    pub positions: Vec<[f64; 2]>,
}

impl UndistortionMap {
    /// No distortion: raster and raw grids coincide.
    pub fn identity(width: usize, height: usize) -> Self {
        let positions = (0..width * height).map(|i| [(i % width) as f64 + 0.5, (i / width) as f64 + 0.5]).collect();
        Self { raw_width: width, raw_height: height, raster_width: width, raster_height: height, positions }
    }

    /// The map of a Kalibr pinhole-radtan camera (calibration pixel centres at integers); the
    /// rasters use [`crate::frontend::undistort::intrinsics`] (same K, principal point + ½). Each raw
    /// pixel's normalised coordinates are undistorted by `isotherm_sequence::lens::Radtan`.
    pub fn from_calibration(camera: &CameraCalibration) -> Self {
        let [fx, fy, cx, cy] = camera.intrinsics;
        let raster = crate::frontend::undistort::intrinsics(camera);
        let lens = Radtan::from_coeffs(camera.distortion_coeffs);
        let [width, height] = camera.resolution;
        let positions = (0..width * height)
            .map(|i| {
                let xd = ((i % width) as f64 - cx) / fx;
                let yd = ((i / width) as f64 - cy) / fy;
                let [x, y] = lens.undistort(xd, yd);
                [raster.fx * x + raster.cx, raster.fy * y + raster.cy]
            })
            .collect();
        Self { raw_width: width, raw_height: height, raster_width: width, raster_height: height, positions }
    }
}

/// One raw pixel's share of a raster pixel (the transpose of the tap table).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TapEntry {
    /// Raw pixel index.
    pub raw: u32,
    /// Bilinear weight.
    pub weight: f64,
}

/// The precomputed weights of a frame layout: w_{p,l} and the bilinear taps.
#[derive(Debug, Clone, PartialEq)]
pub struct PixelWeights {
    /// Raster times.
    pub schedule: RasterSchedule,
    /// Raw columns.
    pub raw_width: usize,
    /// Raw rows.
    pub raw_height: usize,
    /// Raster columns.
    pub raster_width: usize,
    /// Raster rows.
    pub raster_height: usize,
    /// w_{p,l} at `temporal[p·L + l]`.
    pub temporal: Vec<f64>,
    /// Raster pixel indices of each raw pixel's four bilinear taps.
    pub taps: Vec<[u32; 4]>,
    /// Their bilinear weights (sum 1).
    pub tap_weights: Vec<[f64; 4]>,
    /// CSR row starts of the transpose: entries of raster pixel q are
    /// `transpose[transpose_start[q]..transpose_start[q + 1]]`, by increasing raw pixel.
    pub transpose_start: Vec<u32>,
    /// The transpose's entries.
    pub transpose: Vec<TapEntry>,
}

impl PixelWeights {
    /// Builds the weights of `params` for the raw and raster grids of `map`.
    pub fn new(params: &MicrobolometerParams, map: &UndistortionMap) -> Result<Self> {
        let (w, h) = (map.raw_width, map.raw_height);
        if map.positions.len() != w * h {
            return Err(MicrobolometerError::SizeMismatch { what: "undistortion positions", expected: w * h, found: map.positions.len() });
        }
        if map.raster_width == 0 || map.raster_height == 0 {
            return Err(MicrobolometerError::EmptyImage { width: map.raster_width, height: map.raster_height });
        }
        let schedule = RasterSchedule::new(params, w, h)?;
        let l = schedule.len();
        let mut temporal = vec![0.0; w * h * l];
        if schedule.sharp {
            temporal.iter_mut().for_each(|v| *v = 1.0);
        } else {
            for (p, out) in temporal.chunks_mut(l).enumerate() {
                temporal_weights(&schedule.offsets_s, params.tau_s, params.readout_offset_s(p % w, p / w), out);
            }
        }
        let (rw, rh) = (map.raster_width, map.raster_height);
        let mut taps = Vec::with_capacity(w * h);
        let mut tap_weights = Vec::with_capacity(w * h);
        for &[x, y] in &map.positions {
            if !(x.is_finite() && y.is_finite()) {
                return Err(MicrobolometerError::NotFinite { what: "undistortion position" });
            }
            let x = (x - 0.5).clamp(0.0, (rw - 1) as f64);
            let y = (y - 0.5).clamp(0.0, (rh - 1) as f64);
            let (x0, y0) = (x.floor() as usize, y.floor() as usize);
            let (x1, y1) = ((x0 + 1).min(rw - 1), (y0 + 1).min(rh - 1));
            let (fx, fy) = (x - x0 as f64, y - y0 as f64);
            taps.push([(y0 * rw + x0) as u32, (y0 * rw + x1) as u32, (y1 * rw + x0) as u32, (y1 * rw + x1) as u32]);
            tap_weights.push([(1.0 - fx) * (1.0 - fy), fx * (1.0 - fy), (1.0 - fx) * fy, fx * fy]);
        }
        let mut counts = vec![0u32; rw * rh + 1];
        for t in &taps {
            for &q in t {
                counts[q as usize + 1] += 1;
            }
        }
        for q in 0..rw * rh {
            counts[q + 1] += counts[q];
        }
        let transpose_start = counts.clone();
        let mut fill = counts;
        let mut transpose = vec![TapEntry { raw: 0, weight: 0.0 }; 4 * w * h];
        for (p, (t, wt)) in taps.iter().zip(&tap_weights).enumerate() {
            for k in 0..4 {
                let q = t[k] as usize;
                transpose[fill[q] as usize] = TapEntry { raw: p as u32, weight: wt[k] };
                fill[q] += 1;
            }
        }
        Ok(Self {
            schedule,
            raw_width: w,
            raw_height: h,
            raster_width: rw,
            raster_height: rh,
            temporal,
            taps,
            tap_weights,
            transpose_start,
            transpose,
        })
    }

    /// Number of rasters L.
    pub fn num_rasters(&self) -> usize {
        self.schedule.len()
    }

    /// Checks that `intrinsics` renders the raster grid.
    pub fn check_intrinsics(&self, intrinsics: &Intrinsics) -> Result<()> {
        if intrinsics.width != self.raster_width || intrinsics.height != self.raster_height {
            return Err(MicrobolometerError::SizeMismatch {
                what: "raster pixels (intrinsics width × height)",
                expected: self.raster_width * self.raster_height,
                found: intrinsics.width * intrinsics.height,
            });
        }
        Ok(())
    }
}
