//! Least-squares fit of a [`UniformPoseSpline`] to sampled poses, and TRGS-SLAM's extension of
//! the spline by fitting its new control points to predicted poses (§4, tracking).
//!
//! Minimises ½·Σ_s |Log(R_sᵀ·R(t_s))/σ_R|² + |(p(t_s) − p_s)/σ_p|² over the free control points
//! by Levenberg–Marquardt: each residual's Jacobian is J_r⁻¹(r)·∂ε/∂δ_k for rotations and
//! w_k·I for positions ([`super::bspline::SplineJacobians`]); a sample touches 4 consecutive
//! control points, so JᵀJ is banded with half-bandwidth 4·6 − 1 and is solved by the banded
//! Cholesky of [`super::banded`] (linear in the trajectory length). Marquardt's damping
//! H_ii ← H_ii + μ·max(H_ii, floor) keeps the step defined for control points no sample sees.
//! Steps are applied as R_k ← R_k·Exp(δ_k), p_k ← p_k + Δ_k; a step is kept only if it lowers
//! the cost. The fit initialises control point k with the pose interpolated at t_0 + (k − 1)·Δt
//! (where its basis function peaks).

use super::banded::BandedNormalEquations;
use super::bspline::{ControlPoint, UniformPoseSpline, MAX_EXTENSION, ORDER};
use super::so3;
use super::{Result, TrajectoryError};
use isotherm_sequence::{Pose, StampedPose};
use nalgebra::Vector3;
use std::ops::Range;

/// Unknowns per control point: rotation (3) then position (3).
const DOF: usize = 6;

/// Options of a spline fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitOptions {
    /// Knot interval of a new spline, ns (TRGS: half the frame period; 1/60 s here).
    pub knot_interval_ns: i64,
    /// Rotation residual scale, rad.
    pub rotation_sigma_rad: f64,
    /// Position residual scale, m.
    pub position_sigma_m: f64,
    /// Most Levenberg–Marquardt iterations.
    pub max_iterations: usize,
    /// Initial damping μ.
    pub initial_damping: f64,
    /// Stop when an accepted step lowers the cost by less than this fraction.
    pub relative_cost_tolerance: f64,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            knot_interval_ns: 16_666_667,
            rotation_sigma_rad: 1e-3,
            position_sigma_m: 1e-3,
            max_iterations: 30,
            initial_damping: 1e-6,
            relative_cost_tolerance: 1e-10,
        }
    }
}

/// How a fit went.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitReport {
    /// Accepted Levenberg–Marquardt steps.
    pub iterations: usize,
    /// ½·Σ|r|² before the fit.
    pub initial_cost: f64,
    /// ½·Σ|r|² after it.
    pub final_cost: f64,
    /// RMS rotation error over the samples, rad.
    pub rotation_rms_rad: f64,
    /// Largest rotation error, rad.
    pub rotation_max_rad: f64,
    /// RMS position error, m.
    pub position_rms_m: f64,
    /// Largest position error, m.
    pub position_max_m: f64,
}

/// A fitted spline and its report.
#[derive(Debug, Clone, PartialEq)]
pub struct SplineFit {
    /// The spline, covering [first sample, last sample].
    pub spline: UniformPoseSpline,
    /// How the fit went.
    pub report: FitReport,
}

fn check_samples(samples: &[StampedPose]) -> Result<()> {
    if samples.is_empty() {
        return Err(TrajectoryError::Fit("no pose samples".into()));
    }
    if samples.windows(2).any(|w| w[1].timestamp_ns <= w[0].timestamp_ns) {
        return Err(TrajectoryError::Fit("pose sample times must strictly increase".into()));
    }
    Ok(())
}

fn check_options(options: &FitOptions) -> Result<()> {
    if !(options.rotation_sigma_rad > 0.0 && options.position_sigma_m > 0.0 && options.initial_damping > 0.0) {
        return Err(TrajectoryError::Fit("sigmas and the initial damping must be positive".into()));
    }
    Ok(())
}

