//! TRGS-SLAM mapping (§3): at each keyframe the Gaussians, the trajectory's control points,
//! the FPN and intensity splines and (after the IMU initialisation) the IMU biases are updated
//! jointly by Adam on
//!
//! ℓ = w_k·L1(n̂_k, y_k) + λ_FPN·|mean o| + ℓ_IMU,
//!
//! one keyframe k per iteration, cycling over the window (the newest `window` keyframes) and
//! `random_past` keyframes drawn from the older ones, whose weight is `past_weight` times the
//! window's (weights normalised to a mean of 1 over the set). The control points of the
//! window get `window_gradient_factor` × their gradient (the official code's factor: under
//! Adam it makes control points that leave the window move slowly). The control points that
//! shape the first keyframe stay fixed (the gauge). Every `refine_every` steps the map is
//! refined ([`super::map::TrgsMap::refine`]).

use super::imu_terms::ImuContext;
use super::map::uniform;
use super::tracking::invalid;
use super::{Keyframe, TrgsSlam};
use crate::microbolometer::{
    backward, fpn_mean_regulariser, l1_loss, raster_poses, render, ControlPointGradients, FrameInput, FPN_MEAN_WEIGHT,
};
use crate::Result;
use nalgebra::Vector3;

/// Stream id of the random past keyframes.
const STREAM_PAST: u64 = 3;

/// One mapping target: a keyframe and its loss weight.
#[derive(Debug, Clone, Copy)]
pub struct Target {
    /// Index into the keyframes.
    pub keyframe: usize,
    /// Loss weight.
    pub weight: f64,
    /// Belongs to the window.
    pub in_window: bool,
}

impl TrgsSlam {
    /// The targets of the newest keyframe's mapping.
    pub(super) fn targets(&self) -> Vec<Target> {
        let n = self.keyframes.len();
        let window = self.config.keyframes.window.min(n);
        let mut targets: Vec<Target> = (n - window..n).map(|k| Target { keyframe: k, weight: 1.0, in_window: true }).collect();
        let older = n - window;
        let past_weight = if self.config.ablation.keyframe_weighting { self.config.mapping.past_weight } else { 1.0 };
        let mut chosen: Vec<usize> = Vec::new();
        for draw in 0..self.config.mapping.random_past.min(older) as u64 {
            let mut k = (uniform(self.config.seed, STREAM_PAST, ((n as u64) << 16) | draw) * older as f64) as usize % older;
            while chosen.contains(&k) {
                k = (k + 1) % older;
            }
            chosen.push(k);
            targets.push(Target { keyframe: k, weight: past_weight, in_window: false });
        }
        let mean = targets.iter().map(|t| t.weight).sum::<f64>() / targets.len() as f64;
        targets.iter_mut().for_each(|t| t.weight /= mean);
        targets
    }

    /// `iterations` mapping steps over `targets` (round robin).
    pub(super) fn map_targets(&mut self, targets: &[Target], iterations: usize) -> Result<f64> {
        let mut last_loss = 0.0;
        if targets.is_empty() {
            return Ok(last_loss);
        }
        let window_start = self.window_first_control_point(targets);
        let times = targets.iter().map(|t| self.keyframes[t.keyframe].timestamp_ns);
        let span = (times.clone().min().unwrap_or(0) - self.frame_period_ns, times.max().unwrap_or(0));
        for i in 0..iterations {
            let t = targets[i % targets.len()];
            last_loss = self.mapping_step(t, window_start, span)?;
        }
        Ok(last_loss)
    }

    fn window_first_control_point(&self, targets: &[Target]) -> usize {
        let Some(spline) = &self.spline else { return 0 };
        targets
            .iter()
            .filter(|t| t.in_window)
            .filter_map(|t| {
                spline.evaluate_with_jacobians(self.keyframes[t.keyframe].first_row_ns, self.weights().schedule.offsets_s[0]).ok()
            })
            .map(|e| e.jacobians.first_control_point)
            .min()
            .unwrap_or(0)
    }

