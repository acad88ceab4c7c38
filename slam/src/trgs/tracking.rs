//! TRGS-SLAM tracking (§3): with the Gaussians, FPN and biases frozen, the control points that
//! shape the new frame are fitted to its raw image through the microbolometer-aware render
//! (and to the IMU samples of its time span through [`super::imu_terms`]).
//!
//! # Method (a deviation from the official ≤ 100 Adam steps, for a 2-core CPU budget)
//! The unknown is a rigid correction (ε, δ) of every control point from `first_free` on,
//! R_k ← R_k·Exp(ε), p_k ← p_k + δ. For a cumulative B-spline this right-multiplies the
//! rotation of every time whose control points are all free by Exp(ε) and adds δ to its
//! position exactly (Σ B̃ = 1 and Exp(Dᵀω) = Dᵀ·Exp(ω)·D), so the frame's pose moves rigidly
//! while the motion inside the frame (blur, rolling shutter) keeps its prediction.
//! Levenberg–Marquardt on ½·mean_p ρ_Huber(n̂_p − y_p) + ½·ℓ_IMU + ℓ_prior
//! ([`super::motion_prior`]), with the photometric
//! Jacobian of the direct methods: each sharp raster's pixel q with rendered depth z moves by
//! `∂q/∂ξ = ∂π/∂X·[I | −[X]×]` under camera_from_world ← exp(ξ)·camera_from_world, so
//! ∂R_l(q)/∂ξ = −∇R_l(q)·∂q/∂ξ (central differences for ∇R_l, pixels with rendered opacity
//! above ½ only); ξ = (−R_lᵀδ, −ε) for raster l's rotation R_l, and the raw pixels combine the
//! rasters' Jacobians with the same weights and taps as their intensities. Steps stop when
//! |δ| and |ε| fall below the convergence thresholds (the official criterion), after
//! `max_iterations`, or when a step does not lower the cost (it is then undone).
//!
//! When `first_free` leaves some of a raster's four control points fixed (the caller keeps
//! the points that shape earlier frames' poses fixed), the raster moves by part of the
//! correction only: its rotation by A_l·ε, A_l = Σ_free ∂ε_l/∂δ_k, and its position by b_l·δ,
//! b_l = Σ_free B_k (the spline's Jacobians), and the raster's Jacobian is mapped through them
//! (A_l = I, b_l = 1 when all four are free: the rigid case above).

use super::config::TrackingParams;
use super::imu_terms::ImuContext;
use super::motion_prior::MotionPrior;
use crate::microbolometer::render::combine;
use crate::microbolometer::{raster_poses, render, FrameInput, MicrobolometerRender, PixelWeights, SensorOffsets};
use crate::raster::camera::Intrinsics;
use crate::raster::{Backend, Render};
use crate::trajectory::UniformPoseSpline;
use crate::GaussianMap;
use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};
use rayon::prelude::*;

/// What one frame's tracking sees.
#[derive(Debug, Clone, Copy)]
pub struct TrackingInput<'a> {
    /// Rasterizer.
    pub backend: Backend,
    /// The frozen map.
    pub map: &'a GaussianMap<f32>,
    /// Weights of the current render mode (sharp or L rasters).
    pub weights: &'a PixelWeights,
    /// Raster intrinsics.
    pub intrinsics: Intrinsics,
    /// Frozen FPN and intensity splines.
    pub offsets: Option<&'a SensorOffsets<f32>>,
    /// The observed image, scaled counts in the raw grid.
    pub observed: &'a [f32],
    /// First pixel's readout time, ns.
    pub first_row_ns: i64,
    /// IMU terms (None: vision only).
    pub imu: Option<ImuContext<'a>>,
    /// The motion prior on the frame's pose (None: off).
    pub prior: Option<MotionPrior>,
}

