//! TRGS-SLAM's analytic IMU initialisation (isotherm-slam's `trgs::imu_init`) on the
//! simulator's quickstart: a 10 s handheld orbit seen by a "visual" spline in the first camera's
//! frame (gravity not along −z) at 0.37 visual units per metre, and the simulated IMU with white
//! noise, bias random walk and non-zero initial biases.
//!
//! 1. On the first 10 s (TRGS initialises at 10 s) the scale is recovered within 1 %, the
//!    gravity direction within 0.5°, both biases within 10 % of their norms (against the mean of
//!    the true, randomly walking biases); the alignment then gives a metric, gravity-aligned
//!    trajectory.
//!    With visual poses jittered by 1 mm / 0.05° and a smoother spline the same holds except the
//!    scale, within 3 % (errors in the variables, see the test).
//! 2. The same orbit without the handheld shake over its first 2 s (a slow, smooth turn: only
//!    the ~0.2 m/s² centripetal acceleration) is reported as degenerate, not as a wrong answer.

use isotherm_sequence::seconds_to_ns as to_ns;
use isotherm_sequence::{ImuSample, Pose, StampedPose};
use isotherm_sim::imu::{simulate, ImuSimulation};
use isotherm_sim::scenario::Scenario;
use isotherm_sim::trajectory::Trajectory;
use isotherm_slam::trajectory::{fit_spline, FitOptions, ImuExtrinsics, ImuNoise, UniformPoseSpline};
use isotherm_slam::trgs::{initialise, ImuInitError, ImuInitOptions, ImuInitialisation};
use nalgebra::{Translation3, UnitQuaternion, Vector3};
use std::path::Path;
use std::time::Instant;

/// Visual units per metre of the visual spline (the unknown monocular scale, inverted).
const VISUAL_PER_METRE: f64 = 0.37;
/// Acceptance: relative scale error (the brief's 1 %).
const SCALE_TOLERANCE: f64 = 0.01;
/// Scale tolerance with noisy visual poses: the measured error is −1.7 % (errors in the
/// variables: the spline's acceleration carries the pose jitter, which biases a least-squares
/// scale low; see the test), guarded here at 3 % until the initialisation integrates over windows.
const NOISY_SCALE_TOLERANCE: f64 = 0.03;
/// IMU samples summed per equation with noisy poses (0.2 s at 200 Hz).
const NOISY_WINDOW_SAMPLES: usize = 40;
/// Acceptance: gravity direction error, degrees.
const GRAVITY_TOLERANCE_DEG: f64 = 0.5;
/// Acceptance: bias errors as a fraction of the true bias norm.
const BIAS_TOLERANCE: f64 = 0.1;
/// Pose samples of the visual front end per second (4 per 1/60 s knot).
const POSE_RATE_HZ: f64 = 240.0;
/// Spline coverage beyond the IMU's span on each side, s.
const MARGIN_S: f64 = 0.05;
/// Initial biases set in the scenario (the simulator then random-walks them).
const GYRO_BIAS_RAD_S: [f64; 3] = [0.01, -0.007, 0.006];
/// Initial accelerometer bias, m/s².
const ACCEL_BIAS_M_S2: [f64; 3] = [0.1, -0.06, 0.08];

fn quickstart() -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/quickstart.toml");
    let mut scenario = isotherm::harness::scenario::HarnessScenario::load(&path).unwrap().loaded.scenario;
    scenario.imu.gyroscope_bias_rad_s = GYRO_BIAS_RAD_S;
    scenario.imu.accelerometer_bias_m_s2 = ACCEL_BIAS_M_S2;
    scenario
}

/// The visual front end's poses over [0, duration_s] of IMU time: camera clock, the first
/// camera's frame as world, positions times [`VISUAL_PER_METRE`]; returns them and world_from_c0.
fn visual_poses(scenario: &Scenario, trajectory: &Trajectory, duration_s: f64, noise: Option<PoseNoise>) -> (Vec<StampedPose>, Pose) {
    let mut rng = Gaussian(0x5EED);
    let shift_s = scenario.imu.timeshift_cam_imu_s;
    let world_from_first = trajectory.pose(shift_s);
    let first_from_world = world_from_first.inverse();
    let step_s = 1.0 / POSE_RATE_HZ;
    let count = ((duration_s + 2.0 * MARGIN_S) / step_s).ceil() as i64 + 1;
    let poses = (0..count)
        .map(|k| {
            let t_cam_s = -MARGIN_S - shift_s + k as f64 * step_s;
            let pose = first_from_world * trajectory.pose(t_cam_s + shift_s);
            let mut scaled = Pose::from_parts(Translation3::from(pose.translation.vector * VISUAL_PER_METRE), pose.rotation);
            if let Some(n) = noise {
                scaled.translation.vector += rng.vector() * (n.position_m * VISUAL_PER_METRE);
                scaled.rotation *= UnitQuaternion::from_scaled_axis(rng.vector() * n.rotation_rad);
            }
            StampedPose { timestamp_ns: to_ns(t_cam_s), pose: scaled }
        })
        .collect();
    (poses, world_from_first)
}