    /// One Adam step on keyframe `target`; returns its L1 loss.
    fn mapping_step(&mut self, target: Target, window_start: usize, imu_span: (i64, i64)) -> Result<f64> {
        let Some(spline) = self.spline.as_ref() else { return Ok(0.0) };
        let kf: &Keyframe = &self.keyframes[target.keyframe];
        let first_row_ns = kf.first_row_ns;
        let weights = self.weights();
        let poses = raster_poses(spline, &weights.schedule, kf.first_row_ns).map_err(invalid)?;
        let frame = FrameInput {
            intrinsics: self.intrinsics,
            poses: &poses.camera_from_world,
            timestamp_ns: kf.first_row_ns,
            offsets: Some(&self.offsets),
        };
        let out = render(&self.config.backend, &self.map.map, weights, &frame).map_err(invalid)?;
        let loss = l1_loss(&out.image, &kf.observed).map_err(invalid)?;
        let scale = target.weight as f32;
        let grad_image: Vec<f32> = loss.grad.iter().map(|g| g * scale).collect();
        let grads = backward(&self.config.backend, &self.map.map, weights, &frame, &out, &grad_image).map_err(invalid)?;
        // A non-finite step would poison the map or the control points for good (measured: a
        // walk's spline went NaN from one step on and tracking was lost); skip it, count it.
        if !(loss.value.is_finite() && map_is_finite(&grads.map) && grads.poses.iter().flatten().all(|v| v.is_finite())) {
            self.nonfinite_mapping_steps += 1;
            return Ok(loss.value);
        }
        let mid = out.rasters.len() / 2;
        let camera_from_world = poses.camera_from_world[mid];
        let visible = out.rasters[mid].state.visible.clone();
        self.map.accumulate_grad2d(&grads.map.means, &visible, &camera_from_world, self.intrinsics.fx);
        self.map.diversity.accumulate(&self.map.map, &camera_from_world.inverse().translation.vector, &visible);
        self.map.adam.step(&mut self.map.map, &grads.map);
        // Trajectory.
        let n_cp = spline.control_points().len();
        let mut cp = ControlPointGradients::zeros(n_cp);
        poses.accumulate_control_point_gradients(&grads.poses, &mut cp).map_err(invalid)?;
        let imu = self.imu_context(imu_span.0, imu_span.1, self.config.mapping.gyro_weight, self.config.mapping.accel_weight);
        let imu_grads = imu.map(|c| c.accumulate_gradients(spline, &mut cp));
        let gauge = self.gauge_control_points;
        let factor = self.config.mapping.window_gradient_factor;
        let mut flat = vec![0.0; 6 * n_cp];
        let mut rates = vec![0.0; 6 * n_cp];
        for k in gauge..n_cp {
            let f = if k >= window_start { factor } else { 1.0 };
            for a in 0..3 {
                flat[6 * k + a] = cp.rotation[k][a] * f;
                flat[6 * k + 3 + a] = cp.position_m[k][a] * f;
                rates[6 * k + a] = self.config.mapping.rotation_lr;
                rates[6 * k + 3 + a] = self.config.mapping.position_lr;
            }
        }
        let mut delta = vec![0.0; 6 * n_cp];
        let finite = flat.iter().all(|v| v.is_finite());
        if finite {
            self.spline_adam.step(&mut delta, &flat, &rates);
        } else {
            self.nonfinite_mapping_steps += 1;
        }
        if let (Some(spline), true) = (self.spline.as_mut(), finite) {
            for (k, c) in spline.control_points_mut().iter_mut().enumerate().skip(gauge) {
                let d = &delta[6 * k..6 * k + 6];
                if flat[6 * k..6 * k + 6].iter().any(|v| *v != 0.0) {
                    *c = c.perturbed(&Vector3::new(d[0], d[1], d[2]), &Vector3::new(d[3], d[4], d[5]));
                }
            }
        }
        if self.refining {
            self.refinement_extras(imu_grads.as_ref());
        }
        // Biases (after the IMU initialisation; frozen in the refinement: no bias loss).
        if let (Some(g), true, false) = (imu_grads, self.imu_initialised, self.refining) {
            let b = &mut self.biases;
            let mut values = [b.gyro_rad_s.x, b.gyro_rad_s.y, b.gyro_rad_s.z, b.accel_m_s2.x, b.accel_m_s2.y, b.accel_m_s2.z];
            // The bias loss w·|b| (official): its gradient w·b/|b|.
            let pull = |b: &Vector3<f64>, w: f64| if b.norm() > 0.0 { b * (w / b.norm()) } else { Vector3::zeros() };
            let gyro = g.gyro_bias + pull(&b.gyro_rad_s, self.config.mapping.bias_gyro_weight);
            let accel = g.accel_bias + pull(&b.accel_m_s2, self.config.mapping.bias_accel_weight);
            let grads6 = [gyro.x, gyro.y, gyro.z, accel.x, accel.y, accel.z];
            if grads6.iter().all(|v| v.is_finite()) {
                self.bias_adam.step(&mut values, &grads6, &[self.config.mapping.bias_lr; 6]);
            }
            b.gyro_rad_s = Vector3::new(values[0], values[1], values[2]);
            b.accel_m_s2 = Vector3::new(values[3], values[4], values[5]);
        }
        // FPN (pixel-wise unless ablated) and the intensity spline.
        let reg = fpn_mean_regulariser(&self.offsets.fpn, &[first_row_ns], FPN_MEAN_WEIGHT).map_err(invalid)?;
        let n_fpn = self.offsets.fpn.control_points.len();
        let mut offset_grads: Vec<f64> = Vec::with_capacity(n_fpn + self.offsets.intensity.control_points.len());
        let pixel_fpn = self.config.ablation.pixel_fpn;
        offset_grads.extend(grads.offsets.fpn.iter().zip(&reg.grad).map(|(g, r)| if pixel_fpn { (*g + *r) as f64 } else { 0.0 }));
        offset_grads.extend(grads.offsets.intensity.iter().map(|g| *g as f64));
        let mut offset_rates = vec![self.config.renderer.fpn_lr; n_fpn];
        offset_rates.resize(offset_grads.len(), self.config.renderer.intensity_lr);
        let mut values: Vec<f64> =
            self.offsets.fpn.control_points.iter().chain(&self.offsets.intensity.control_points).map(|v| *v as f64).collect();
        self.offsets_adam.step(&mut values, &offset_grads, &offset_rates);
        for (dst, v) in self.offsets.fpn.control_points.iter_mut().chain(self.offsets.intensity.control_points.iter_mut()).zip(values) {
            *dst = v as f32;
        }
        self.mapping_steps += 1;
        // Densification pauses while relocalising (the official `densifying` flag).
        if self.mapping_steps.is_multiple_of(self.config.mapping.refine_every) && !self.relocalising {
            let reset = (self.config.ablation.opacity_reset && self.keyframes.len() >= self.config.warmup.opacity_reset)
                .then_some(&self.view_diversity);
            let report = self.map.refine(&self.config.mapping, reset);
            self.refinements.push(report);
        }
        Ok(loss.value)
    }

