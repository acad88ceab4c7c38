//! The microbolometer renderer against its oracles: closed-form weights against quadrature,
//! bad input, and every gradient against central finite differences in f64 (the L-raster
//! render against a brute-force integration is in `convergence_tests.rs`).

use super::*;
use crate::raster::camera::Intrinsics;
use crate::raster::gaussians::{Gaussian, GaussianMap};
use crate::raster::reference;
use crate::raster::CpuRasterizer;
use crate::trajectory::se3;
use crate::View;
use isotherm_sequence::Pose;
use nalgebra::UnitQuaternion;

/// splitmix64.
pub(super) struct Rng(pub(super) u64);

impl Rng {
    pub(super) fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        lo + (hi - lo) * (((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64)
    }
}

/// Weights are normalised integrals: their sum is 1 to rounding.
const WEIGHT_SUM_TOLERANCE: f64 = 1e-12;
/// Closed form against a 20 000-interval midpoint rule (error ~ (h/τ)² ≈ 1e-9).
const QUADRATURE_TOLERANCE: f64 = 1e-7;

#[test]
fn closed_form_weights_match_quadrature_and_sum_to_one() {
    let params = MicrobolometerParams::default();
    let schedule = RasterSchedule::new(&params, 320, 256).unwrap();
    eprintln!("raster offsets (ms): {:?}", schedule.offsets_s.iter().map(|t| t * 1e3).collect::<Vec<_>>());
    assert_eq!(schedule.len(), 5);
    assert!((schedule.offsets_s[4] - 255.0 * 27.8e-6).abs() < 1e-15);
    assert!((schedule.offsets_s[4] - schedule.offsets_s[0] - 0.036).abs() < 1e-15);
    for t_p in [schedule.offsets_s[0], 0.0, 0.0035, schedule.offsets_s[4]] {
        let mut w = vec![0.0; 5];
        weights::temporal_weights(&schedule.offsets_s, params.tau_s, t_p, &mut w);
        // Quadrature of the same definition.
        let t = &schedule.offsets_s;
        let (n, a) = (20_000, t[0]);
        let mut q = [0.0; 5];
        let mut total = 0.0;
        for i in 0..n {
            let s = a + (t_p - a) * (i as f64 + 0.5) / n as f64;
            let k = ((s - t_p) / params.tau_s).exp();
            total += k;
            for (l, ql) in q.iter_mut().enumerate() {
                let hat = match (s <= t[l], l) {
                    (true, 0) => 1.0,
                    (true, _) => (s - t[l - 1]) / (t[l] - t[l - 1]),
                    (false, 4) => 1.0,
                    (false, _) => (t[l + 1] - s) / (t[l + 1] - t[l]),
                };
                *ql += k * hat.clamp(0.0, 1.0);
            }
        }
        let sum: f64 = w.iter().sum();
        eprintln!("t_p = {:.3} ms: w = {w:.5?} (sum − 1 = {:.1e})", t_p * 1e3, sum - 1.0);
        assert!((sum - 1.0).abs() < WEIGHT_SUM_TOLERANCE);
        assert!(w.iter().all(|&v| v >= 0.0));
        if total > 0.0 {
            for l in 0..5 {
                assert!((w[l] - q[l] / total).abs() < QUADRATURE_TOLERANCE, "l {l}: {} vs {}", w[l], q[l] / total);
            }
        }
    }
    // Sharp mode: one raster at mid-readout.
    let sharp = RasterSchedule::new(&params.sharp(), 320, 256).unwrap();
    assert!(sharp.sharp && (sharp.offsets_s[0] - 0.5 * 255.0 * 27.8e-6).abs() < 1e-15);
    assert_eq!(sharp.times_ns(1_000), vec![1_000 + 3_544_500]);
}

/// Linear radiance in time is interpolated exactly by the rasters, so the weighted sum equals
/// the exact integral to rounding.
const LINEAR_EXACTNESS_TOLERANCE: f64 = 1e-12;

#[test]
fn weights_integrate_linear_radiance_exactly_and_quadratic_radiance_at_second_order() {
    let base = MicrobolometerParams::default();
    let tau = base.tau_s;
    let t_p = 3.3e-3; // a middle row of 320×256
    let mut errors = Vec::new();
    for l in [2usize, 3, 5, 9, 17, 33] {
        let schedule = RasterSchedule::new(&MicrobolometerParams { num_rasters: l, ..base }, 320, 256).unwrap();
        let t = &schedule.offsets_s;
        let mut w = vec![0.0; l];
        weights::temporal_weights(t, tau, t_p, &mut w);
        // Exact truncated-kernel moments: ∫k = E, ∫k·s = E·(s − τ), ∫k·s² = E·(s² − 2τs + 2τ²).
        let e = |s: f64| ((s - t_p) / tau).exp();
        let (a, b) = (t[0], t_p);
        let m0 = e(b) - e(a);
        let m1 = (e(b) * (b - tau) - e(a) * (a - tau)) / m0;
        let m2 = (e(b) * (b * b - 2.0 * tau * b + 2.0 * tau * tau) - e(a) * (a * a - 2.0 * tau * a + 2.0 * tau * tau)) / m0;
        let lin: f64 = w.iter().zip(t).map(|(w, t)| w * (0.3 + 20.0 * t)).sum();
        assert!((lin - (0.3 + 20.0 * m1)).abs() < LINEAR_EXACTNESS_TOLERANCE, "L = {l}: {lin} vs {}", 0.3 + 20.0 * m1);
        let quad: f64 = w.iter().zip(t).map(|(w, t)| w * t * t).sum();
        errors.push((quad - m2) / (m2 - m1 * m1));
        eprintln!(
            "L = {l}: linear exact to {:.1e}; quadratic error / kernel variance {:.3e}",
            (lin - (0.3 + 20.0 * m1)).abs(),
            errors.last().unwrap()
        );
    }
    // Piecewise-linear interpolation overestimates s² by ≤ Δ²/4 (nested grids: monotone, ~4× per halving).
    for k in 1..errors.len() {
        assert!(errors[k] >= 0.0 && errors[k] < errors[k - 1], "{errors:?}");
    }
}

#[test]
fn undistortion_of_a_calibrated_camera_inverts_radtan() {
    let mut camera = crate::trajectory::test_support::calibration_with_intrinsics([180.0, 181.0, 79.5, 63.5], [160, 128]);
    camera.distortion_coeffs = [-0.08, 0.02, 0.0005, -0.0003];
    let map = UndistortionMap::from_calibration(&camera);
    let [fx, fy, cx, cy] = camera.intrinsics;
    let [k1, k2, p1, p2] = camera.distortion_coeffs;
    let mut worst: f64 = 0.0;
    for (i, &[u, v]) in map.positions.iter().enumerate() {
        let (x, y) = ((u - 0.5 - cx) / fx, (v - 0.5 - cy) / fy);
        let r2 = x * x + y * y;
        let radial = 1.0 + k1 * r2 + k2 * r2 * r2;
        let xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
        let yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
        let (px, py) = (fx * xd + cx, fy * yd + cy);
        worst = worst.max((px - (i % 160) as f64).abs()).max((py - (i / 160) as f64).abs());
    }
    eprintln!("re-distorted raw pixel centres: worst error {worst:.2e} px");
    assert!(worst < UNDISTORT_TOLERANCE_PX);
    let corner = map.positions[0];
    assert!(corner[0] < 0.5 && corner[1] < 0.5, "barrel distortion pushes the raw corner outside the pinhole grid: {corner:?}");
}

/// The fixed-point radtan inversion (30 iterations) is exact to well below a pixel.
const UNDISTORT_TOLERANCE_PX: f64 = 1e-9;

#[test]
fn bad_parameters_and_sizes_are_errors_not_panics() {
    let p = MicrobolometerParams::default();
    let id = UndistortionMap::identity(8, 6);
    let bad = [
        MicrobolometerParams { num_rasters: 0, ..p },
        MicrobolometerParams { tau_s: 0.0, ..p },
        MicrobolometerParams { tau_s: f64::NAN, ..p },
        MicrobolometerParams { integration_window_s: -1.0, ..p },
        MicrobolometerParams { integration_window_s: 1e-6, ..p },
        MicrobolometerParams { line_time_ns: -1.0, ..p },
    ];
    for b in bad {
        let e = PixelWeights::new(&b, &id).unwrap_err();
        eprintln!("{e}");
    }
    let mut wrong = id.clone();
    wrong.positions.pop();
    assert!(PixelWeights::new(&p, &wrong).is_err());
    let w = PixelWeights::new(&p, &id).unwrap();
    let map = GaussianMap::<f32>::new();
    let poses = vec![Pose::identity(); 4];
    let frame = FrameInput::<f32> { intrinsics: Intrinsics::from_hfov(8, 6, 60.0), poses: &poses, timestamp_ns: 0, offsets: None };
    assert!(matches!(render(&CpuRasterizer, &map, &w, &frame), Err(MicrobolometerError::SizeMismatch { .. })));
    let poses = vec![Pose::identity(); 5];
    let frame = FrameInput { intrinsics: Intrinsics::from_hfov(9, 6, 60.0), poses: &poses, ..frame };
    assert!(render(&CpuRasterizer, &map, &w, &frame).is_err());
    let frame = FrameInput { intrinsics: Intrinsics::from_hfov(8, 6, 60.0), ..frame };
    let out = render(&CpuRasterizer, &map, &w, &frame).unwrap();
    assert!(backward(&CpuRasterizer, &map, &w, &frame, &out, &[0.0; 5]).is_err());
    assert!(l1_loss(&[0.0f32; 3], &[0.0; 2]).is_err());
}

/// A small f64 scene in front of the camera.
fn small_scene(rng: &mut Rng, n: usize) -> GaussianMap<f64> {
    let mut map = GaussianMap::new();
    for _ in 0..n {
        let z = rng.uniform(0.9, 2.5);
        let o: f64 = rng.uniform(0.2, 0.9);
        map.push(Gaussian {
            mean: [rng.uniform(-0.5, 0.5) * z, rng.uniform(-0.4, 0.4) * z, z],
            log_scale: [rng.uniform(-3.0, -1.6), rng.uniform(-3.0, -1.6), rng.uniform(-3.0, -1.6)],
            rotation: [rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0)],
            opacity_logit: (o / (1.0 - o)).ln(),
            intensity: rng.uniform(0.1, 1.0),
        });
    }
    map
}