/// The sampled pose interpolated at `timestamp_ns` (clamped to the samples; slerp and lerp).
fn interpolate(samples: &[StampedPose], timestamp_ns: i64) -> Pose {
    let after = samples.partition_point(|s| s.timestamp_ns < timestamp_ns);
    if after == 0 {
        return samples[0].pose;
    }
    if after == samples.len() {
        return samples[samples.len() - 1].pose;
    }
    let (a, b) = (&samples[after - 1], &samples[after]);
    let w = (timestamp_ns - a.timestamp_ns) as f64 / (b.timestamp_ns - a.timestamp_ns) as f64;
    a.pose.lerp_slerp(&b.pose, w)
}

/// Fits a new spline to `samples` (sorted, distinct times) from the first sample to the last.
pub fn fit_spline(samples: &[StampedPose], options: &FitOptions) -> Result<SplineFit> {
    check_samples(samples)?;
    let start_ns = samples[0].timestamp_ns;
    let span_ns = samples[samples.len() - 1].timestamp_ns as i128 - start_ns as i128;
    let knot = options.knot_interval_ns;
    if knot <= 0 {
        return Err(TrajectoryError::InvalidSpline(format!("knot interval must be positive, found {knot} ns")));
    }
    let count = (span_ns + knot as i128 - 1) / knot as i128 + 3;
    if count > MAX_EXTENSION as i128 {
        return Err(TrajectoryError::Fit(format!("{count} control points exceed the limit of {MAX_EXTENSION}")));
    }
    let count = count as i64;
    let points =
        (0..count).map(|k| ControlPoint::from_pose(&interpolate(samples, start_ns.saturating_add((k - 1).saturating_mul(knot))))).collect();
    let mut spline = UniformPoseSpline::new(start_ns, options.knot_interval_ns, points)?;
    let free = 0..spline.control_points().len();
    let report = refine_control_points(&mut spline, samples, free, options)?;
    Ok(SplineFit { spline, report })
}

/// TRGS's extension by prediction: extends `spline` to the last prediction by duplication, then
/// fits only the new control points to the predicted poses (the others stay fixed).
pub fn extend_with_predictions(spline: &mut UniformPoseSpline, predictions: &[StampedPose], options: &FitOptions) -> Result<FitReport> {
    check_samples(predictions)?;
    let old_count = spline.control_points().len();
    spline.extend_to(predictions[predictions.len() - 1].timestamp_ns)?;
    let free = old_count..spline.control_points().len();
    refine_control_points(spline, predictions, free, options)
}

/// Per-sample errors of a spline against the samples.
struct Errors {
    cost: f64,
    rotation_rad: Vec<f64>,
    position_m: Vec<f64>,
}

fn errors(spline: &UniformPoseSpline, samples: &[StampedPose], options: &FitOptions) -> Result<Errors> {
    let mut out = Errors { cost: 0.0, rotation_rad: Vec::with_capacity(samples.len()), position_m: Vec::with_capacity(samples.len()) };
    for s in samples {
        let pose = spline.pose(s.timestamp_ns)?;
        let rotation = so3::log(&(s.pose.rotation.inverse() * pose.rotation).to_rotation_matrix()).norm();
        let position = (pose.translation.vector - s.pose.translation.vector).norm();
        out.cost += 0.5 * ((rotation / options.rotation_sigma_rad).powi(2) + (position / options.position_sigma_m).powi(2));
        out.rotation_rad.push(rotation);
        out.position_m.push(position);
    }
    Ok(out)
}

