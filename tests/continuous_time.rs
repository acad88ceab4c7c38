//! The continuous-time core (isotherm-slam's `trajectory`) against the simulator's exact
//! trajectory of `scenarios/quickstart.toml`.
//!
//! 1. The library calls that `isotherm generate` uses (trajectory, IMU simulation, rolling-shutter
//!    readout) reproduce `groundtruth/imu0_clean.csv` and `groundtruth/cam0.tum` of a two-frame
//!    generation to the files' printed precision; the full 10 s are then produced by those calls.
//! 2. A spline fitted at 1/60 s knots to densely sampled exact poses (8 per knot, camera clock)
//!    matches the clean gyroscope, the clean accelerometer (through the calibration's extrinsic,
//!    lever arm and gravity) and the frame poses of `cam0.tum`.
//! 3. With a spline fitted at 1/240 s knots (its error is ~1e-5 rad/s and ≲ 6e-4 m/s², the O(h²)
//!    error of a cubic spline's second derivative; negligible against the per-sample noise
//!    2.4e-3 rad/s and 2.8e-2 m/s² at 200 Hz: it is also asserted directly), the true biases,
//!    scale 1 and gravity −z, the normalised IMU residuals of the noisy measurements are white
//!    with unit variance, at 200 Hz and 400 Hz, with a non-zero camera–IMU time shift.

mod common;
use common::TempDir;
use isotherm_sequence::seconds_to_ns as to_ns;
use isotherm_sequence::{layout, records, Calibration, ImuCalibration, ImuSample, StampedPose};
use isotherm_sim::generate::{generate, GenerateOptions};
use isotherm_sim::imu::{simulate, ImuSimulation};
use isotherm_sim::rolling_shutter::Readout;
use isotherm_sim::scenario::{LoadedScenario, Scenario};
use isotherm_sim::trajectory::Trajectory;
use isotherm_slam::trajectory::{
    fit_spline, imu_residual, BiasState, FitOptions, ImuBiases, ImuExtrinsics, ImuNoise, ImuState, UniformPoseSpline,
};
use nalgebra::Vector3;
use std::path::Path;
use std::time::Instant;

/// Knot interval of the TRGS default (half the 30 Hz frame period), ns.
const KNOT_60_HZ_NS: i64 = 16_666_667;
/// Knot interval for the whiteness test, ns.
const KNOT_240_HZ_NS: i64 = 4_166_667;
/// Fitted pose samples per knot interval.
const SAMPLES_PER_KNOT: i64 = 8;
/// Spline coverage beyond the IMU's [0, duration] on each side, s.
const MARGIN_S: f64 = 0.05;

fn quickstart() -> LoadedScenario {
    isotherm::harness::scenario::HarnessScenario::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/quickstart.toml"))
        .unwrap()
        .loaded
}

/// cam0.tum as `generate` writes it: the pose at the frame's mid-readout, stamped in camera time.
fn frame_poses(scenario: &Scenario, trajectory: &Trajectory) -> Vec<StampedPose> {
    let c = &scenario.camera;
    let frames = (scenario.duration_s * c.rate_hz + 1e-9).floor() as usize;
    (0..frames)
        .map(|k| {
            let m = &c.microbolometer;
            let readout = Readout { first_row_s: k as f64 / c.rate_hz, line_time_s: m.line_time_s, pixel_time_s: m.pixel_time_s };
            let t_mid = readout.mid_s(c.width, c.height);
            StampedPose { timestamp_ns: to_ns(t_mid - scenario.imu.timeshift_cam_imu_s), pose: trajectory.pose(t_mid) }
        })
        .collect()
}

/// Exact poses on a camera-clock grid covering the IMU's time span plus a margin.
fn exact_samples(scenario: &Scenario, trajectory: &Trajectory, knot_ns: i64) -> Vec<StampedPose> {
    let shift_s = scenario.imu.timeshift_cam_imu_s;
    let (start_ns, end_ns) = (to_ns(-MARGIN_S - shift_s), to_ns(scenario.duration_s + MARGIN_S - shift_s));
    let step_ns = knot_ns / SAMPLES_PER_KNOT;
    (0..)
        .map(|k| start_ns + k * step_ns)
        .take_while(|&t| t <= end_ns)
        .map(|t| StampedPose { timestamp_ns: t, pose: trajectory.pose(t as f64 * 1e-9 + shift_s) })
        .collect()
}