    /// The refinement's additions to a step: gravity learned, the periodic global opacity reset.
    fn refinement_extras(&mut self, imu: Option<&super::imu_terms::ImuGradients>) {
        if let (Some(g), true) = (imu, self.imu_initialised) {
            let mut delta = [0.0; 2];
            self.gravity_adam.step(&mut delta, &g.gravity, &[self.config.refine.gravity_lr; 2]);
            self.imu_state.gravity = self.imu_state.gravity.perturbed(&delta);
        }
        self.refine_steps += 1;
        if self.refine_steps.is_multiple_of(self.config.refine.opacity_reset_every) {
            let ceiling = crate::raster::gaussians::logit(0.01) as f32;
            self.map.map.opacity_logits.iter_mut().for_each(|o| *o = o.min(ceiling));
            self.map.adam.reset();
        }
    }

    /// The IMU loss over samples in [from_ns, to_ns] (camera clock), if an IMU is present and
    /// in use at this stage.
    pub(super) fn imu_context(&self, from_ns: i64, to_ns: i64, gyro_weight: f64, accel_weight: f64) -> Option<ImuContext<'_>> {
        let noise = self.noise.as_ref()?;
        let use_gyro = self.imu_initialised || self.config.ablation.gyro_before_init;
        if !use_gyro {
            return None;
        }
        let shift = isotherm_sequence::seconds_to_ns(self.extrinsics.timeshift_cam_imu_s);
        let start = self.imu.partition_point(|s| s.timestamp_ns - shift < from_ns);
        let end = self.imu.partition_point(|s| s.timestamp_ns - shift <= to_ns);
        let factor = if self.relocalising { self.config.mapping.relocalisation_imu_factor } else { 1.0 };
        Some(ImuContext {
            samples: &self.imu[start..end],
            biases: self.biases,
            state: self.imu_state,
            extrinsics: &self.extrinsics,
            noise,
            gyro_weight: gyro_weight * factor,
            accel_weight: if self.imu_initialised { accel_weight * factor } else { 0.0 },
            form: self.config.imu.loss,
        })
    }
}

/// Whether every parameter of a map (or of its gradients) is finite.
fn map_is_finite(map: &crate::GaussianMap<f32>) -> bool {
    map.means.iter().flatten().chain(map.log_scales.iter().flatten()).chain(map.rotations.iter().flatten()).all(|v| v.is_finite())
        && map.opacity_logits.iter().chain(&map.intensities).all(|v| v.is_finite())
}
