//! Tests of TRGS tracking: the photometric Jacobian against central differences of the
//! render under the rigid control-point correction, and recovery of a perturbed pose.

use super::*;
use crate::microbolometer::{MicrobolometerParams, UndistortionMap};
use crate::raster::gaussians::{logit, Gaussian};
use crate::trajectory::ControlPoint;
use crate::trgs::motion_prior::MotionPrior;
use isotherm_sequence::Pose;
use nalgebra::{Translation3, UnitQuaternion};

fn intrinsics() -> Intrinsics {
    Intrinsics { fx: 60.0, fy: 60.0, cx: 32.0, cy: 24.0, width: 64, height: 48 }
}

/// A textured wall of overlapping Gaussians 2 m ahead, a few nearer blobs in front of it.
fn scene(blobs: bool) -> GaussianMap<f32> {
    let mut map = GaussianMap::new();
    for i in 0..900 {
        let (x, y) = ((i % 30) as f32 * 0.1 - 1.45, (i / 30) as f32 * 0.1 - 1.45);
        let relief = if blobs { 0.4 * (x * 1.7).sin() * (y * 1.3).cos() } else { 0.0 };
        let v = 0.5 + 0.4 * ((x * 3.1).sin() * (y * 2.3).cos());
        map.push(Gaussian {
            mean: [x, y, 2.0 + relief + 0.04 * ((i * 7 + (i / 30) * 3) % 5) as f32],
            log_scale: [(0.07f32).ln(); 3],
            rotation: [1.0, 0.0, 0.0, 0.0],
            opacity_logit: logit(0.95) as f32,
            intensity: v,
        });
    }
    for i in 0..if blobs { 12 } else { 0 } {
        let a = i as f32 * 0.5;
        map.push(Gaussian {
            mean: [0.5 * a.cos(), 0.4 * a.sin(), 1.3],
            log_scale: [(0.06f32).ln(); 3],
            rotation: [1.0, 0.0, 0.0, 0.0],
            opacity_logit: logit(0.8) as f32,
            intensity: if i % 2 == 0 { 0.95 } else { 0.05 },
        });
    }
    map
}

fn spline(offset: [f64; 3], yaw: f64) -> UniformPoseSpline {
    let points = (0..10)
        .map(|k| {
            let t = k as f64 * 0.01;
            let pose = Pose::from_parts(
                Translation3::new(offset[0] + 0.3 * t, offset[1], offset[2]),
                UnitQuaternion::from_euler_angles(0.0, yaw + 0.2 * t, 0.0),
            );
            ControlPoint::from_pose(&pose)
        })
        .collect();
    UniformPoseSpline::new(0, 16_666_667, points).unwrap()
}

fn weights(num_rasters: usize) -> PixelWeights {
    let k = intrinsics();
    let params = MicrobolometerParams { num_rasters, line_time_ns: 100_000.0, ..Default::default() };
    PixelWeights::new(&params, &UndistortionMap::identity(k.width, k.height)).unwrap()
}

const FIRST_ROW_NS: i64 = 60_000_000;

fn input<'a>(map: &'a GaussianMap<f32>, w: &'a PixelWeights, observed: &'a [f32]) -> TrackingInput<'a> {
    TrackingInput {
        backend: Backend::Cpu,
        map,
        weights: w,
        intrinsics: intrinsics(),
        offsets: None,
        observed,
        first_row_ns: FIRST_ROW_NS,
        imu: None,
        prior: None,
    }
}

#[test]
fn the_photometric_jacobian_matches_central_differences_of_the_render() {
    let map = scene(false);
    let s = spline([0.0; 3], 0.0);
    let observed = vec![0.0; 64 * 48];
    // All of the rasters' points free (the rigid case), and the earliest one or two of the
    // last raster's four fixed (every raster then moves by part of the correction only:
    // `RasterFreedom`; the rigid Jacobian is up to 2.3× too large there).
    for num_rasters in [3, 5] {
        let w = weights(num_rasters);
        let inp = input(&map, &w, &observed);
        let offset = *w.schedule.offsets_s.last().unwrap();
        let last = s.evaluate_with_jacobians(FIRST_ROW_NS, offset).unwrap().jacobians.first_control_point;
        for first_free in [0, last + 1, last + 2] {
            let out = render_frame(&s, &inp).unwrap();
            let freedom = raster_freedom(&s, &inp, first_free).unwrap();
            let jac = frame_jacobian(&out, &freedom, &inp);
            let h = 1e-4;
            let (mut dot, mut norm_a, mut norm_b) = ([0.0; 6], [0.0; 6], [0.0; 6]);
            for c in 0..6 {
                let mut step = Vector6::zeros();
                step[c] = h;
                let (mut plus, mut minus) = (s.clone(), s.clone());
                apply(&mut plus, first_free, &step);
                apply(&mut minus, first_free, &(-step));
                let a = render_frame(&plus, &inp).unwrap();
                let b = render_frame(&minus, &inp).unwrap();
                for p in 0..out.image.len() {
                    if jac[p].iter().all(|v| *v == 0.0) {
                        continue;
                    }
                    let fd = ((a.image[p] - b.image[p]) as f64) / (2.0 * h);
                    let an = jac[p][c] as f64;
                    dot[c] += fd * an;
                    norm_a[c] += an * an;
                    norm_b[c] += fd * fd;
                }
            }
            // The direct-method Jacobian is a first-order image-motion model: exact for a smooth
            // surface up to the splats' own change of shape under the motion. (At occlusion
            // boundaries the blended depth makes it under-estimate translation by about 25 %, which
            // only slows convergence: see the next test.) Roll, the weakest column, reaches cosine
            // 0.96 / magnitude 0.93 in the rigid case and 0.91 / 0.88 with points fixed; the rigid
            // Jacobian applied to the partial case is off by 2.3× in magnitude.
            for c in 0..6 {
                let cosine = dot[c] / (norm_a[c].sqrt() * norm_b[c].sqrt());
                let ratio = norm_a[c].sqrt() / norm_b[c].sqrt();
                assert!(
                    cosine > 0.9 && (0.85..1.15).contains(&ratio),
                "L={num_rasters}, first free {first_free} (last raster from {last}): column {c}: cosine {cosine:.3}, magnitude ratio {ratio:.3}"
            );
            }
        }
    }
}