fn fit(samples: &[StampedPose], knot_ns: i64) -> UniformPoseSpline {
    let started = Instant::now();
    let options = FitOptions { knot_interval_ns: knot_ns, ..FitOptions::default() };
    let fit = fit_spline(samples, &options).unwrap();
    let r = &fit.report;
    eprintln!(
        "fit: {} samples, {} control points, {} iterations, {:.2} s; residual max {:.2e} m, {:.2e} rad",
        samples.len(),
        fit.spline.control_points().len(),
        r.iterations,
        started.elapsed().as_secs_f64(),
        r.position_max_m,
        r.rotation_max_rad
    );
    fit.spline
}

fn imu_calibration(scenario: &Scenario) -> ImuCalibration {
    scenario.imu.kalibr_calibration()
}

fn assert_samples_equal(file: &[ImuSample], library: &[ImuSample]) {
    assert!(!file.is_empty() && file.len() <= library.len());
    for (a, b) in file.iter().zip(library) {
        assert_eq!(a.timestamp_ns, b.timestamp_ns);
        // %.12e in the file: 13 significant digits.
        assert!((a.gyro_rad_s - b.gyro_rad_s).norm() <= 1e-12 * (1.0 + b.gyro_rad_s.norm()));
        assert!((a.accel_m_s2 - b.accel_m_s2).norm() <= 1e-12 * (1.0 + b.accel_m_s2.norm()));
    }
}

/// Generates two frames of quickstart (no images beyond the raw frames, no bag) and checks that
/// the library calls reproduce its ground-truth files; returns its calibration.
fn generated_calibration_matching_library(dir: &TempDir, scenario: &Scenario, trajectory: &Trajectory, imu: &ImuSimulation) -> Calibration {
    let started = Instant::now();
    let mut loaded = quickstart();
    loaded.scenario.output.ground_truth_images = false;
    loaded.scenario.output.rosbag = false;
    loaded.scenario.depth.enabled = false;
    let out = dir.path().join("seq");
    generate(&loaded, &GenerateOptions { out: out.clone(), force: true, seed: None, frames: Some(2) }, &|_, _| {}).unwrap();
    let clean = records::read_imu_csv(&out.join(layout::GT_IMU0_CLEAN)).unwrap();
    assert_samples_equal(&clean, &imu.clean);
    let tum = records::read_tum(&out.join(layout::GT_CAM0_TUM)).unwrap();
    let library = frame_poses(scenario, trajectory);
    assert_eq!(tum.len(), 2);
    for (a, b) in tum.iter().zip(&library) {
        assert_eq!(a.timestamp_ns, b.timestamp_ns);
        assert!((a.pose.translation.vector - b.pose.translation.vector).norm() < 2e-9, "TUM prints 9 decimals");
        assert!(a.pose.rotation.angle_to(&b.pose.rotation) < 1e-7);
    }
    eprintln!("two-frame generation matches the library samples ({:.1} s)", started.elapsed().as_secs_f64());
    Calibration::read(&out.join(layout::CALIBRATION)).unwrap()
}

fn rms(values: &[f64]) -> f64 {
    (values.iter().map(|v| v * v).sum::<f64>() / values.len() as f64).sqrt()
}