/// How tracking went.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrackingReport {
    /// Accepted Gauss–Newton steps.
    pub iterations: usize,
    /// Converged by the thresholds.
    pub converged: bool,
    /// Mean absolute photometric residual at the end.
    pub mean_abs_residual: f64,
    /// Fraction of raw pixels with a Jacobian (rendered opacity above ½).
    pub covered_fraction: f64,
    /// Total |δ| applied, map units.
    pub position_correction: f64,
    /// Total |ε| applied, rad.
    pub rotation_correction_rad: f64,
    /// Time of the first render (at the prediction), ms.
    pub first_render_ms: f64,
}

fn render_frame(spline: &UniformPoseSpline, input: &TrackingInput) -> crate::Result<MicrobolometerRender<f32>> {
    let poses = raster_poses(spline, &input.weights.schedule, input.first_row_ns).map_err(invalid)?;
    let frame = FrameInput {
        intrinsics: input.intrinsics,
        poses: &poses.camera_from_world,
        timestamp_ns: input.first_row_ns,
        offsets: input.offsets,
    };
    render(&input.backend, input.map, input.weights, &frame).map_err(invalid)
}

pub(crate) fn invalid(e: impl std::fmt::Display) -> crate::SlamError {
    crate::SlamError::Invalid(e.to_string())
}

/// How much of a correction of the free control points reaches one raster's pose.
#[derive(Debug, Clone, Copy)]
struct RasterFreedom {
    /// world_from_camera rotation of the raster.
    rotation: nalgebra::Rotation3<f64>,
    /// ∂ε_raster/∂ε (A_l of the module documentation).
    rotation_share: Matrix3<f64>,
    /// ∂p_raster/∂δ (b_l).
    position_share: f64,
}

/// (A, b) of a spline time under a correction of the control points from `first_free` on:
/// A = Σ_free ∂ε_t/∂δ_k (how much of ε reaches the time's rotation), b = Σ_free B_k (of δ).
pub(crate) fn free_shares(j: &crate::trajectory::SplineJacobians, first_free: usize) -> (Matrix3<f64>, f64) {
    let free = |k: usize| j.first_control_point + k >= first_free;
    (
        (0..j.rotation_wrt_rotation.len()).filter(|&k| free(k)).map(|k| j.rotation_wrt_rotation[k]).sum(),
        (0..j.position_weights.len()).filter(|&k| free(k)).map(|k| j.position_weights[k]).sum(),
    )
}

/// The rasters' [`RasterFreedom`] under a correction of the control points from `first_free` on.
fn raster_freedom(spline: &UniformPoseSpline, input: &TrackingInput, first_free: usize) -> crate::Result<Vec<RasterFreedom>> {
    let poses = raster_poses(spline, &input.weights.schedule, input.first_row_ns).map_err(invalid)?;
    Ok(poses
        .evaluations()
        .iter()
        .map(|e| {
            let (rotation_share, position_share) = free_shares(&e.jacobians, first_free);
            RasterFreedom { rotation: e.sample.world_from_camera.rotation.to_rotation_matrix(), rotation_share, position_share }
        })
        .collect())
}

