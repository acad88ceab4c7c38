//! The IMU initialisation on synthetic data: exact measurements of a metric spline, seen
//! through a visual spline with another world frame and scale.

use super::*;
use crate::trajectory::imu::GRAVITY_M_S2;
use crate::trajectory::so3;

/// Agreement demanded on exact data: the solution is exact up to rounding of sums over ~10³
/// samples of O(10²) terms and of the O(1) conditioned solves (≈ 1e-13 relative).
const EXACT_TOLERANCE: f64 = 1e-9;
/// IMU rate of the synthetic streams, Hz.
const RATE_HZ: f64 = 200.0;
/// Visual units per metre of the synthetic visual spline (1/scale).
const VISUAL_PER_METRE: f64 = 0.37;

/// A 64-bit linear congruential generator (Knuth's MMIX constants).
struct Lcg(u64);

impl Lcg {
    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        ((self.0 >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    fn vector(&mut self) -> Vector3<f64> {
        Vector3::new(2.0 * self.uniform() - 1.0, 2.0 * self.uniform() - 1.0, 2.0 * self.uniform() - 1.0)
    }

    /// Standard normal (Box–Muller).
    fn normal(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    }

    fn normal_vector(&mut self) -> Vector3<f64> {
        Vector3::new(self.normal(), self.normal(), self.normal())
    }
}

fn extrinsics() -> ImuExtrinsics {
    let rotation = UnitQuaternion::from_scaled_axis(Vector3::new(0.4, -1.2, 0.3));
    ImuExtrinsics { camera_from_imu: Pose::from_parts(Translation3::new(0.015, 0.02, -0.01), rotation), timeshift_cam_imu_s: 2.5e-3 }
}

fn true_biases() -> ImuBiases {
    ImuBiases { gyro_rad_s: Vector3::new(0.01, -0.006, 0.008), accel_m_s2: Vector3::new(0.08, -0.05, 0.1) }
}

fn noise() -> ImuNoise {
    ImuNoise { gyro_sigma_rad_s: 2.4e-3, accel_sigma_m_s2: 2.8e-2, gyro_random_walk: 1.94e-5, accel_random_walk: 3e-3 }
}

/// A metric spline (world z up) of `count` control points at 0.1 s knots: random rotation
/// steps of up to `angle_rad` and positions `position(k)`.
fn metric_spline(rng: &mut Lcg, count: usize, angle_rad: f64, position: impl Fn(&mut Lcg, usize) -> Vector3<f64>) -> UniformPoseSpline {
    let mut rotation = so3::exp(&Vector3::new(-1.6, 0.1, 0.2));
    let points = (0..count)
        .map(|k| {
            rotation = so3::renormalize(&(rotation * so3::exp(&(rng.vector() * angle_rad))));
            ControlPoint { rotation: Rotation3::from(rotation), position_m: position(rng, k) }
        })
        .collect();
    UniformPoseSpline::new(0, 100_000_000, points).unwrap_or_else(|e| panic!("{e}"))
}

/// IMU samples of the metric spline (gravity −z) at [`RATE_HZ`] over its span less a margin,
/// with constant biases and, if `rng` is given, white noise of [`noise`].
fn imu_samples(spline: &UniformPoseSpline, biases: &ImuBiases, mut rng: Option<&mut Lcg>) -> Vec<ImuSample> {
    let e = extrinsics();
    let (r_ci, lever) = (e.camera_from_imu.rotation, e.camera_from_imu.translation.vector);
    let step_ns = (1e9 / RATE_HZ) as i64;
    let (first, last) = (spline.start_ns() + 20_000_000, spline.end_ns() - 20_000_000);
    (0..)
        .map(|k| first + k * step_ns)
        .take_while(|t| *t <= last)
        .map(|t| {
            let s = spline.sample_at(t, -e.timeshift_cam_imu_s).unwrap_or_else(|e| panic!("{e}"));
            let (omega, alpha) = (s.angular_velocity_in_camera_rad_s, s.angular_acceleration_in_camera_rad_s2);
            let lever_acceleration = alpha.cross(&lever) + omega.cross(&omega.cross(&lever));
            let r_wc = s.world_from_camera.rotation;
            let in_camera = r_wc.inverse() * (s.acceleration_in_world_m_s2 + Vector3::new(0.0, 0.0, GRAVITY_M_S2)) + lever_acceleration;
            let mut sample = ImuSample {
                timestamp_ns: t,
                gyro_rad_s: r_ci.inverse() * omega + biases.gyro_rad_s,
                accel_m_s2: r_ci.inverse() * in_camera,
            };
            sample.accel_m_s2 += biases.accel_m_s2;
            if let Some(rng) = rng.as_deref_mut() {
                sample.gyro_rad_s += rng.normal_vector() * noise().gyro_sigma_rad_s;
                sample.accel_m_s2 += rng.normal_vector() * noise().accel_sigma_m_s2;
            }
            sample
        })
        .collect()
}

/// The visual frame: visual_from_world = (λ·R_0, λ·t_0) applied to every control point.
struct VisualFrame {
    rotation: Rotation3<f64>,
    translation_m: Vector3<f64>,
}

impl VisualFrame {
    fn new() -> Self {
        Self { rotation: so3::exp(&Vector3::new(0.7, -0.4, 1.9)), translation_m: Vector3::new(1.5, -0.3, 0.8) }
    }

    fn apply(&self, spline: &UniformPoseSpline) -> UniformPoseSpline {
        let points = spline
            .control_points()
            .iter()
            .map(|c| ControlPoint {
                rotation: self.rotation * c.rotation,
                position_m: (self.rotation * c.position_m + self.translation_m) * VISUAL_PER_METRE,
            })
            .collect();
        UniformPoseSpline::new(spline.start_ns(), spline.knot_interval_ns(), points).unwrap_or_else(|e| panic!("{e}"))
    }

    fn gravity_direction(&self) -> Vector3<f64> {
        self.rotation * Vector3::new(0.0, 0.0, -1.0)
    }
}

fn excited_spline(rng: &mut Lcg) -> UniformPoseSpline {
    metric_spline(rng, 40, 0.3, |rng, _| rng.vector() * 0.3)
}

fn relative_error(computed: &Vector3<f64>, expected: &Vector3<f64>) -> f64 {
    (computed - expected).norm() / expected.norm()
}

#[test]
fn linear_stage_recovers_exact_scale_gravity_and_accel_bias() {
    let mut rng = Lcg(41);
    let metric = excited_spline(&mut rng);
    let samples = imu_samples(&metric, &true_biases(), None);
    let frame = VisualFrame::new();
    let linear = linear_solution(&frame.apply(&metric), &samples, &extrinsics()).unwrap();
    let expected_gravity = frame.gravity_direction() * GRAVITY_M_S2;
    let scale_error = (linear.scale * VISUAL_PER_METRE - 1.0).abs();
    let gravity_error = relative_error(&linear.gravity_m_s2, &expected_gravity);
    let bias_error = relative_error(&linear.accel_bias_m_s2, &true_biases().accel_m_s2);
    eprintln!(
        "linear: {} samples, scale error {scale_error:.2e}, gravity {gravity_error:.2e}, b_a {bias_error:.2e}, condition {:.1}",
        samples.len(),
        linear.condition_number
    );
    assert!(scale_error < EXACT_TOLERANCE && gravity_error < EXACT_TOLERANCE && bias_error < EXACT_TOLERANCE);
    assert!(linear.condition_number.is_finite() && linear.condition_number > 1.0);
}

#[test]
fn initialise_recovers_exact_values_and_the_alignment_makes_the_spline_metric() {
    let mut rng = Lcg(42);
    let metric = excited_spline(&mut rng);
    let samples = imu_samples(&metric, &true_biases(), None);
    let frame = VisualFrame::new();
    let visual = frame.apply(&metric);
    let init = initialise(&visual, &samples, &extrinsics(), &noise(), &ImuInitOptions::default()).unwrap();
    let truth = true_biases();
    let scale_error = (init.scale * VISUAL_PER_METRE - 1.0).abs();
    let gravity_error_rad = init.gravity.direction().angle(&frame.gravity_direction());
    let gyro_error = relative_error(&init.biases.gyro_rad_s, &truth.gyro_rad_s);
    let accel_error = relative_error(&init.biases.accel_m_s2, &truth.accel_m_s2);
    eprintln!(
        "exact: scale error {scale_error:.2e}, gravity {gravity_error_rad:.2e} rad, b_g {gyro_error:.2e}, b_a {accel_error:.2e}, \
         {} iterations, RMS {:.2e} rad/s {:.2e} m/s², {:?}",
        init.iterations, init.gyro_rms_residual_rad_s, init.accel_rms_residual_m_s2, init.conditioning
    );
    assert!(scale_error < EXACT_TOLERANCE && gravity_error_rad < EXACT_TOLERANCE);
    assert!(gyro_error < EXACT_TOLERANCE && accel_error < EXACT_TOLERANCE);
    assert!(init.accel_rms_residual_m_s2 < EXACT_TOLERANCE && init.gyro_rms_residual_rad_s < EXACT_TOLERANCE);
    assert_eq!(init.samples_used, samples.len());
    // The aligned spline is metric and gravity-aligned: with scale 1 and gravity −z its
    // residuals vanish, and it is the metric spline up to a yaw and a translation.
    let alignment = init.world_alignment();
    let aligned = alignment.apply_to_spline(&visual).unwrap();
    let mut largest_residual = 0.0_f64;
    for sample in &samples {
        let r = imu_residual(&aligned, sample, &init.biases, &ImuState::default(), &extrinsics(), &noise()).unwrap();
        largest_residual = largest_residual.max(r.accel.amax() * noise().accel_sigma_m_s2);
    }
    let yaw = alignment.rotation * frame.rotation;
    let tilt_rad = (yaw * Vector3::z()).angle(&Vector3::z());
    let (a, b) = (aligned.pose(1_000_000_000).unwrap(), aligned.pose(3_000_000_000).unwrap());
    let (ma, mb) = (metric.pose(1_000_000_000).unwrap(), metric.pose(3_000_000_000).unwrap());
    let distance_error =
        ((a.translation.vector - b.translation.vector).norm() / (ma.translation.vector - mb.translation.vector).norm() - 1.0).abs();
    let pose = alignment.apply_to_pose(&visual.pose(2_000_000_000).unwrap());
    let pose_error = (pose.translation.vector - aligned.pose(2_000_000_000).unwrap().translation.vector).norm();
    eprintln!("aligned: largest accel residual {largest_residual:.2e} m/s², tilt {tilt_rad:.2e} rad, distance error {distance_error:.2e}");
    assert!(largest_residual < 1e-8 && tilt_rad < EXACT_TOLERANCE && distance_error < EXACT_TOLERANCE && pose_error < EXACT_TOLERANCE);
}

#[test]
fn noisy_measurements_give_estimates_within_their_uncertainty() {
    let mut rng = Lcg(43);
    let metric = excited_spline(&mut rng);
    let samples = imu_samples(&metric, &true_biases(), Some(&mut rng));
    let frame = VisualFrame::new();
    let init = initialise(&frame.apply(&metric), &samples, &extrinsics(), &noise(), &ImuInitOptions::default()).unwrap();
    let c = &init.conditioning;
    let scale_error = (init.scale - 1.0 / VISUAL_PER_METRE).abs();
    let gravity_error_rad = init.gravity.direction().angle(&frame.gravity_direction());
    let accel_error = (init.biases.accel_m_s2 - true_biases().accel_m_s2).amax();
    let gyro_error = (init.biases.gyro_rad_s - true_biases().gyro_rad_s).amax();
    eprintln!(
        "noisy: errors scale {scale_error:.2e}, gravity {gravity_error_rad:.2e} rad, b_a {accel_error:.2e}, b_g {gyro_error:.2e}; {c:?}"
    );
    // Errors within 4σ (σ from the white noise, which is all the noise here; gravity has two
    // axes, so its angle is within 4·√2 of the larger σ).
    assert!(scale_error < 4.0 * c.scale_sigma && accel_error < 4.0 * c.accel_bias_sigma_m_s2 && gyro_error < 4.0 * c.gyro_bias_sigma_rad_s);
    assert!(gravity_error_rad < 4.0 * std::f64::consts::SQRT_2 * c.gravity_sigma_rad);
    // The RMS residual is the noise: √3·σ per sample.
    let expected_rms = 3.0_f64.sqrt() * noise().accel_sigma_m_s2;
    assert!((init.accel_rms_residual_m_s2 / expected_rms - 1.0).abs() < 0.05, "{}", init.accel_rms_residual_m_s2);
}

fn expect_degenerate(result: Result<ImuInitialisation, ImuInitError>, what: &str) -> ImuInitConditioning {
    match result {
        Err(ImuInitError::DegenerateMotion { reason, conditioning }) => {
            eprintln!("{what}: degenerate ({reason}): {conditioning:?}");
            conditioning
        }
        other => panic!("{what}: expected degenerate motion, found {other:?}"),
    }
}

#[test]
fn slow_motion_is_reported_as_degenerate() {
    let frame = VisualFrame::new();
    let options = ImuInitOptions::default();
    // Constant velocity and a constant rotation rate about one axis, the visual control points
    // jittered by 0.1 mm (a front end's noise): a ≈ 0, so the scale is unobservable.
    let mut rng = Lcg(44);
    let mut metric = metric_spline(&mut rng, 40, 0.0, |rng, k| Vector3::new(0.3, 0.1, 0.0) * (0.1 * k as f64) + rng.vector() * 1e-4);
    for (k, c) in metric.control_points_mut().iter_mut().enumerate() {
        c.rotation = so3::exp(&Vector3::new(0.0, 0.0, 0.05 * k as f64));
    }
    let samples = imu_samples(&metric, &true_biases(), Some(&mut rng));
    let c = expect_degenerate(initialise(&frame.apply(&metric), &samples, &extrinsics(), &noise(), &options), "constant velocity");
    assert!(c.scale_sigma > options.max_relative_scale_sigma / VISUAL_PER_METRE || c.condition_number > options.max_condition_number);
    // Nearly static: 1 mm jitter of the position, 0.1° of the rotation.
    let mut metric = metric_spline(&mut rng, 40, 0.002, |rng, _| rng.vector() * 1e-3);
    let samples = imu_samples(&metric, &true_biases(), Some(&mut rng));
    let c = expect_degenerate(initialise(&frame.apply(&metric), &samples, &extrinsics(), &noise(), &options), "nearly static");
    assert!(c.accel_bias_sigma_m_s2 > options.max_accel_bias_sigma_m_s2 || c.condition_number > options.max_condition_number);
    // Exactly static: the scale column vanishes, the condition number is infinite.
    for c in metric.control_points_mut() {
        *c = ControlPoint { rotation: Rotation3::identity(), position_m: Vector3::zeros() };
    }
    let samples = imu_samples(&metric, &true_biases(), Some(&mut rng));
    let c = expect_degenerate(initialise(&metric, &samples, &extrinsics(), &noise(), &options), "static");
    assert_eq!(c.condition_number, f64::INFINITY);
}

#[test]
fn bad_inputs_are_errors() {
    let mut rng = Lcg(45);
    let metric = excited_spline(&mut rng);
    let samples = imu_samples(&metric, &true_biases(), None);
    let options = ImuInitOptions::default();
    let few = initialise(&metric, &samples[..10], &extrinsics(), &noise(), &options);
    assert_eq!(few.unwrap_err(), ImuInitError::TooFewSamples { found: 10, needed: options.min_samples });
    let mut outside = samples.clone();
    outside.push(ImuSample { timestamp_ns: metric.end_ns() + 1_000_000_000, ..samples[0] });
    let error = initialise(&metric, &outside, &extrinsics(), &noise(), &options).unwrap_err();
    assert!(matches!(error, ImuInitError::SampleOutsideSpline { timestamp_ns, .. } if timestamp_ns == metric.end_ns() + 1_000_000_000));
    let mut nan = samples.clone();
    nan[5].accel_m_s2.x = f64::NAN;
    assert!(matches!(initialise(&metric, &nan, &extrinsics(), &noise(), &options), Err(ImuInitError::Invalid(_))));
    let zero_noise = ImuNoise { accel_sigma_m_s2: 0.0, ..noise() };
    assert!(matches!(initialise(&metric, &samples, &extrinsics(), &zero_noise, &options), Err(ImuInitError::Invalid(_))));
}

#[test]
fn summed_windows_recover_exact_values_and_single_windows_match_the_imu_residuals() {
    let mut rng = Lcg(46);
    let metric = excited_spline(&mut rng);
    let samples = imu_samples(&metric, &true_biases(), None);
    let frame = VisualFrame::new();
    let visual = frame.apply(&metric);
    let options = ImuInitOptions { window_samples: 20, ..ImuInitOptions::default() };
    let init = initialise(&visual, &samples, &extrinsics(), &noise(), &options).unwrap();
    let scale_error = (init.scale * VISUAL_PER_METRE - 1.0).abs();
    let gravity_error_rad = init.gravity.direction().angle(&frame.gravity_direction());
    let accel_error = relative_error(&init.biases.accel_m_s2, &true_biases().accel_m_s2);
    eprintln!(
        "windows of 20: scale error {scale_error:.2e}, gravity {gravity_error_rad:.2e} rad, b_a {accel_error:.2e}, {:?}",
        init.conditioning
    );
    assert!(scale_error < EXACT_TOLERANCE && gravity_error_rad < EXACT_TOLERANCE && accel_error < EXACT_TOLERANCE);
    // With windows of one sample the closed form equals the normal equations built from
    // `imu_residual` (the world-frame residual is R_wi times the IMU-frame one), away from the
    // solution too.
    let terms: Vec<SampleTerms> = samples.iter().map(|s| sample_terms(&visual, s, &extrinsics()).unwrap()).collect();
    let state = ImuState { scale: 2.5, gravity: GravityDirection::from_direction(&Vector3::new(0.1, -0.2, -1.0)).unwrap() };
    let biases = ImuBiases { gyro_rad_s: Vector3::zeros(), accel_m_s2: Vector3::new(0.3, 0.1, -0.2) };
    let closed = window_normal(&windows(&terms, 1), &biases, &state, &noise());
    let reference = refinement_normal(&visual, &samples, &biases, &state, &extrinsics(), &noise()).unwrap();
    let h_error = (closed.h - reference.h).norm() / reference.h.norm();
    let gradient_error = (closed.gradient - reference.gradient).norm() / reference.gradient.norm();
    let cost_error = (closed.accel_sum_squares_m2_s4 / reference.accel_sum_squares_m2_s4 - 1.0).abs();
    eprintln!("single windows vs imu_residual: H {h_error:.2e}, gradient {gradient_error:.2e}, cost {cost_error:.2e}");
    assert!(h_error < EXACT_TOLERANCE && gradient_error < EXACT_TOLERANCE && cost_error < EXACT_TOLERANCE);
}

/// A 10 s walk-like metric spline at TRGS-SLAM's knots (half a 30 Hz frame period): 0.7 m/s
/// forward with a 2.5 Hz gait bob and a slow sway (about 1 m/s² of acceleration), heading and
/// pitch wandering by small random steps.
fn walk_spline(rng: &mut Lcg) -> UniformPoseSpline {
    let knot_s = 1.0 / 60.0;
    let mut rotation = so3::exp(&Vector3::new(-1.6, 0.1, 0.2));
    let points = (0..600)
        .map(|k| {
            let t = k as f64 * knot_s;
            rotation = so3::renormalize(&(rotation * so3::exp(&(rng.vector() * 0.02))));
            let tau = std::f64::consts::TAU;
            let position_m = Vector3::new(0.7 * t, 0.3 * (tau * 0.3 * t).sin(), 0.03 * (tau * 2.5 * t).sin());
            ControlPoint { rotation: Rotation3::from(rotation), position_m }
        })
        .collect();
    UniformPoseSpline::new(0, (knot_s * 1e9).round() as i64, points).unwrap_or_else(|e| panic!("{e}"))
}

/// The spline with independent N(0, σ²) noise on every control point's position (visual units).
fn jittered(spline: &UniformPoseSpline, sigma: f64, rng: &mut Lcg) -> UniformPoseSpline {
    let points = spline
        .control_points()
        .iter()
        .map(|c| ControlPoint { rotation: c.rotation, position_m: c.position_m + rng.normal_vector() * sigma })
        .collect();
    UniformPoseSpline::new(spline.start_ns(), spline.knot_interval_ns(), points).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn position_windows_recover_the_scale_from_a_jittered_visual_spline_where_acceleration_windows_fail() {
    let mut rng = Lcg(47);
    let metric = walk_spline(&mut rng);
    let samples = imu_samples(&metric, &true_biases(), Some(&mut rng));
    let frame = VisualFrame::new();
    let visual = frame.apply(&metric);
    // Judge the estimates themselves: no degeneracy bounds.
    let loose = ImuInitOptions::default().unbounded();
    let boxes = ImuInitOptions { window_samples: 20, ..loose };
    let hats = ImuInitOptions { window_samples: 150, position_windows: true, ..loose };
    let scale_error = |spline: &UniformPoseSpline, options: &ImuInitOptions| {
        let init = initialise(spline, &samples, &extrinsics(), &noise(), options).unwrap_or_else(|e| panic!("{e}"));
        (init.scale * VISUAL_PER_METRE - 1.0, init.gravity.direction().angle(&frame.gravity_direction()))
    };
    // Without jitter both are right (the hat's quadrature error is O(Δt²·ȧ)).
    let (exact_box, _) = scale_error(&visual, &boxes);
    let (exact_hat, exact_gravity) = scale_error(&visual, &hats);
    // 1 cm of position jitter per control point, as measured on tracked walks.
    let noisy = jittered(&visual, 0.01 * VISUAL_PER_METRE, &mut rng);
    let (jitter_box, _) = scale_error(&noisy, &boxes);
    let (jitter_hat, jitter_gravity) = scale_error(&noisy, &hats);
    eprintln!(
        "scale error: exact box {exact_box:.2e}, hat {exact_hat:.2e} (gravity {exact_gravity:.2e} rad); \
         1 cm jitter box {jitter_box:.3}, hat {jitter_hat:.3} (gravity {jitter_gravity:.2e} rad)"
    );
    assert!(exact_box.abs() < 1e-2 && exact_hat.abs() < 1e-2 && exact_gravity < 1e-2);
    assert!(jitter_box < -0.5, "the box windows' scale should collapse under jitter: {jitter_box}");
    assert!(jitter_hat.abs() < 0.05 && jitter_gravity < 0.02, "hat windows: scale {jitter_hat}, gravity {jitter_gravity} rad");
}

#[test]
fn overflowing_equations_are_an_error_not_a_hang() {
    // nalgebra's SVD and eigen-decomposition loop forever on non-finite input; a finite sample
    // whose square overflows must end in an error (it did hang a SLAM run before the guard).
    let mut rng = Lcg(48);
    let metric = excited_spline(&mut rng);
    let mut samples = imu_samples(&metric, &true_biases(), None);
    samples[100].accel_m_s2 = Vector3::new(1e300, -1e300, 1e300);
    let visual = VisualFrame::new().apply(&metric);
    for options in [ImuInitOptions::default(), ImuInitOptions { window_samples: 20, position_windows: true, ..ImuInitOptions::default() }] {
        let result = initialise(&visual, &samples, &extrinsics(), &noise(), &options);
        assert!(matches!(result, Err(ImuInitError::Invalid(_))), "{result:?}");
    }
}

#[test]
fn box_smoothed_long_windows_hold_the_scale_under_tracked_walk_jitter() {
    // 4 cm of jitter per control point, the low end measured on tracked walks (4–9 cm): the
    // 0.75 s hats miss the scenarios' 3 %; hats of 2 s averaged over ±0.5 s of centres do not.
    let mut rng = Lcg(49);
    let metric = walk_spline(&mut rng);
    let samples = imu_samples(&metric, &true_biases(), Some(&mut rng));
    let frame = VisualFrame::new();
    let noisy = jittered(&frame.apply(&metric), 0.04 * VISUAL_PER_METRE, &mut rng);
    let loose = ImuInitOptions { position_windows: true, ..ImuInitOptions::default() }.unbounded();
    let short = ImuInitOptions { window_samples: 150, ..loose };
    let smoothed = ImuInitOptions { window_samples: 400, box_half_samples: 100, window_stride_samples: 20, ..loose };
    let errors = |options: &ImuInitOptions| {
        let init = initialise(&noisy, &samples, &extrinsics(), &noise(), options).unwrap_or_else(|e| panic!("{e}"));
        (init.scale * VISUAL_PER_METRE - 1.0, init.gravity.direction().angle(&frame.gravity_direction()))
    };
    let (short_scale, short_gravity) = errors(&short);
    let (smooth_scale, smooth_gravity) = errors(&smoothed);
    eprintln!("4 cm jitter: 0.75 s hats scale {short_scale:.3} gravity {short_gravity:.2e} rad; smoothed 2 s scale {smooth_scale:.3} gravity {smooth_gravity:.2e} rad");
    // Measured: −4.8 % and 1.9° against −0.3 % and 0.15°.
    assert!(
        short_scale.abs() > 0.03 && short_gravity > 1f64.to_radians(),
        "the short hats should miss: {short_scale}, {short_gravity} rad"
    );
    assert!(
        smooth_scale.abs() < 0.01 && smooth_gravity < 0.5f64.to_radians(),
        "smoothed windows: scale {smooth_scale}, gravity {smooth_gravity} rad"
    );
}

#[test]
fn one_hat_per_box_is_the_plain_hat() {
    // A box of half-width below the step holds one hat: the equations must be those of the plain
    // hats exactly (the default path), and the stride must only pick centres.
    let mut rng = Lcg(50);
    let metric = walk_spline(&mut rng);
    let samples = imu_samples(&metric, &true_biases(), Some(&mut rng));
    let visual = VisualFrame::new().apply(&metric);
    let terms = samples.iter().map(|s| sample_terms(&visual, s, &extrinsics())).collect::<Result<Vec<_>, _>>().unwrap();
    let plain = hat_windows(&visual, &samples, &terms, &HatWindows { half: 60, box_half: 0, stride: 0 }, &extrinsics()).unwrap();
    let tiny_box = hat_windows(&visual, &samples, &terms, &HatWindows { half: 60, box_half: 3, stride: 60 }, &extrinsics()).unwrap();
    let dense = hat_windows(&visual, &samples, &terms, &HatWindows { half: 60, box_half: 0, stride: 30 }, &extrinsics()).unwrap();
    assert_eq!(plain.len(), tiny_box.len());
    assert!(dense.len() + 1 >= 2 * plain.len() && dense.len() <= 2 * plain.len());
    for (k, (a, b)) in plain.iter().zip(&tiny_box).enumerate() {
        let c = &dense[2 * k];
        for other in [b, c] {
            assert_eq!(
                (a.count, a.noise_weight_sq, a.acceleration),
                (other.count, other.noise_weight_sq, other.acceleration),
                "window {k}"
            );
            assert_eq!(a.rotated_specific_force_m_s2, other.rotated_specific_force_m_s2, "window {k}");
        }
    }
}

#[test]
fn agreement_r2_is_one_on_exact_data_and_predicts_the_attenuated_scale_under_jitter() {
    // Step 8: the forward scale is attenuated by r² and the reverse inflated by 1/r², so on
    // jittered data the forward (linear) scale is ≈ r² of the true one, and r² ≈ 1 when exact.
    let mut rng = Lcg(51);
    let metric = walk_spline(&mut rng);
    let samples = imu_samples(&metric, &true_biases(), Some(&mut rng));
    let visual = VisualFrame::new().apply(&metric);
    let loose = ImuInitOptions::default().unbounded();
    let boxes = ImuInitOptions { window_samples: 20, ..loose };
    let hats = ImuInitOptions { window_samples: 150, position_windows: true, ..loose };
    let run = |spline: &UniformPoseSpline, options: &ImuInitOptions| {
        initialise(spline, &samples, &extrinsics(), &noise(), options).unwrap_or_else(|e| panic!("{e}"))
    };
    let exact = run(&visual, &hats);
    let noisy = jittered(&visual, 0.01 * VISUAL_PER_METRE, &mut rng);
    let (jitter_box, jitter_hat) = (run(&noisy, &boxes), run(&noisy, &hats));
    let attenuation = jitter_box.linear_scale * VISUAL_PER_METRE;
    eprintln!(
        "r²: exact {:.4}; 1 cm jitter: hats {:.3}, boxes {:.3} with linear scale {attenuation:.3} of the truth",
        exact.agreement_r2, jitter_hat.agreement_r2, jitter_box.agreement_r2
    );
    assert!(exact.agreement_r2 > 0.99 && exact.agreement_r2 < 1.01, "{}", exact.agreement_r2);
    assert!(jitter_hat.agreement_r2 > 0.9, "hats hold under 1 cm of jitter: {}", jitter_hat.agreement_r2);
    assert!(jitter_box.agreement_r2 < 0.5, "boxes collapse: {}", jitter_box.agreement_r2);
    assert!((attenuation - jitter_box.agreement_r2).abs() < 0.1, "attenuation {attenuation} against r² {}", jitter_box.agreement_r2);
}

#[path = "imu_prior_tests.rs"]
mod prior_tests;
