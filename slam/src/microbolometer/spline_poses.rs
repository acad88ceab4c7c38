//! The raster poses of a frame from the continuous-time trajectory, and the chain rule from
//! the rasters' pose gradients back to the trajectory's control points (TRGS-SLAM §2–3: the
//! blur and rolling-shutter model is differentiable in the trajectory through the L raster
//! poses).
//!
//! Raster l is rendered at camera_from_world = T_wc(t_l)⁻¹, t_l = `first_row_ns` + the
//! schedule's offset (evaluated without rounding to nanoseconds). The rasterizer's pose
//! gradient g_l = (g_ρ, g_θ) is for T_cw ← exp(ξ)·T_cw (translation first); the spline is
//! perturbed as R ← R·Exp(ε), p ← p + δ on world_from_camera = (R, p). Since
//! (exp(ξ)·T_cw)⁻¹ = T_wc·exp(−ξ) = (R·Exp(−θ), p − R·V(−θ)·ρ), to first order ε = −θ and
//! δ = −R·ρ, so ∂L/∂ε = −g_θ and ∂L/∂δ = −R·g_ρ. Then, with the spline's Jacobians,
//! ∂L/∂δ_k = J_kᵀ·∂L/∂ε for the rotation control points (J_k = ∂ε/∂δ_k) and
//! ∂L/∂Δ_k = w_k·∂L/∂δ for the position control points (p(t) = Σ w_k·p_k).

use super::{MicrobolometerError, RasterSchedule, Result};
use crate::trajectory::{SplineEvaluation, UniformPoseSpline};
use isotherm_sequence::Pose;
use nalgebra::Vector3;

/// The raster poses of one frame and what the chain rule needs.
#[derive(Debug, Clone)]
pub struct RasterPoses {
    /// camera_from_world of each raster (the renderer's `FrameInput::poses`).
    pub camera_from_world: Vec<Pose>,
    evaluations: Vec<SplineEvaluation>,
}

/// ∂L/∂ each control point of a spline, in its perturbation convention.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlPointGradients {
    /// For R_k ← R_k·Exp(δ_k), rad.
    pub rotation: Vec<Vector3<f64>>,
    /// For p_k ← p_k + Δ_k, m.
    pub position_m: Vec<Vector3<f64>>,
}

impl ControlPointGradients {
    /// Zeros for `n` control points.
    pub fn zeros(n: usize) -> Self {
        Self { rotation: vec![Vector3::zeros(); n], position_m: vec![Vector3::zeros(); n] }
    }
}

/// Evaluates the spline at the raster times of a frame whose first pixel is read at
/// `first_row_ns`.
pub fn raster_poses(spline: &UniformPoseSpline, schedule: &RasterSchedule, first_row_ns: i64) -> Result<RasterPoses> {
    let evaluations = schedule
        .offsets_s
        .iter()
        .map(|&offset_s| spline.evaluate_with_jacobians(first_row_ns, offset_s))
        .collect::<std::result::Result<Vec<_>, _>>()?;
    let camera_from_world = evaluations.iter().map(|e| e.sample.world_from_camera.inverse()).collect();
    Ok(RasterPoses { camera_from_world, evaluations })
}

impl RasterPoses {
    /// The spline's state and Jacobians at each raster's time.
    pub fn evaluations(&self) -> &[SplineEvaluation] {
        &self.evaluations
    }

