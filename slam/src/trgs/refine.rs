//! Offline refinement (TRGS-SLAM §5): after the online run the system is switched to the
//! sensor's full resolution and every frame becomes a mapping target:
//!
//! - the working camera, rasters and undistortion become the full-resolution ones, with
//!   `refine.num_rasters` rasters over `refine.integration_window_s` (blur and rolling shutter
//!   always modelled);
//! - the pixel-wise FPN spline is carried over by replicating each working pixel's control
//!   points over its block; the optimisers start afresh;
//! - mapping ([`super::mapping`]'s step) runs `refine.iterations` steps over all frames in a
//!   fixed stride order, with the accelerometer weighted by `refine.accel_weight`, the gravity
//!   direction learned (2-dof Adam), the biases frozen (no bias loss), and every
//!   `refine.opacity_reset_every` steps the global opacity reset (opacity ≤ 0.01, as 3DGS).
//!
//! The restored images before refinement are kept (`TrgsOutput::renders_online`) so that the
//! gain can be scored against the exact sharp radiance.

use super::input::WorkingCamera;
use super::mapping::Target;
use super::outputs::RefinementReport;
use super::tracking::invalid;
use super::{microbolometer_params, offset_params, TrgsSlam};
use crate::frontend::undistort::Undistorter;
use crate::microbolometer::{PixelWeights, SensorOffsets, UndistortionMap};
use crate::Result;
use std::time::Instant;

/// Replicates each working pixel's FPN control points over its `factor × factor` block.
fn upsample_offsets(
    offsets: &SensorOffsets<f32>,
    working: [usize; 2],
    factor: usize,
    start_ns: i64,
    config: &super::TrgsConfig,
) -> Result<SensorOffsets<f32>> {
    let [w, h] = working;
    let (fw, fh) = (w * factor, h * factor);
    let mut full = SensorOffsets::new(&offset_params(config), fw * fh, start_ns).map_err(invalid)?;
    full.fpn.control_points = vec![0.0; offsets.fpn.num_control_points() * fw * fh];
    for k in 0..offsets.fpn.num_control_points() {
        let src = &offsets.fpn.control_points[k * w * h..(k + 1) * w * h];
        let dst = &mut full.fpn.control_points[k * fw * fh..(k + 1) * fw * fh];
        for (i, d) in dst.iter_mut().enumerate() {
            let (x, y) = ((i % fw) / factor, (i / fw) / factor);
            *d = src[y * w + x];
        }
    }
    full.intensity = offsets.intensity.clone();
    Ok(full)
}

/// A stride coprime with `n` (visits every frame once per `n` steps, spread in time).
fn stride(n: usize) -> usize {
    let gcd = |mut a: usize, mut b: usize| {
        while b != 0 {
            (a, b) = (b, a % b);
        }
        a
    };
    (n / 2 + 1..n).chain(1..=n / 2).find(|&s| gcd(s, n) == 1).unwrap_or(1)
}

impl TrgsSlam {
    /// Runs the refinement on the frames kept during the online run.
    pub(super) fn refine(&mut self) -> Result<RefinementReport> {
        let start = Instant::now();
        let frames = std::mem::take(&mut self.refine_frames);
        if frames.is_empty() || self.spline.is_none() {
            return Ok(RefinementReport::default());
        }
        let r = self.config.refine;
        let full = WorkingCamera::new(&self.full_camera, 1)?;
        let tau_s = self.full_camera.thermal.tau_s;
        let undistortion = UndistortionMap::from_calibration(&full.calibration);
        let mut params = microbolometer_params(&self.config, &full, tau_s, r.num_rasters);
        params.integration_window_s = r.integration_window_s;
        self.motion_weights = Some(PixelWeights::new(&params, &undistortion).map_err(invalid)?);
        self.sharp_weights = PixelWeights::new(&params.sharp(), &undistortion).map_err(invalid)?;
        self.motion_active = r.num_rasters > 1;
        self.offsets = upsample_offsets(&self.offsets, self.camera.size(), self.camera.factor, self.offsets.fpn.start_ns, &self.config)?;
        if let Some(last) = frames.last() {
            self.offsets.extend_to(last.first_row_ns + self.frame_period_ns);
        }
        self.intrinsics = crate::frontend::undistort::intrinsics(&full.calibration);
        self.undistorter = Undistorter::new(&full.calibration);
        self.camera = full;
        self.offsets_adam = Default::default();
        self.spline_adam = Default::default();
        self.map.adam.reset();
        let rates = &mut self.map.adam.rates;
        for rate in [&mut rates.means, &mut rates.log_scales, &mut rates.rotations, &mut rates.opacity_logits, &mut rates.intensities] {
            *rate *= r.lr_factor;
        }
        self.config.mapping.position_lr *= r.lr_factor;
        self.config.mapping.rotation_lr *= r.lr_factor;
        let online_keyframes = std::mem::replace(&mut self.keyframes, frames);
        self.refining = true;
        self.config.mapping.accel_weight = r.accel_weight;
        let n = self.keyframes.len();
        let s = stride(n);
        let targets: Vec<Target> = (0..n).map(|i| Target { keyframe: (i * s) % n, weight: 1.0, in_window: true }).collect();
        let loss = self.map_targets(&targets, r.iterations)?;
        self.keyframes = online_keyframes;
        Ok(RefinementReport { frames: n, iterations: r.iterations, final_loss: loss, duration_s: start.elapsed().as_secs_f64() })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stride_visits_every_frame_once() {
        for n in [1usize, 2, 7, 90, 91, 360] {
            let s = stride(n);
            let mut seen: Vec<usize> = (0..n).map(|i| (i * s) % n).collect();
            seen.sort_unstable();
            assert_eq!(seen, (0..n).collect::<Vec<_>>(), "n = {n}, stride {s}");
        }
    }

    #[test]
    fn fpn_control_points_are_replicated_over_each_block() {
        let config = super::super::TrgsConfig::default();
        let mut working = SensorOffsets::<f32>::new(&offset_params(&config), 2 * 2, 0).unwrap();
        working.fpn.control_points = (0..working.fpn.control_points.len()).map(|v| v as f32).collect();
        let full = upsample_offsets(&working, [2, 2], 2, 0, &config).unwrap();
        assert_eq!(full.fpn.channels, 16);
        let first: Vec<f32> = full.fpn.control_points[..16].to_vec();
        assert_eq!(first, vec![0., 0., 1., 1., 0., 0., 1., 1., 2., 2., 3., 3., 2., 2., 3., 3.]);
    }
}