fn noise(scenario: &Scenario) -> ImuNoise {
    ImuNoise::from_calibration(&scenario.imu.kalibr_calibration(), 1.0).unwrap()
}

/// Per-axis white noise of the visual poses (metric; scaled with the positions).
#[derive(Clone, Copy)]
struct PoseNoise {
    position_m: f64,
    rotation_rad: f64,
}

/// A 64-bit linear congruential generator (Knuth's MMIX constants) drawing normal deviates.
struct Gaussian(u64);

impl Gaussian {
    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        ((self.0 >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    /// Standard normal per axis (Box–Muller).
    fn vector(&mut self) -> Vector3<f64> {
        Vector3::from_fn(|_, _| {
            let (u, v) = (self.uniform(), self.uniform());
            (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
        })
    }
}

struct Run {
    spline: UniformPoseSpline,
    samples: Vec<ImuSample>,
    imu: ImuSimulation,
    world_from_first: Pose,
    result: Result<ImuInitialisation, ImuInitError>,
}

/// Simulates, fits the visual spline over the first `duration_s` and initialises.
fn run(
    scenario: &Scenario,
    duration_s: f64,
    pose_noise: Option<PoseNoise>,
    fit_options: &FitOptions,
    init_options: &ImuInitOptions,
) -> Run {
    let started = Instant::now();
    let trajectory = Trajectory::new(&scenario.trajectory, scenario.seed, None).unwrap();
    let imu = simulate(&scenario.imu, &trajectory, duration_s, scenario.seed);
    let (poses, world_from_first) = visual_poses(scenario, &trajectory, duration_s, pose_noise);
    let fit = fit_spline(&poses, fit_options).unwrap();
    let fitted_s = started.elapsed().as_secs_f64();
    let samples: Vec<ImuSample> = imu.measured.iter().filter(|s| s.timestamp_ns as f64 * 1e-9 <= duration_s).copied().collect();
    let extrinsics =
        ImuExtrinsics { camera_from_imu: scenario.imu.camera_from_imu(), timeshift_cam_imu_s: scenario.imu.timeshift_cam_imu_s };
    let result = initialise(&fit.spline, &samples, &extrinsics, &noise(scenario), init_options);
    eprintln!(
        "{duration_s} s: {} poses, {} control points (fit residual max {:.1e} visual units), {} IMU samples; fit {fitted_s:.2} s, \
         initialisation {:.3} s",
        poses.len(),
        fit.spline.control_points().len(),
        fit.report.position_max_m,
        samples.len(),
        started.elapsed().as_secs_f64() - fitted_s
    );
    Run { spline: fit.spline, samples, imu, world_from_first, result }
}

fn mean(values: impl Iterator<Item = Vector3<f64>>) -> Vector3<f64> {
    let (sum, n) = values.fold((Vector3::zeros(), 0usize), |(s, n), v| (s + v, n + 1));
    sum / n as f64
}

/// Runs the 10 s quickstart and asserts the acceptance tolerances.
fn assert_quickstart_initialises(
    pose_noise: Option<PoseNoise>,
    fit_options: &FitOptions,
    init_options: &ImuInitOptions,
    scale_tolerance: f64,
) {
    let scenario = quickstart();
    let run = run(&scenario, scenario.duration_s, pose_noise, fit_options, init_options);
    let init = run.result.as_ref().unwrap_or_else(|e| panic!("{e}"));
    let expected_scale = 1.0 / VISUAL_PER_METRE;
    let expected_gravity = run.world_from_first.rotation.inverse() * Vector3::new(0.0, 0.0, -1.0);
    let used = &run.imu.body[..run.samples.len()];
    let true_gyro = mean(used.iter().map(|b| b.gyro_bias_rad_s));
    let true_accel = mean(used.iter().map(|b| b.accel_bias_m_s2));
    let scale_error = init.scale / expected_scale - 1.0;
    let gravity_error_deg = init.gravity.direction().angle(&expected_gravity).to_degrees();
    let gyro_error = (init.biases.gyro_rad_s - true_gyro).norm() / true_gyro.norm();
    let accel_error = (init.biases.accel_m_s2 - true_accel).norm() / true_accel.norm();
    let c = &init.conditioning;
    eprintln!(
        "scale {:.5} (true {expected_scale:.5}, error {:+.3} %; linear stage {:.5})",
        init.scale,
        scale_error * 100.0,
        init.linear_scale
    );
    eprintln!(
        "gravity {:.5?} (true {:.5?}, error {gravity_error_deg:.4}°; linear |g| {:.4} m/s²)",
        init.gravity.direction(),
        expected_gravity,
        init.linear_gravity_m_s2.norm()
    );
    eprintln!("gyro bias {:.5?} rad/s (true mean {:.5?}, error {:.2} %)", init.biases.gyro_rad_s, true_gyro, gyro_error * 100.0);
    eprintln!("accel bias {:.5?} m/s² (true mean {:.5?}, error {:.2} %)", init.biases.accel_m_s2, true_accel, accel_error * 100.0);
    eprintln!(
        "conditioning: condition {:.1} (linear {:.1}), σ scale {:.2e}, σ gravity {:.2e}°, σ b_a {:.2e} m/s², σ b_g {:.2e} rad/s; \
         {} iterations, RMS residual {:.4} rad/s, {:.4} m/s²",
        c.condition_number,
        c.linear_condition_number,
        c.scale_sigma,
        c.gravity_sigma_rad.to_degrees(),
        c.accel_bias_sigma_m_s2,
        c.gyro_bias_sigma_rad_s,
        init.iterations,
        init.gyro_rms_residual_rad_s,
        init.accel_rms_residual_m_s2
    );
    assert!(scale_error.abs() < scale_tolerance, "scale error {scale_error}");
    assert!(gravity_error_deg < GRAVITY_TOLERANCE_DEG, "gravity error {gravity_error_deg}°");
    assert!(gyro_error < BIAS_TOLERANCE, "gyro bias error {gyro_error}");
    assert!(accel_error < BIAS_TOLERANCE, "accel bias error {accel_error}");
    assert_eq!(init.samples_used, run.samples.len());
    // The aligned spline: camera-frame "up" and travelled distances match the truth.
    let aligned = init.world_alignment().apply_to_spline(&run.spline).unwrap();
    let trajectory = Trajectory::new(&scenario.trajectory, scenario.seed, None).unwrap();
    let shift_s = scenario.imu.timeshift_cam_imu_s;
    let (mut tilt_max_deg, mut distance_error_max) = (0.0_f64, 0.0_f64);
    let start = aligned.pose(0).unwrap().translation.vector;
    let true_start = trajectory.pose(shift_s).translation.vector;
    for k in 1..=10 {
        let t_s = k as f64 * 0.9;
        let (pose, truth) = (aligned.pose(to_ns(t_s)).unwrap(), trajectory.pose(t_s + shift_s));
        let up = |p: &Pose| p.rotation.inverse() * Vector3::z();
        tilt_max_deg = tilt_max_deg.max(up(&pose).angle(&up(&truth)).to_degrees());
        let (d, true_d) = ((pose.translation.vector - start).norm(), (truth.translation.vector - true_start).norm());
        distance_error_max = distance_error_max.max((d / true_d - 1.0).abs());
    }
    eprintln!(
        "aligned trajectory: largest tilt error {tilt_max_deg:.4}°, largest relative distance error {:.3} %",
        distance_error_max * 100.0
    );
    assert!(tilt_max_deg < GRAVITY_TOLERANCE_DEG && distance_error_max < scale_tolerance);
}

#[test]
fn quickstart_orbit_initialises_scale_gravity_and_biases() {
    assert_quickstart_initialises(None, &FitOptions::default(), &ImuInitOptions::default(), SCALE_TOLERANCE);
}

/// With visual poses jittered by 1 mm and 0.05° per axis (a front end's noise), the spline is
/// fitted at 1/10 s knots with those σ and the IMU equations are summed over 0.2 s windows
/// ([`ImuInitOptions::window_samples`]). The limit is errors in the variables: the jitter,
/// differentiated twice, biases a least-squares scale low. Measured scale errors (knots; samples
/// per window 1, 20, 40): 1/60 s: degenerate (scale ≈ 0), −50 %, −34 %; 1/20 s: −28 %, −2.6 %,
/// −2.0 %; 1/10 s: −2.2 %, −2.8 %, −1.7 %; 1/5 s, per sample: −15.5 % (the spline smooths the
/// 2.5 Hz shake away). Gravity stays within 0.06° throughout; the biases are within 4 % wherever
/// the scale is within 3 %.
#[test]
fn quickstart_orbit_initialises_from_noisy_visual_poses() {
    let noise = PoseNoise { position_m: 1e-3, rotation_rad: 0.05_f64.to_radians() };
    let options = FitOptions {
        knot_interval_ns: 100_000_000,
        position_sigma_m: noise.position_m * VISUAL_PER_METRE,
        rotation_sigma_rad: noise.rotation_rad,
        ..FitOptions::default()
    };
    assert_quickstart_initialises(
        Some(noise),
        &options,
        &ImuInitOptions { window_samples: NOISY_WINDOW_SAMPLES, ..ImuInitOptions::default() },
        NOISY_SCALE_TOLERANCE,
    );
}

#[test]
fn smooth_slow_turn_is_reported_as_degenerate() {
    let mut scenario = quickstart();
    scenario.trajectory.handheld = None;
    let run = run(&scenario, 2.0, None, &FitOptions::default(), &ImuInitOptions::default());
    match run.result {
        Err(ImuInitError::DegenerateMotion { reason, conditioning }) => {
            eprintln!("degenerate ({reason}): {conditioning:?}");
            let options = ImuInitOptions::default();
            assert!(
                conditioning.scale_sigma > options.max_relative_scale_sigma / VISUAL_PER_METRE
                    || conditioning.accel_bias_sigma_m_s2 > options.max_accel_bias_sigma_m_s2
                    || conditioning.gravity_sigma_rad > options.max_gravity_sigma_rad
                    || conditioning.condition_number > options.max_condition_number
            );
        }
        other => panic!("expected degenerate motion, found {other:?}"),
    }
}

/// With the running system's accelerometer bias prior (`imu.accel_bias_prior_sigma_m_s2`, a
/// zero-mean prior against the tracked walks' tilt–bias trade; BENCHMARKS.md, TRGS-SLAM, "the bias
/// prior") on the well-excited quickstart: the price of the prior where the motion determines
/// the bias. Scale and gravity keep the acceptance tolerances; the bias shrinks towards zero.
#[test]
fn quickstart_orbit_with_the_systems_bias_prior_keeps_scale_and_gravity() {
    let scenario = quickstart();
    let prior = isotherm_slam::trgs::TrgsConfig::default().imu.accel_bias_prior_sigma_m_s2;
    let free_options = ImuInitOptions::default().unbounded();
    let run = run(&scenario, scenario.duration_s, None, &FitOptions::default(), &free_options);
    let extrinsics =
        ImuExtrinsics { camera_from_imu: scenario.imu.camera_from_imu(), timeshift_cam_imu_s: scenario.imu.timeshift_cam_imu_s };
    let options = ImuInitOptions { accel_bias_prior_sigma_m_s2: prior, ..free_options };
    let with = initialise(&run.spline, &run.samples, &extrinsics, &noise(&scenario), &options).unwrap();
    let free = run.result.unwrap();
    let expected_gravity = run.world_from_first.rotation.inverse() * Vector3::new(0.0, 0.0, -1.0);
    let scale_error = with.scale * VISUAL_PER_METRE - 1.0;
    let gravity_error_deg = with.gravity.direction().angle(&expected_gravity).to_degrees();
    eprintln!(
        "prior σ {prior} m/s²: scale error {:+.3} % (free {:+.3} %), gravity {gravity_error_deg:.3}° (free {:.3}°), b_a {:.4?} (free {:.4?})",
        scale_error * 100.0,
        (free.scale * VISUAL_PER_METRE - 1.0) * 100.0,
        free.gravity.direction().angle(&expected_gravity).to_degrees(),
        with.biases.accel_m_s2,
        free.biases.accel_m_s2
    );
    assert!(scale_error.abs() < SCALE_TOLERANCE && gravity_error_deg < GRAVITY_TOLERANCE_DEG);
    assert!(with.biases.accel_m_s2.norm() < free.biases.accel_m_s2.norm());
}