    /// Adds the control-point gradients of the raster pose gradients `pose_grads` (one per
    /// raster, as `MicrobolometerGradients::poses`) into `out`.
    pub fn accumulate_control_point_gradients(&self, pose_grads: &[[f64; 6]], out: &mut ControlPointGradients) -> Result<()> {
        if pose_grads.len() != self.evaluations.len() {
            return Err(MicrobolometerError::SizeMismatch {
                what: "raster pose gradients",
                expected: self.evaluations.len(),
                found: pose_grads.len(),
            });
        }
        for (e, g) in self.evaluations.iter().zip(pose_grads) {
            let rotation = e.sample.world_from_camera.rotation;
            let d_epsilon = -Vector3::new(g[3], g[4], g[5]);
            let d_delta = -(rotation * Vector3::new(g[0], g[1], g[2]));
            let j = &e.jacobians;
            for k in 0..j.rotation_wrt_rotation.len() {
                let index = j.first_control_point + k;
                let (Some(r), Some(p)) = (out.rotation.get_mut(index), out.position_m.get_mut(index)) else {
                    return Err(MicrobolometerError::SizeMismatch {
                        what: "control point gradients",
                        expected: index + 1,
                        found: out.rotation.len().min(out.position_m.len()),
                    });
                };
                *r += j.rotation_wrt_rotation[k].transpose() * d_epsilon;
                *p += d_delta * j.position_weights[k];
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::microbolometer::{backward, render, FrameInput, MicrobolometerParams, PixelWeights, UndistortionMap};
    use crate::raster::gaussians::{logit, Gaussian, GaussianMap};
    use crate::raster::{camera::Intrinsics, CpuRasterizer};
    use crate::trajectory::ControlPoint;
    use nalgebra::{Rotation3, UnitQuaternion};

    /// Relative tolerance of the finite-difference check (as the rasterizer's FD tests: f64
    /// renders, central differences; the α-blending's kinks are avoided by smooth splats).
    const FD_RELATIVE: f64 = 1e-3;
    /// Central-difference step, rad and m.
    const FD_STEP: f64 = 1e-6;

    fn scene() -> GaussianMap<f64> {
        let mut map = GaussianMap::new();
        for i in 0..60 {
            let (x, y) = ((i % 10) as f64 * 0.12 - 0.55, (i / 10) as f64 * 0.12 - 0.3);
            map.push(Gaussian {
                mean: [x, y, 1.5 + 0.05 * ((i * 7) % 5) as f64],
                log_scale: [(0.05f64).ln(), (0.04f64).ln(), (0.03f64).ln()],
                rotation: [1.0, 0.0, 0.0, 0.0],
                opacity_logit: logit(0.6),
                intensity: 0.2 + 0.6 * ((i * 37) % 11) as f64 / 11.0,
            });
        }
        map
    }

    fn spline() -> UniformPoseSpline {
        let points = (0..9)
            .map(|k| {
                let a = k as f64 * 0.03;
                ControlPoint {
                    rotation: Rotation3::from_scaled_axis(Vector3::new(0.2 * a, -a, 0.5 * a)),
                    position_m: Vector3::new(0.02 * k as f64, -0.01 * k as f64, 0.015 * (k as f64).sin()),
                }
            })
            .collect();
        UniformPoseSpline::new(-40_000_000, 10_000_000, points).unwrap()
    }

    /// A smooth loss of the microbolometer-aware render (squared error against a fixed
    /// target, so no kink of the L1 loss falls inside a finite-difference step), for a spline.
    fn loss(spline: &UniformPoseSpline, map: &GaussianMap<f64>, weights: &PixelWeights, intrinsics: Intrinsics, target: &[f64]) -> f64 {
        let poses = raster_poses(spline, &weights.schedule, 0).unwrap();
        let frame = FrameInput { intrinsics, poses: &poses.camera_from_world, timestamp_ns: 0, offsets: None };
        let out = render(&CpuRasterizer, map, weights, &frame).unwrap();
        out.image.iter().zip(target).map(|(r, t)| (r - t) * (r - t)).sum()
    }

    #[test]
    fn control_point_gradients_match_finite_differences_through_the_render() {
        let (w, h) = (40, 32);
        let intrinsics = Intrinsics::from_hfov(w, h, 60.0);
        let params = MicrobolometerParams { num_rasters: 3, line_time_ns: 200_000.0, ..Default::default() };
        let weights = PixelWeights::new(&params, &UndistortionMap::identity(w, h)).unwrap();
        let map = scene();
        let spline = spline();
        // A target the trajectory does not reproduce: the map seen from a shifted pose.
        let shifted = Pose::from_parts(Vector3::new(0.01, 0.0, 0.0).into(), UnitQuaternion::from_scaled_axis(Vector3::new(0.0, 0.01, 0.0)));
        let target_view = crate::View { intrinsics, camera_from_world: shifted };
        let target: Vec<f64> = CpuRasterizer.render(&map, &target_view).intensity;
        let target: Vec<f64> = (0..w * h).map(|p| target[p] * 0.9 + 0.05).collect();

        let poses = raster_poses(&spline, &weights.schedule, 0).unwrap();
        let frame = FrameInput { intrinsics, poses: &poses.camera_from_world, timestamp_ns: 0, offsets: None };
        let out = render(&CpuRasterizer, &map, &weights, &frame).unwrap();
        let grad_image: Vec<f64> = out.image.iter().zip(&target).map(|(r, t)| 2.0 * (r - t)).collect();
        let grads = backward(&CpuRasterizer, &map, &weights, &frame, &out, &grad_image).unwrap();
        let mut analytic = ControlPointGradients::zeros(spline.control_points().len());
        poses.accumulate_control_point_gradients(&grads.poses, &mut analytic).unwrap();

        let mut checked = 0;
        let mut worst: f64 = 0.0;
        for k in 0..spline.control_points().len() {
            for axis in 0..6 {
                let perturbed = |e: f64| {
                    let mut s = spline.clone();
                    let mut d = [Vector3::zeros(), Vector3::zeros()];
                    d[axis / 3][axis % 3] = e;
                    let cp = &mut s.control_points_mut()[k];
                    *cp = cp.perturbed(&d[0], &d[1]);
                    s
                };
                let fd = (loss(&perturbed(FD_STEP), &map, &weights, intrinsics, &target)
                    - loss(&perturbed(-FD_STEP), &map, &weights, intrinsics, &target))
                    / (2.0 * FD_STEP);
                let a = if axis < 3 { analytic.rotation[k][axis] } else { analytic.position_m[k][axis - 3] };
                let scale = a.abs().max(fd.abs()).max(1e-6);
                let relative = (a - fd).abs() / scale;
                worst = worst.max(relative);
                assert!(relative < FD_RELATIVE, "control point {k} axis {axis}: analytic {a:.6e}, FD {fd:.6e}");
                checked += usize::from(a.abs() > 1e-6);
            }
        }
        eprintln!("{checked} non-zero control-point gradients checked, worst relative error {worst:.2e}");
        assert!(checked >= 24, "the frame's rasters touch at least four control points: {checked} non-zero gradients");
    }

    #[test]
    fn a_mismatched_gradient_list_is_an_error() {
        let weights = PixelWeights::new(&MicrobolometerParams::default(), &UndistortionMap::identity(16, 8)).unwrap();
        let poses = raster_poses(&spline(), &weights.schedule, 0).unwrap();
        let mut out = ControlPointGradients::zeros(9);
        assert!(poses.accumulate_control_point_gradients(&[[0.0; 6]; 2], &mut out).is_err());
        assert!(poses.accumulate_control_point_gradients(&[[1.0; 6]; 5], &mut ControlPointGradients::zeros(2)).is_err());
        let late = raster_poses(&spline(), &weights.schedule, 1_000_000_000);
        assert!(matches!(late, Err(MicrobolometerError::Trajectory(_))), "a frame outside the spline is an error");
    }
}