#[test]
fn spline_at_60_hz_knots_reproduces_clean_imu_and_frame_poses() {
    let scenario = quickstart().scenario;
    let trajectory = Trajectory::new(&scenario.trajectory, scenario.seed, None).unwrap();
    let imu = simulate(&scenario.imu, &trajectory, scenario.duration_s, scenario.seed);
    let dir = TempDir::new("continuous_time");
    let calibration = generated_calibration_matching_library(&dir, &scenario, &trajectory, &imu);
    let extrinsics = ImuExtrinsics::from_calibration(&calibration.cam0);
    assert_eq!(extrinsics.timeshift_cam_imu_s, scenario.imu.timeshift_cam_imu_s);
    let spline = fit(&exact_samples(&scenario, &trajectory, KNOT_60_HZ_NS), KNOT_60_HZ_NS);
    // Unit σ and zero biases: the residuals are the raw prediction errors.
    let unit = ImuNoise { gyro_sigma_rad_s: 1.0, accel_sigma_m_s2: 1.0, gyro_random_walk: 1.0, accel_random_walk: 1.0 };
    let (mut gyro_errors, mut accel_errors) = (Vec::new(), Vec::new());
    for sample in &imu.clean {
        let r = imu_residual(&spline, sample, &ImuBiases::default(), &ImuState::default(), &extrinsics, &unit).unwrap();
        gyro_errors.push(r.gyro.norm());
        accel_errors.push(r.accel.norm());
    }
    let (mut position_max_m, mut rotation_max_deg) = (0.0_f64, 0.0_f64);
    let frames = frame_poses(&scenario, &trajectory);
    for frame in &frames {
        let pose = spline.pose(frame.timestamp_ns).unwrap();
        position_max_m = position_max_m.max((pose.translation.vector - frame.pose.translation.vector).norm());
        rotation_max_deg = rotation_max_deg.max(pose.rotation.rotation_to(&frame.pose.rotation).scaled_axis().norm().to_degrees());
    }
    let (gyro_rms, accel_rms) = (rms(&gyro_errors), rms(&accel_errors));
    eprintln!(
        "1/60 s knots vs imu0_clean ({} samples): gyro RMS {gyro_rms:.3e} rad/s (max {:.3e}), accel RMS {accel_rms:.3e} m/s² (max {:.3e})",
        imu.clean.len(),
        gyro_errors.iter().copied().fold(0.0, f64::max),
        accel_errors.iter().copied().fold(0.0, f64::max),
    );
    eprintln!(
        "1/60 s knots vs cam0.tum ({} frames): max position {position_max_m:.3e} m, max rotation {rotation_max_deg:.3e}°",
        frames.len()
    );
    assert!(gyro_rms < 1e-3, "gyro RMS {gyro_rms}");
    assert!(accel_rms < 1e-2, "accel RMS {accel_rms}");
    assert!(position_max_m < 1e-4, "max position error {position_max_m} m");
    assert!(rotation_max_deg < 1e-2, "max rotation error {rotation_max_deg}°");
}

/// Per-axis statistics of normalised residuals.
struct Whiteness {
    variance: [f64; 3],
    lag1_autocorrelation: [f64; 3],
}

fn whiteness(residuals: &[Vector3<f64>]) -> Whiteness {
    let n = residuals.len() as f64;
    let axis = |a: usize| {
        let mean = residuals.iter().map(|r| r[a]).sum::<f64>() / n;
        let centred: Vec<f64> = residuals.iter().map(|r| r[a] - mean).collect();
        let variance = centred.iter().map(|x| x * x).sum::<f64>() / (n - 1.0);
        let lag1 = centred.windows(2).map(|w| w[0] * w[1]).sum::<f64>() / (n - 1.0);
        (variance, lag1 / variance)
    };
    let stats: [(f64, f64); 3] = std::array::from_fn(axis);
    Whiteness { variance: stats.map(|s| s.0), lag1_autocorrelation: stats.map(|s| s.1) }
}

fn assert_white(name: &str, residuals: &[Vector3<f64>]) {
    let w = whiteness(residuals);
    eprintln!("  {name}: variance {:.4?}, lag-1 autocorrelation {:+.4?} ({} samples)", w.variance, w.lag1_autocorrelation, residuals.len());
    for a in 0..3 {
        assert!((w.variance[a] - 1.0).abs() < 0.1, "{name} axis {a}: variance {}", w.variance[a]);
        assert!(w.lag1_autocorrelation[a].abs() < 0.1, "{name} axis {a}: lag-1 autocorrelation {}", w.lag1_autocorrelation[a]);
    }
}