/// Relative tolerance of the finite-difference checks (the brief's 1e-3).
const FD_TOLERANCE: f64 = 1e-3;
/// Central-difference step.
const FD_STEP: f64 = 1e-6;

struct FdProblem {
    weights: PixelWeights,
    intrinsics: Intrinsics,
    target: Vec<f64>,
    timestamp_ns: i64,
    reg_weight: f64,
}

impl FdProblem {
    /// Loss (masked L1 + FPN regulariser), and the blended sets of every raster.
    fn loss(&self, map: &GaussianMap<f64>, poses: &[Pose], offsets: &SensorOffsets<f64>, mask: &[f64]) -> (f64, Vec<Vec<Vec<u32>>>) {
        let frame = FrameInput { intrinsics: self.intrinsics, poses, timestamp_ns: self.timestamp_ns, offsets: Some(offsets) };
        let out = render(&CpuRasterizer, map, &self.weights, &frame).unwrap();
        let n = out.image.len() as f64;
        let l1: f64 = out.image.iter().zip(&self.target).zip(mask).map(|((a, b), m)| m * (a - b).abs()).sum::<f64>() / n;
        let reg = fpn_mean_regulariser(&offsets.fpn, &[self.timestamp_ns], self.reg_weight).unwrap().value;
        let blended =
            poses.iter().map(|p| reference::render(map, &View { intrinsics: self.intrinsics, camera_from_world: *p }).blended).collect();
        (l1 + reg, blended)
    }
}