#[test]
fn tracking_recovers_a_perturbed_pose_sharp_and_with_blur() {
    for num_rasters in [1, 5] {
        let map = scene(true);
        let w = weights(num_rasters);
        let truth = spline([0.0; 3], 0.0);
        let inp0 = input(&map, &w, &[]);
        let observed = render_frame(&truth, &TrackingInput { observed: &[], ..inp0 }).unwrap().image;
        let inp = input(&map, &w, &observed);
        let first_free = 0;
        let mut estimate = truth.clone();
        let push = Vector6::new(0.004, -0.006, 0.003, 0.01, -0.008, 0.012);
        apply(&mut estimate, first_free, &push);
        let params = TrackingParams { max_iterations: 30, ..Default::default() };
        let report = track(&mut estimate, first_free, &inp, &params).unwrap();
        let t = FIRST_ROW_NS + 7_000_000;
        let (a, b) = (estimate.pose(t).unwrap(), truth.pose(t).unwrap());
        let position_error = (a.translation.vector - b.translation.vector).norm();
        let rotation_error = a.rotation.angle_to(&b.rotation);
        assert!(position_error < 2e-3 && rotation_error < 1e-3, "L={num_rasters}: {position_error} m, {rotation_error} rad, {report:?}");
        assert!(report.iterations >= 2 && report.mean_abs_residual < 2e-3, "{report:?}");
    }
}

/// The motion prior enters tracking with its weight: a prior whose mean is 3 cm off the truth
/// moves the tracked pose along the photometrically weak optical axis in proportion to λ (none
/// at λ = 0, most of the way at a λ far above the photometric cost), and never off the image's
/// well-constrained axes by as much.
#[test]
fn the_motion_prior_pulls_the_tracked_pose_towards_its_mean_by_its_weight() {
    let map = scene(true);
    let w = weights(1);
    let truth = spline([0.0; 3], 0.0);
    let observed = render_frame(&truth, &input(&map, &w, &[])).unwrap().image;
    let t = FIRST_ROW_NS + 7_000_000;
    let true_pose = truth.pose(t).unwrap();
    let offset = Vector3::new(0.0, 0.0, 0.03);
    let mean = Pose::from_parts(Translation3::from(true_pose.translation.vector + true_pose.rotation * offset), true_pose.rotation);
    let params = TrackingParams { max_iterations: 30, ..Default::default() };
    let pulled = |weight: f64| {
        let prior = (weight > 0.0).then_some(MotionPrior {
            timestamp_ns: t,
            predicted_world_from_camera: mean,
            rotation_sigma_rad: 1e-3,
            position_sigma: 1e-3,
            weight,
        });
        let inp = TrackingInput { prior, ..input(&map, &w, &observed) };
        let mut estimate = truth.clone();
        track(&mut estimate, 0, &inp, &params).unwrap();
        let moved = true_pose.rotation.inverse() * (estimate.pose(t).unwrap().translation.vector - true_pose.translation.vector);
        moved.z / offset.z
    };
    let shares: Vec<f64> = [0.0, 1e-8, 1e-2].iter().map(|&l| pulled(l)).collect();
    eprintln!("share of the prior's 3 cm offset taken at λ = 0, 1e-8, 1e-2: {shares:.3?}");
    assert!(shares[0].abs() < 0.02, "no prior: stays at the truth, {shares:?}");
    assert!(shares[1] > shares[0] + 0.01 && shares[1] < shares[2], "the pull grows with λ: {shares:?}");
    assert!(shares[2] > 0.8, "a dominant prior takes most of the offset: {shares:?}");
}