/// Gauss–Newton normal equations over the free control points.
fn normal_equations(
    spline: &UniformPoseSpline,
    samples: &[StampedPose],
    free: &Range<usize>,
    options: &FitOptions,
) -> Result<BandedNormalEquations> {
    let mut equations = BandedNormalEquations::new(free.len() * DOF, ORDER * DOF - 1);
    let mut columns = Vec::with_capacity(ORDER * DOF);
    let mut jacobian = Vec::with_capacity(DOF * ORDER * DOF);
    for s in samples {
        let e = spline.evaluate_with_jacobians(s.timestamp_ns, 0.0)?;
        let j = &e.jacobians;
        let first = j.first_control_point;
        if first + ORDER <= free.start || first >= free.end {
            continue;
        }
        let raw = so3::log(&(s.pose.rotation.inverse() * e.sample.world_from_camera.rotation).to_rotation_matrix());
        let residual_rotation = raw / options.rotation_sigma_rad;
        let residual_position = (e.sample.world_from_camera.translation.vector - s.pose.translation.vector) / options.position_sigma_m;
        let log_jacobian = so3::right_jacobian_inverse(&raw) / options.rotation_sigma_rad;
        let active: Vec<usize> = (0..ORDER).filter(|k| free.contains(&(first + k))).collect();
        columns.clear();
        for &k in &active {
            columns.extend((0..DOF).map(|d| (first + k - free.start) * DOF + d));
        }
        jacobian.clear();
        jacobian.resize(DOF * columns.len(), 0.0);
        let width = columns.len();
        for (slot, &k) in active.iter().enumerate() {
            let rotation_block = log_jacobian * j.rotation_wrt_rotation[k];
            for r in 0..3 {
                for c in 0..3 {
                    jacobian[r * width + slot * DOF + c] = rotation_block[(r, c)];
                }
                jacobian[(3 + r) * width + slot * DOF + 3 + r] = j.position_weights[k] / options.position_sigma_m;
            }
        }
        let residual =
            [residual_rotation.x, residual_rotation.y, residual_rotation.z, residual_position.x, residual_position.y, residual_position.z];
        equations.accumulate(&columns, &jacobian, &residual)?;
    }
    Ok(equations)
}

fn apply_step(spline: &UniformPoseSpline, free: &Range<usize>, step: &[f64]) -> UniformPoseSpline {
    let mut out = spline.clone();
    for (slot, k) in free.clone().enumerate() {
        let d = &step[slot * DOF..(slot + 1) * DOF];
        let point = out.control_points()[k].perturbed(&Vector3::new(d[0], d[1], d[2]), &Vector3::new(d[3], d[4], d[5]));
        out.control_points_mut()[k] = point;
    }
    out
}

fn damped(equations: &BandedNormalEquations, damping: f64) -> BandedNormalEquations {
    let mut out = equations.clone();
    let largest = (0..out.size()).map(|i| out.diagonal(i)).fold(0.0, f64::max);
    let floor = 1e-9 * largest.max(1.0);
    for i in 0..out.size() {
        let d = out.diagonal(i);
        out.add_to_diagonal(i, damping * d.max(floor));
    }
    out
}

/// Levenberg–Marquardt on the control points in `free` (indices into the spline), the others
/// fixed; every sample time must lie in the spline's range.
pub fn refine_control_points(
    spline: &mut UniformPoseSpline,
    samples: &[StampedPose],
    free: Range<usize>,
    options: &FitOptions,
) -> Result<FitReport> {
    check_samples(samples)?;
    check_options(options)?;
    if free.end > spline.control_points().len() || free.start > free.end {
        return Err(TrajectoryError::Fit(format!("free control points {free:?} outside 0..{}", spline.control_points().len())));
    }
    let mut current = errors(spline, samples, options)?;
    let initial_cost = current.cost;
    let (mut damping, mut iterations) = (options.initial_damping, 0);
    while iterations < options.max_iterations && !free.is_empty() && current.cost > 0.0 {
        let equations = normal_equations(spline, samples, &free, options)?;
        let mut accepted = None;
        while damping < 1e12 {
            let step = damped(&equations, damping).solve()?;
            let candidate = apply_step(spline, &free, &step);
            let candidate_errors = errors(&candidate, samples, options)?;
            if candidate_errors.cost < current.cost {
                accepted = Some((candidate, candidate_errors));
                damping = (damping * 0.1).max(1e-15);
                break;
            }
            damping *= 10.0;
        }
        let Some((candidate, candidate_errors)) = accepted else { break };
        let decrease = current.cost - candidate_errors.cost;
        *spline = candidate;
        current = candidate_errors;
        iterations += 1;
        if decrease <= options.relative_cost_tolerance * (current.cost + decrease) {
            break;
        }
    }
    Ok(report(iterations, initial_cost, &current))
}