#[derive(Default)]
struct Tally {
    checked: usize,
    skipped: usize,
    worst: f64,
}

impl Tally {
    fn compare(&mut self, what: &str, analytic: f64, fd: Option<f64>, floor: f64) {
        let Some(fd) = fd else {
            self.skipped += 1;
            return;
        };
        self.checked += 1;
        let rel = (analytic - fd).abs() / fd.abs().max(analytic.abs()).max(floor);
        self.worst = self.worst.max(rel);
        assert!(rel <= FD_TOLERANCE, "{what}: analytic {analytic}, finite difference {fd} (relative {rel:.2e})");
    }
}

#[test]
fn every_gradient_matches_central_differences_through_the_loss() {
    let (w, h) = (36, 28);
    let mut rng = Rng(77);
    // A mild distortion: raw pixels sample the rasters at radially shrunk, jittered positions.
    let mut undistortion = UndistortionMap::identity(w, h);
    for p in undistortion.positions.iter_mut() {
        let (dx, dy) = (p[0] - 0.5 * w as f64, p[1] - 0.5 * h as f64);
        let r2 = (dx * dx + dy * dy) / (w * w) as f64;
        p[0] = 0.5 * w as f64 + dx * (1.0 - 0.2 * r2) + rng.uniform(-0.1, 0.1);
        p[1] = 0.5 * h as f64 + dy * (1.0 - 0.2 * r2) + rng.uniform(-0.1, 0.1);
    }
    // Rows 1 ms apart so that the rolling shutter spreads the weights over all rasters.
    let params = MicrobolometerParams { num_rasters: 3, line_time_ns: 1e6, pixel_time_ns: 2e4, ..MicrobolometerParams::default() };
    let weights = PixelWeights::new(&params, &undistortion).unwrap();
    let intrinsics = Intrinsics::from_hfov(w, h, 60.0);
    let poses: Vec<Pose> = (0..3)
        .map(|l| {
            let a = l as f64 * 0.01;
            Pose::from_parts(
                nalgebra::Translation3::new(0.02 * a, -0.01, 0.03 + a),
                UnitQuaternion::from_euler_angles(0.02 + a, -0.03 - a, 0.01),
            )
        })
        .collect();
    let start_ns = 1_000_000_000;
    let mut offsets = SensorOffsets::<f64>::new(&OffsetParams::default(), w * h, start_ns).unwrap();
    let timestamp_ns = start_ns + 41_300_000_000; // inside the second FPN segment and the ninth scalar one
    offsets.extend_to(timestamp_ns + 1);
    offsets.fpn.control_points.iter_mut().for_each(|v| *v = rng.uniform(-0.05, 0.1));
    offsets.intensity.control_points.iter_mut().for_each(|v| *v = rng.uniform(-0.1, 0.1));
    let map = small_scene(&mut rng, 12);
    let frame = FrameInput { intrinsics, poses: &poses, timestamp_ns, offsets: Some(&offsets) };
    let base = render(&CpuRasterizer, &map, &weights, &frame).unwrap();
    // Residuals at least 0.02 from zero: no pixel flips the sign of |·| under a 1e-6 step.
    let target: Vec<f64> =
        base.image.iter().map(|&v| v + rng.uniform(0.02, 0.1) * if rng.uniform(0.0, 1.0) < 0.4 { -1.0 } else { 1.0 }).collect();
    let problem = FdProblem { weights, intrinsics, target, timestamp_ns, reg_weight: 0.1 };
    let ones = vec![1.0; w * h];
    let (_, base_blended) = problem.loss(&map, &poses, &offsets, &ones);
    let l1 = l1_loss(&base.image, &problem.target).unwrap();
    let reg = fpn_mean_regulariser(&offsets.fpn, &[timestamp_ns], problem.reg_weight).unwrap();
    let g = backward(&CpuRasterizer, &map, &problem.weights, &frame, &base, &l1.grad).unwrap();
    let mut tally = Tally::default();
    let central = |f: &dyn Fn(f64) -> (GaussianMap<f64>, Vec<Pose>, SensorOffsets<f64>)| -> Option<f64> {
        let (mp, pp, op) = f(FD_STEP);
        let (mm, pm, om) = f(-FD_STEP);
        let (lp, bp) = problem.loss(&mp, &pp, &op, &ones);
        let (lm, bm) = problem.loss(&mm, &pm, &om, &ones);
        (bp == base_blended && bm == base_blended).then_some((lp - lm) / (2.0 * FD_STEP))
    };
    let largest = g.map.means.iter().flatten().chain(g.map.log_scales.iter().flatten()).fold(0.0_f64, |a, &b| a.max(b.abs()));
    let floor = 1e-4 * largest;
    for i in 0..map.len() {
        let param = |name: &str, k: usize, analytic: f64, edit: &dyn Fn(&mut GaussianMap<f64>, f64), tally: &mut Tally| {
            let fd = central(&|e| {
                let mut m = map.clone();
                edit(&mut m, e);
                (m, poses.clone(), offsets.clone())
            });
            tally.compare(&format!("{name}[{i}][{k}]"), analytic, fd, floor);
        };
        for k in 0..3 {
            param("mean", k, g.map.means[i][k], &|m, e| m.means[i][k] += e, &mut tally);
            param("log_scale", k, g.map.log_scales[i][k], &|m, e| m.log_scales[i][k] += e, &mut tally);
        }
        for k in 0..4 {
            param("rotation", k, g.map.rotations[i][k], &|m, e| m.rotations[i][k] += e, &mut tally);
        }
        param("opacity_logit", 0, g.map.opacity_logits[i], &|m, e| m.opacity_logits[i] += e, &mut tally);
        param("intensity", 0, g.map.intensities[i], &|m, e| m.intensities[i] += e, &mut tally);
    }
    let gaussians = (tally.checked, tally.skipped, tally.worst);
    // Offsets: the loss is piecewise linear in them (no discontinuity once residual signs hold).
    let fpn_grad: Vec<f64> = g.offsets.fpn.iter().zip(&reg.grad).map(|(a, b)| a + b).collect();
    let fpn_floor = 1e-4 * fpn_grad.iter().fold(0.0_f64, |a, b| a.max(b.abs()));
    for c in (0..offsets.fpn.control_points.len()).step_by(5) {
        let fd = central(&|e| {
            let mut o = offsets.clone();
            o.fpn.control_points[c] += e;
            (map.clone(), poses.clone(), o)
        });
        tally.compare(&format!("fpn[{c}]"), fpn_grad[c], fd, fpn_floor);
    }
    for c in 0..offsets.intensity.control_points.len() {
        let fd = central(&|e| {
            let mut o = offsets.clone();
            o.intensity.control_points[c] += e;
            (map.clone(), poses.clone(), o)
        });
        tally.compare(&format!("intensity knot [{c}]"), g.offsets.intensity[c], fd, fpn_floor);
    }
    let nonzero_knots = g.offsets.intensity.iter().filter(|v| **v != 0.0).count();
    assert_eq!(nonzero_knots, 2, "an order-2 spline moves two knots: {:?}", g.offsets.intensity);
    // Poses: pixels of raster l whose blended set changes under the step are left out of both
    // the loss (every raw pixel tapping them) and the analytic gradient, as in the rasterizer's tests.
    let pose_floor = 1e-4 * g.poses.iter().flatten().fold(0.0_f64, |a, &b| a.max(b.abs()));
    let mut masked_pixels = 0;
    for l in 0..3 {
        for k in 0..6 {
            let perturbed: Vec<Vec<Pose>> = [FD_STEP, -FD_STEP]
                .iter()
                .map(|&e| {
                    let mut delta = [0.0; 6];
                    delta[k] = e;
                    let mut p = poses.clone();
                    p[l] = se3::perturb_left(&poses[l], &delta);
                    p
                })
                .collect();
            let blended: Vec<Vec<Vec<Vec<u32>>>> = perturbed.iter().map(|p| problem.loss(&map, p, &offsets, &ones).1).collect();
            let unstable: Vec<bool> = (0..w * h).map(|q| blended.iter().any(|b| b[l][q] != base_blended[l][q])).collect();
            let mask: Vec<f64> =
                (0..w * h).map(|p| if problem.weights.taps[p].iter().any(|&q| unstable[q as usize]) { 0.0 } else { 1.0 }).collect();
            let left_out = mask.iter().filter(|m| **m == 0.0).count();
            masked_pixels += left_out;
            assert!(left_out * 10 <= w * h, "pose[{l}][{k}]: {left_out} pixels cross a discontinuity");
            let fd = (problem.loss(&map, &perturbed[0], &offsets, &mask).0 - problem.loss(&map, &perturbed[1], &offsets, &mask).0)
                / (2.0 * FD_STEP);
            let grad: Vec<f64> = l1.grad.iter().zip(&mask).map(|(a, b)| a * b).collect();
            let analytic = backward(&CpuRasterizer, &map, &problem.weights, &frame, &base, &grad).unwrap().poses[l][k];
            tally.compare(&format!("pose[{l}][{k}]"), analytic, Some(fd), pose_floor);
        }
    }
    eprintln!(
        "finite differences: Gaussians {} compared, {} skipped at discontinuities (worst relative {:.2e}); all {} compared, {} skipped, worst relative {:.2e}; {masked_pixels} pixel-steps masked over 18 pose components",
        gaussians.0, gaussians.1, gaussians.2, tally.checked, tally.skipped, tally.worst
    );
    assert!(tally.skipped * 20 <= tally.checked, "too many discontinuities: {} of {}", tally.skipped, tally.checked);
    // The pose gradients are not all zero (the rasters see the scene).
    assert!(g.poses.iter().all(|p| p.iter().any(|v| v.abs() > 0.0)));
}