#[test]
fn normalised_imu_residuals_are_white_with_unit_variance() {
    for rate_hz in [200.0, 400.0] {
        let mut scenario = quickstart().scenario;
        scenario.imu.rate_hz = rate_hz;
        scenario.imu.timeshift_cam_imu_s = 2.5e-3;
        assert!(scenario.imu.gyroscope_scale == [0.0; 3] && scenario.imu.accelerometer_scale == [0.0; 3]);
        assert!(scenario.imu.gyroscope_misalignment == [0.0; 3] && scenario.imu.accelerometer_misalignment == [0.0; 3]);
        let trajectory = Trajectory::new(&scenario.trajectory, scenario.seed, None).unwrap();
        let imu = simulate(&scenario.imu, &trajectory, scenario.duration_s, scenario.seed);
        let spline = fit(&exact_samples(&scenario, &trajectory, KNOT_240_HZ_NS), KNOT_240_HZ_NS);
        let extrinsics =
            ImuExtrinsics { camera_from_imu: scenario.imu.camera_from_imu(), timeshift_cam_imu_s: scenario.imu.timeshift_cam_imu_s };
        let noise = ImuNoise::from_calibration(&imu_calibration(&scenario), 1.0).unwrap();
        let states: Vec<BiasState> = imu
            .body
            .iter()
            .map(|b| BiasState {
                timestamp_ns: b.timestamp_ns,
                biases: ImuBiases { gyro_rad_s: b.gyro_bias_rad_s, accel_m_s2: b.accel_bias_m_s2 },
            })
            .collect();
        let (mut gyro, mut accel, mut gyro_draws, mut accel_draws) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for ((sample, state), clean) in imu.measured.iter().zip(&states).zip(&imu.clean) {
            assert_eq!(sample.timestamp_ns, state.timestamp_ns);
            let r = imu_residual(&spline, sample, &state.biases, &ImuState::default(), &extrinsics, &noise).unwrap();
            gyro.push(r.gyro);
            accel.push(r.accel);
            // The simulator's own normalised noise draws, for comparison.
            gyro_draws.push((sample.gyro_rad_s - clean.gyro_rad_s - state.biases.gyro_rad_s) / noise.gyro_sigma_rad_s);
            accel_draws.push((sample.accel_m_s2 - clean.accel_m_s2 - state.biases.accel_m_s2) / noise.accel_sigma_m_s2);
        }
        // The spline adds nothing measurable: its residuals equal the noise draws to 5 % of σ (the
        // accelerometer's excess is the O(h²) error h²/12·p'''' ≈ 6e-4 m/s² of a cubic spline's
        // second derivative; it adds < 0.3 % to the variance).
        let largest = |a: &[Vector3<f64>], b: &[Vector3<f64>]| a.iter().zip(b).map(|(x, y)| (x - y).amax()).fold(0.0, f64::max);
        let (gyro_excess, accel_excess) = (largest(&gyro, &gyro_draws), largest(&accel, &accel_draws));
        eprintln!("{rate_hz} Hz: largest |spline residual − noise draw| gyro {gyro_excess:.2e} σ, accel {accel_excess:.2e} σ");
        assert!(gyro_excess < 0.05 && accel_excess < 0.05);
        let (mut walk_gyro, mut walk_accel) = (Vec::new(), Vec::new());
        for pair in states.windows(2) {
            let r = isotherm_slam::trajectory::bias_random_walk_residual(&pair[0], &pair[1], &noise).unwrap();
            walk_gyro.push(r.gyro);
            walk_accel.push(r.accel);
        }
        eprintln!("{rate_hz} Hz IMU, time shift {} s:", scenario.imu.timeshift_cam_imu_s);
        assert_white("gyro", &gyro);
        assert_white("accel", &accel);
        assert_white("gyro bias walk", &walk_gyro);
        assert_white("accel bias walk", &walk_accel);
    }
}