fn report(iterations: usize, initial_cost: f64, errors: &Errors) -> FitReport {
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt();
    let max = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
    FitReport {
        iterations,
        initial_cost,
        final_cost: errors.cost,
        rotation_rms_rad: rms(&errors.rotation_rad),
        rotation_max_rad: max(&errors.rotation_rad),
        position_rms_m: rms(&errors.position_m),
        position_max_m: max(&errors.position_m),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::test_support::{random_spline, Lcg};

    fn samples_of(spline: &UniformPoseSpline, per_knot: i64) -> Vec<StampedPose> {
        let step = spline.knot_interval_ns() / per_knot;
        (0..)
            .map(|k| spline.start_ns() + k * step)
            .take_while(|&t| t <= spline.end_ns())
            .map(|t| StampedPose { timestamp_ns: t, pose: spline.pose(t).unwrap_or_else(|e| panic!("{e}")) })
            .collect()
    }

    #[test]
    fn fit_recovers_a_spline_from_its_own_samples() {
        let mut rng = Lcg::new(21);
        let truth = random_spline(&mut rng, 40, 20_000_000, 0.6);
        let samples = samples_of(&truth, 5);
        let options = FitOptions { knot_interval_ns: truth.knot_interval_ns(), ..FitOptions::default() };
        let fit = fit_spline(&samples, &options).unwrap();
        assert_eq!(fit.spline.control_points().len(), truth.control_points().len());
        assert!(fit.report.rotation_max_rad < 1e-10 && fit.report.position_max_m < 1e-10, "{:?}", fit.report);
        assert!(fit.report.final_cost < 1e-12 * fit.report.initial_cost.max(1.0), "{:?}", fit.report);
        for (a, b) in fit.spline.control_points().iter().zip(truth.control_points()) {
            assert!((a.position_m - b.position_m).norm() < 1e-8);
            assert!(so3::log(&(a.rotation.inverse() * b.rotation)).norm() < 1e-8);
        }
    }

    #[test]
    fn extension_fits_only_the_new_control_points_to_predictions() {
        let mut rng = Lcg::new(22);
        let truth = random_spline(&mut rng, 20, 20_000_000, 0.5);
        let mut spline = UniformPoseSpline::new(truth.start_ns(), truth.knot_interval_ns(), truth.control_points()[..14].to_vec()).unwrap();
        let old = spline.control_points().to_vec();
        let predictions: Vec<StampedPose> =
            samples_of(&truth, 10).into_iter().filter(|s| s.timestamp_ns > spline.end_ns() - truth.knot_interval_ns()).collect();
        let report = extend_with_predictions(&mut spline, &predictions, &FitOptions::default()).unwrap();
        assert_eq!(spline.control_points().len(), truth.control_points().len());
        assert_eq!(&spline.control_points()[..14], &old[..]);
        assert!(report.position_max_m < 1e-9 && report.rotation_max_rad < 1e-9, "{report:?}");
        assert!(report.iterations > 0);
    }

    #[test]
    fn bad_inputs_are_errors() {
        let mut rng = Lcg::new(23);
        let truth = random_spline(&mut rng, 6, 20_000_000, 0.5);
        let mut samples = samples_of(&truth, 2);
        assert!(fit_spline(&[], &FitOptions::default()).is_err());
        samples.swap(0, 1);
        assert!(fit_spline(&samples, &FitOptions::default()).is_err());
        samples.swap(0, 1);
        let mut spline = truth.clone();
        let late = [StampedPose { timestamp_ns: truth.end_ns() + 1, pose: Pose::identity() }];
        assert!(matches!(refine_control_points(&mut spline, &late, 0..6, &FitOptions::default()), Err(TrajectoryError::OutOfRange { .. })));
        assert!(refine_control_points(&mut spline, &samples, 0..7, &FitOptions::default()).is_err());
        let zero_sigma = FitOptions { position_sigma_m: 0.0, ..FitOptions::default() };
        assert!(refine_control_points(&mut spline, &samples, 0..6, &zero_sigma).is_err());
    }
}