/// Per raster pixel, ∂R(q)/∂(ε, δ) as six channel images (zero where the opacity is ≤ ½).
fn raster_jacobian(r: &Render<f32>, k: &Intrinsics, freedom: &RasterFreedom) -> [Vec<f32>; 6] {
    let world_from_camera_rotation = &freedom.rotation;
    let (w, h) = (r.width, r.height);
    let rows: Vec<[f32; 6]> = (0..w * h)
        .into_par_iter()
        .with_min_len(1024)
        .map(|i| {
            let (x, y) = (i % w, i / w);
            let alpha = r.opacity[i];
            if alpha <= 0.5 || x == 0 || y == 0 || x + 1 == w || y + 1 == h {
                return [0.0; 6];
            }
            let gx = 0.5 * (r.intensity[i + 1] - r.intensity[i - 1]) as f64;
            let gy = 0.5 * (r.intensity[i + w] - r.intensity[i - w]) as f64;
            let z = (r.depth[i] / alpha) as f64;
            if !(z > 1e-6) {
                return [0.0; 6];
            }
            let (xn, yn) = ((x as f64 + 0.5 - k.cx) / k.fx, (y as f64 + 0.5 - k.cy) / k.fy);
            let point = Vector3::new(xn * z, yn * z, z);
            // g = ∇R·∂π/∂X (a row 3-vector); ∂R/∂ρ = −g, ∂R/∂θ = −g·(−[X]×) = −(X × g)ᵀ… as rows.
            let g = Vector3::new(gx * k.fx / z, gy * k.fy / z, -(gx * k.fx * point.x + gy * k.fy * point.y) / (z * z));
            let d_rho = -g;
            let d_theta = -point.cross(&g);
            // ξ = (−R_lᵀδ, −ε): ∂/∂ε = −∂/∂θ, ∂/∂δ = −R_l·∂/∂ρ.
            let d_eps = freedom.rotation_share.transpose() * -d_theta;
            let d_delta = -(world_from_camera_rotation * d_rho) * freedom.position_share;
            [d_eps.x as f32, d_eps.y as f32, d_eps.z as f32, d_delta.x as f32, d_delta.y as f32, d_delta.z as f32]
        })
        .collect();
    std::array::from_fn(|c| rows.iter().map(|r| r[c]).collect())
}

/// Raw-pixel Jacobian rows: the rasters' Jacobians combined like their intensities.
fn frame_jacobian(out: &MicrobolometerRender<f32>, freedom: &[RasterFreedom], input: &TrackingInput) -> Vec<[f32; 6]> {
    let per_raster: Vec<[Vec<f32>; 6]> = out.rasters.iter().zip(freedom).map(|(r, f)| raster_jacobian(r, &input.intrinsics, f)).collect();
    let channels: Vec<Vec<f32>> = (0..6)
        .map(|c| {
            let views: Vec<&[f32]> = per_raster.iter().map(|j| j[c].as_slice()).collect();
            combine(input.weights, &views)
        })
        .collect();
    (0..out.image.len()).map(|p| std::array::from_fn(|c| channels[c][p])).collect()
}

fn huber_weight(r: f64, k: f64) -> f64 {
    if r.abs() <= k {
        1.0
    } else {
        k / r.abs()
    }
}

fn huber_cost(r: f64, k: f64) -> f64 {
    if r.abs() <= k {
        0.5 * r * r
    } else {
        k * (r.abs() - 0.5 * k)
    }
}

/// Photometric cost (mean Huber) and mean absolute residual of a render.
fn photometric_cost(image: &[f32], observed: &[f32], huber: f64) -> (f64, f64) {
    let n = image.len() as f64;
    let (mut cost, mut abs) = (0.0, 0.0);
    for (&a, &b) in image.iter().zip(observed) {
        let r = (a - b) as f64;
        cost += huber_cost(r, huber);
        abs += r.abs();
    }
    (cost / n, abs / n)
}

/// ½·ℓ_IMU + ℓ_prior of the spline.
fn motion_cost(spline: &UniformPoseSpline, input: &TrackingInput) -> f64 {
    let imu = input.imu.as_ref().map_or(0.0, |c| {
        0.5 * c.accumulate_gradients(spline, &mut crate::microbolometer::ControlPointGradients::zeros(spline.control_points().len())).loss
    });
    imu + input.prior.as_ref().map_or(0.0, |p| p.cost(spline))
}

fn apply(spline: &mut UniformPoseSpline, first_free: usize, step: &Vector6<f64>) {
    let (eps, delta) = (Vector3::new(step[0], step[1], step[2]), Vector3::new(step[3], step[4], step[5]));
    for cp in spline.control_points_mut().iter_mut().skip(first_free) {
        *cp = cp.perturbed(&eps, &delta);
    }
}

/// Rejected Levenberg–Marquardt steps in a row before tracking gives up.
const MAX_REJECTED_STEPS: usize = 4;

