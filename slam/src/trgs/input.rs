//! TRGS-SLAM's input: raw counts block-averaged by the downsample factor (the official
//! loader's `downsample_factor`), scaled to [0, 1] by per-sequence thresholds (fixed counts,
//! or percentiles of the first live frame widened by a margin), kept in the raw (distorted)
//! grid where the rolling-shutter schedule and the FPN physically live; the undistortion is
//! folded into the renderer's weights ([`crate::microbolometer`]).
//!
//! Downsampling by f: pixel (i, j) averages raw pixels [f·i, f·i + f) × [f·j, f·j + f); with
//! calibration pixel centres at integers, the downsampled intrinsics are f_x/f, f_y/f and
//! (c + ½)/f − ½; a downsampled row is read in f raw row times (its first raw row's time is
//! kept: the error, (f − 1)/2 line times, is below 0.1 ms at f = 4).

use crate::frontend::imgproc::Image;
use crate::{Result, SlamError};
use isotherm_sequence::{CameraCalibration, GrayImageU16};

/// The camera at the working resolution.
#[derive(Debug, Clone)]
pub struct WorkingCamera {
    /// The calibration scaled to the downsampled grid.
    pub calibration: CameraCalibration,
    /// Block-averaging factor.
    pub factor: usize,
    /// Row-to-row readout delay of the downsampled grid, ns.
    pub line_time_ns: f64,
    /// Column delay, ns.
    pub pixel_time_ns: f64,
}

impl WorkingCamera {
    /// The downsampled camera of `camera`; errors unless the resolution is divisible by `factor`.
    pub fn new(camera: &CameraCalibration, factor: usize) -> Result<Self> {
        let [w, h] = camera.resolution;
        if factor == 0 || w % factor != 0 || h % factor != 0 {
            return Err(SlamError::Invalid(format!(
                "input.downsample_factor = {factor} does not divide the {w}×{h} image (TRGS block-averages whole blocks)"
            )));
        }
        let f = factor as f64;
        let [fx, fy, cx, cy] = camera.intrinsics;
        let mut calibration = camera.clone();
        calibration.intrinsics = [fx / f, fy / f, (cx + 0.5) / f - 0.5, (cy + 0.5) / f - 0.5];
        calibration.resolution = [w / factor, h / factor];
        let thermal = &camera.thermal;
        Ok(Self { calibration, factor, line_time_ns: thermal.line_time_s * 1e9 * f, pixel_time_ns: thermal.pixel_time_s * 1e9 * f })
    }

    /// Columns × rows of the working grid.
    pub fn size(&self) -> [usize; 2] {
        self.calibration.resolution
    }
}

/// Block average of raw counts by `factor` (f64 sums, exact for 16-bit counts).
pub fn downsample(raw: &GrayImageU16, factor: usize) -> Image<f32> {
    let (w, h) = (raw.width / factor, raw.height / factor);
    let norm = 1.0 / (factor * factor) as f64;
    let data = (0..w * h)
        .map(|i| {
            let (x0, y0) = ((i % w) * factor, (i / w) * factor);
            let mut sum = 0.0f64;
            for y in y0..y0 + factor {
                let row = &raw.data[y * raw.width + x0..y * raw.width + x0 + factor];
                sum += row.iter().map(|&c| c as f64).sum::<f64>();
            }
            (sum * norm) as f32
        })
        .collect();
    Image { width: w, height: h, data }
}

/// Counts → [0, 1] (not clamped: a hotter scene later reads above 1, as the official scaling).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CountScaling {
    /// Counts mapped to 0.
    pub min_counts: f64,
    /// Counts mapped to 1.
    pub max_counts: f64,
}

impl CountScaling {
    /// Percentiles of `image` (counts), widened by `margin` × range on each side.
    pub fn from_percentiles(image: &Image<f32>, low: f64, high: f64, margin: f64) -> Self {
        let mut values: Vec<f32> = image.data.clone();
        values.sort_unstable_by(f32::total_cmp);
        let at = |p: f64| values[((p / 100.0) * (values.len() - 1) as f64).round() as usize] as f64;
        let (lo, hi) = (at(low), at(high));
        let range = (hi - lo).max(1.0);
        Self { min_counts: lo - margin * range, max_counts: hi + margin * range }
    }

    /// Scales an image of counts.
    pub fn apply(&self, image: &Image<f32>) -> Vec<f32> {
        let inv = 1.0 / (self.max_counts - self.min_counts);
        image.data.iter().map(|&c| ((c as f64 - self.min_counts) * inv) as f32).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn block_average_and_intrinsics_of_a_downsampled_grid() {
        let raw = GrayImageU16 { width: 4, height: 2, data: vec![1, 3, 10, 10, 5, 7, 20, 0] };
        let d = downsample(&raw, 2);
        assert_eq!((d.width, d.height), (2, 1));
        assert_eq!(d.data, vec![4.0, 10.0]);
        // A point at calibration pixel u maps to (u + ½)/f − ½ in the downsampled grid.
        let mut camera = crate::trajectory::test_support::calibration_with_intrinsics([400.0, 400.0, 319.5, 255.5], [640, 512]);
        camera.thermal.line_time_s = 27.8e-6;
        let c = WorkingCamera::new(&camera, 4).unwrap();
        assert_eq!(c.calibration.intrinsics, [100.0, 100.0, 79.5, 63.5]);
        assert_eq!(c.size(), [160, 128]);
        assert!((c.line_time_ns - 111_200.0).abs() < 1e-6);
        assert!(WorkingCamera::new(&camera, 3).unwrap_err().to_string().contains("downsample_factor"));
    }

    #[test]
    fn percentile_scaling_maps_the_range_to_zero_one_plus_margin() {
        let image = Image { width: 101, height: 1, data: (0..=100).map(|v| 1000.0 + v as f32).collect() };
        let s = CountScaling::from_percentiles(&image, 0.0, 100.0, 0.1);
        assert_eq!((s.min_counts, s.max_counts), (990.0, 1110.0));
        let scaled = s.apply(&image);
        assert!((scaled[0] - 10.0 / 120.0).abs() < 1e-6 && (scaled[100] - 110.0 / 120.0).abs() < 1e-6);
    }
}