/// The normal equations at the current render (None when too few pixels are covered).
fn normal_equations(
    out: &MicrobolometerRender<f32>,
    input: &TrackingInput,
    spline: &UniformPoseSpline,
    first_free: usize,
    params: &TrackingParams,
    report: &mut TrackingReport,
) -> crate::Result<Option<(Matrix6<f64>, Vector6<f64>)>> {
    let freedom = raster_freedom(spline, input, first_free)?;
    let jac = frame_jacobian(out, &freedom, input);
    let n = out.image.len() as f64;
    let (mut h, mut b) = (Matrix6::<f64>::zeros(), Vector6::<f64>::zeros());
    let mut covered = 0usize;
    for ((j, &a), &y) in jac.iter().zip(&out.image).zip(input.observed) {
        if j.iter().all(|v| *v == 0.0) {
            continue;
        }
        covered += 1;
        let r = (a - y) as f64;
        let w = huber_weight(r, params.huber) / n;
        let jv = Vector6::from_iterator(j.iter().map(|&v| v as f64));
        h += jv * jv.transpose() * w;
        b += jv * (r * w);
    }
    report.covered_fraction = covered as f64 / n;
    if covered < 12 {
        return Ok(None);
    }
    if let Some(imu) = &input.imu {
        imu.add_rigid_normal_equations(spline, first_free, &mut h, &mut b);
    }
    if let Some(prior) = &input.prior {
        prior.add_normal_equations(spline, first_free, &mut h, &mut b);
    }
    Ok(Some((h, b)))
}

/// Tracks one frame by moving the control points from `first_free` on.
pub fn track(
    spline: &mut UniformPoseSpline,
    first_free: usize,
    input: &TrackingInput,
    params: &TrackingParams,
) -> crate::Result<TrackingReport> {
    let mut report = TrackingReport::default();
    let render_start = std::time::Instant::now();
    let mut out = render_frame(spline, input)?;
    report.first_render_ms = render_start.elapsed().as_secs_f64() * 1e3;
    let (photo, mut mean_abs) = photometric_cost(&out.image, input.observed, params.huber);
    let mut cost = photo + motion_cost(spline, input);
    let mut damping = params.damping;
    let mut rejected = 0;
    let mut normal = None;
    while report.iterations < params.max_iterations && rejected < MAX_REJECTED_STEPS {
        let (h, b) = match normal.take() {
            Some(hb) => hb,
            None => {
                let Some(hb) = normal_equations(&out, input, spline, first_free, params, &mut report)? else { break };
                hb
            }
        };
        let mut damped = h;
        for k in 0..6 {
            damped[(k, k)] += damping * h[(k, k)].max(1e-12);
        }
        let Some(step) = damped.cholesky().map(|c| -c.solve(&b)) else { break };
        let previous = spline.clone();
        apply(spline, first_free, &step);
        let new_out = render_frame(spline, input)?;
        let (new_photo, new_abs) = photometric_cost(&new_out.image, input.observed, params.huber);
        let new_cost = new_photo + motion_cost(spline, input);
        if !(new_cost <= cost) {
            // Rejected: undo, damp harder, and retry from the same normal equations.
            *spline = previous;
            damping = (damping * 10.0).max(1e-4);
            rejected += 1;
            normal = Some((h, b));
            continue;
        }
        damping = (damping / 3.0).max(1e-7);
        (out, mean_abs, cost) = (new_out, new_abs, new_cost);
        report.iterations += 1;
        let (rot, pos) = (Vector3::new(step[0], step[1], step[2]).norm(), Vector3::new(step[3], step[4], step[5]).norm());
        report.rotation_correction_rad += rot;
        report.position_correction += pos;
        if pos < params.convergence_position && rot < params.convergence_rotation_rad {
            report.converged = true;
            break;
        }
    }
    report.mean_abs_residual = mean_abs;
    Ok(report)
}

#[cfg(test)]
#[path = "tracking_tests.rs"]
mod tests;
