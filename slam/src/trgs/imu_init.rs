//! TRGS-SLAM's analytic IMU initialisation (§4: gravity direction, scale, gyroscope and
//! accelerometer biases from a visual spline and the IMU samples it covers).
//!
//! Inputs: a camera spline `world_from_camera` known up to a scale (positions in visual units
//! u, s = metres per unit unknown) in a world frame whose gravity direction is unknown (TRGS
//! starts its trajectory at identity, so the world is the first camera's frame), the IMU samples
//! of its span, the camera–IMU extrinsic (R_ci, r) = camera_from_imu (r in metres) and the clock
//! offset (an IMU stamp t_imu is read at camera time t_imu − shift). The spline gives R_wc, ω, ω̇
//! (camera frame; rotations do not scale) and a (world, visual units: it scales with the
//! positions). The accelerometer model of [`crate::trajectory::imu`] is
//! a_meas = R_wiᵀ·(s·a − g) + R_ciᵀ·l + b_a, R_wi = R_wc·R_ci, l = ω̇ × r + ω × (ω × r):
//! only the visual acceleration a is multiplied by s; the lever-arm term l is metric already.
//!
//! 1. Gyroscope bias, closed form: b_g = (1/N)·Σ_k (ω_meas,k − R_ciᵀ·ω_k), the least-squares
//!    solution of ω_meas = R_ciᵀ·ω + b_g with equal weights.
//! 2. Linear (s, g, b_a), 7 unknowns, gravity magnitude free: multiplying the model by R_wi,
//!    R_wi·a_meas − R_wc·l = s·a − g + R_wi·b_a, three rows [a, −I, R_wi]·(s, g, b_a) = y per
//!    sample, solved in the least-squares sense through the normal equations after equilibrating
//!    their columns (unit diagonal), with the pseudo-inverse (singular values below
//!    [`PSEUDO_INVERSE_RELATIVE_CUTOFF`] of the largest dropped). When the rotations excite one
//!    axis only (a yaw-only orbit), the component of R_wi·b_a along that axis is constant and
//!    cannot be told from g: the linear problem is rank 6, reported as its condition number.
//! 3. Constrained refinement with |g| = 9.80665 m/s²: Gauss–Newton on x = (s, δ_g (2 dof of
//!    [`GravityDirection::perturbed`]), b_a) minimising Σ_k |r_a,k/σ_a|² with the residual and
//!    Jacobians of [`imu_residual`], started from the linear solution (g direction normalised).
//!    The constraint makes the vertical bias observable through |s·a − g + R_wi·b_a|.
//! 4. Conditioning at the solution, from H = JᵀJ of the normalised accelerometer residuals:
//!    the 1σ uncertainties √diag(H⁻¹) (white-noise lower bounds: spline errors are ignored) and
//!    the condition number √(λ_max/λ_min) of D·H·D, D = diag(H)^(−½) (a unit-free measure of
//!    how collinear the columns are). Slow motion leaves a ≈ 0 (scale unobservable) or R_wi ≈
//!    constant (bias indistinguishable from gravity): [`ImuInitError::DegenerateMotion`] is
//!    returned when a bound of [`ImuInitOptions`] is exceeded, with the figures, so the caller
//!    can wait for more excitation and retry (TRGS re-runs the initialisation periodically).
//!
//! 5. Integrated model ([`ImuInitOptions::window_samples`] > 1): summing the equations of n_w
//!    consecutive samples, Y_w = Σ y_k, A_w = Σ a_k, B_w = Σ R_wi,k, gives
//!    Y_w = s·A_w − n_w·g + B_w·b_a with noise σ_a·√n_w (world frame, rotation-invariant), a
//!    rectangle-rule integral of the model: Δt·A_w ≈ Δv. It low-passes both sides, so the
//!    spline's acceleration noise (pose jitter differentiated twice, which biases a
//!    least-squares scale low: errors in the variables) averages out. Steps 2–4 run on the
//!    window equations, the refinement with the closed-form Jacobians ∂/∂s = −A_w,
//!    ∂/∂δ_g = n_w·∂g/∂δ_g, ∂/∂b_a = −B_w (over σ_a·√n_w).
//!
//! 6. Position windows ([`ImuInitOptions::position_windows`]): the box sum of step 5 still
//!    takes the spline's acceleration, and jitter of the tracked poses, differentiated twice,
//!    swamps it (measured on a tracked walk, TRGS-SLAM sharp mode: 33 m/s² of error against
//!    1.7 m/s² of signal over 0.1 s). Weighting the samples of a window of half-width Δ by the
//!    hat Δ − |t − t_c| turns Σ w·a into p(t_c − Δ) − 2·p(t_c) + p(t_c + Δ), a second difference
//!    of positions: pose jitter σ_p enters as √6·σ_p/Δ² instead of ≈ σ_p/knot². The equation
//!    of a window is that of step 5 with hat weights (see `hat_windows`).
//!
//! 7. Smoothed position windows ([`ImuInitOptions::box_half_samples`] = b > 0): the mean of the
//!    hat windows centred every few samples within ± b of a centre, whose kernel is the hat
//!    convolved with a box, so the positions enter box-averaged over 2b. On tracked walks the
//!    per-frame jitter (4–9 cm) still drowns 0.75 s hats (the IMU explains under 25 % of their
//!    variance); box-averaged over 0.5 s and spread over 2–2.5 s it explains 77–90 %
//!    (BENCHMARKS.md, TRGS, "the IMU initialisation's regression on the walk"). Windows may
//!    overlap more than by half ([`ImuInitOptions::window_stride_samples`]); their noise is then
//!    correlated and the σ of step 4 optimistic by about √(width/stride).
//!
//! 8. Agreement ([`ImuInitialisation::agreement_r2`]): step 2 regresses the IMU side on the
//!    visual one, and noise in the visual side (tracking error) attenuates its scale towards 0
//!    by r², the share of the equations' variance the two sides have in common. Regressing the
//!    other way (visual on IMU, the same nuisance unknowns) inflates it by 1/r², so
//!    r² = s_forward / s_reverse (1 for exact data); see `agreement_r2`.
//!
//! 9. Bias priors ([`ImuInitOptions::accel_bias_prior_sigma_m_s2`],
//!    [`ImuInitOptions::gyro_bias_prior_sigma_rad_s`]): zero-mean Gaussian priors on b_a (in the
//!    linear stage and the refinement) and b_g (the closed form of step 1); see `imu_priors.rs`
//!    for why the tracked walks need the first and for the formulas.
//!
//! The official code (umautobots/trgs_slam at 07ba901, `trajectory/imu_utils.py`, after
//! Zuñiga-Noël et al. 2021) differs: the gyroscope bias by Levenberg–Marquardt on preintegrated
//! rotations; (s, b_a, g) in closed form with |g| = 9.80665 through a Lagrange multiplier (a
//! degree-6 polynomial), from triplets of keyframes more than 0.5 s apart — second differences
//! of positions against preintegrated Δv, Δp, so the same low-pass as step 6 — weighted by the
//! white-noise preintegration covariance (densities × 10) with a b_a prior of precision 1e5, on
//! every keyframe since the start, re-solved every 10 s. It has no acceptance test: any real root
//! is taken. Here [`initialise`] refuses a solution whose bounds of [`ImuInitOptions`] are
//! exceeded; the running system lifts those bounds by default (`imu.acceptance = plausible`,
//! only a plausibility test), since on every tracked walk measured they refused every try.
//!
//! Applying the result ([`WorldAlignment`]): the new world w' has w'_from_w = (s·R_a, 0), R_a the
//! smallest rotation taking the estimated gravity direction ĝ to (0, 0, −1), so that
//! R_w'c = R_a·R_wc and p_w' = s·R_a·p_w (origin kept, yaw left as it was). The control points
//! map the same way (the cumulative spline commutes with a left rotation and is linear in its
//! positions), so w'_from_camera is metric and gravity-aligned: its residuals with scale 1 and
//! gravity −z equal the original ones with (s, g).

use crate::trajectory::{
    imu_residual, ControlPoint, GravityDirection, ImuBiases, ImuExtrinsics, ImuNoise, ImuState, TrajectoryError, UniformPoseSpline,
};
use isotherm_sequence::{ImuSample, Pose};
use nalgebra::{Matrix3, Rotation3, SMatrix, SVector, Translation3, UnitQuaternion, Vector3};
#[path = "imu_windows.rs"]
mod windows;
use windows::{agreement_r2, hat_windows, windows, HatWindows};
#[path = "imu_priors.rs"]
mod priors;
use priors::BiasPriors;
#[path = "imu_linear.rs"]
mod linear;
use linear::{condition_number, equilibrate, linear_normal, solve_linear, solve_linear_normal};
pub use linear::{LinearSolution, PSEUDO_INVERSE_RELATIVE_CUTOFF};

/// Unknowns of the constrained refinement: s, δ_g (2), b_a (3).
const REFINED_UNKNOWNS: usize = 6;

/// Options of [`initialise`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuInitOptions {
    /// Fewest IMU samples accepted.
    pub min_samples: usize,
    /// Most Gauss–Newton iterations of the constrained refinement.
    pub max_iterations: usize,
    /// Stop when every step component is below this (s, rad, m/s²: all O(1) quantities).
    pub step_tolerance: f64,
    /// Degenerate when the 1σ scale uncertainty exceeds this fraction of the scale.
    pub max_relative_scale_sigma: f64,
    /// Degenerate when the 1σ gravity direction uncertainty (larger axis) exceeds this, rad.
    pub max_gravity_sigma_rad: f64,
    /// Degenerate when the 1σ accelerometer bias uncertainty (largest axis) exceeds this, m/s².
    pub max_accel_bias_sigma_m_s2: f64,
    /// Degenerate when the condition number of the equilibrated refinement exceeds this.
    pub max_condition_number: f64,
    /// Consecutive samples summed into one equation (1: every sample its own, the per-sample
    /// model; more: the integrated model of the module documentation, step 5).
    pub window_samples: usize,
    /// With `window_samples` = n > 1: weigh the 2n samples of a window by a hat and take the
    /// spline's positions instead of its accelerations (step 6 of the module documentation);
    /// false: the box windows of step 5.
    pub position_windows: bool,
    /// With `position_windows`: average the hat windows centred within ± this many samples of
    /// each window's centre (a hat convolved with a box, step 7 of the module documentation;
    /// 0: the plain hat).
    pub box_half_samples: usize,
    /// With `position_windows`: samples between window centres (0: half the hat's width).
    pub window_stride_samples: usize,
    /// 1σ of a zero-mean prior on each axis of the accelerometer bias, m/s² (step 9 of the
    /// module documentation; ∞: none).
    pub accel_bias_prior_sigma_m_s2: f64,
    /// 1σ of a zero-mean prior on each axis of the gyroscope bias, rad/s (∞: none).
    pub gyro_bias_prior_sigma_rad_s: f64,
}

impl Default for ImuInitOptions {
    fn default() -> Self {
        Self {
            min_samples: 200,
            max_iterations: 20,
            step_tolerance: 1e-10,
            // 0.2 % of the scale, 0.05° of gravity, 5 mm/s² of bias at 1σ (white noise only):
            // a tenth of the acceptance test's tolerances, as spline errors add to them.
            max_relative_scale_sigma: 2e-3,
            max_gravity_sigma_rad: 0.05_f64.to_radians(),
            max_accel_bias_sigma_m_s2: 5e-3,
            // Beyond 1e4 the equilibrated columns are collinear to 1e-8 in squared terms.
            max_condition_number: 1e4,
            window_samples: 1,
            position_windows: false,
            box_half_samples: 0,
            window_stride_samples: 0,
            accel_bias_prior_sigma_m_s2: f64::INFINITY,
            gyro_bias_prior_sigma_rad_s: f64::INFINITY,
        }
    }
}

impl ImuInitOptions {
    /// The same options with every degeneracy bound lifted: only a non-positive scale is
    /// refused (the running system's `imu.acceptance = plausible`; tests judging the estimates).
    pub fn unbounded(self) -> Self {
        Self {
            max_relative_scale_sigma: f64::INFINITY,
            max_gravity_sigma_rad: f64::INFINITY,
            max_accel_bias_sigma_m_s2: f64::INFINITY,
            max_condition_number: f64::INFINITY,
            ..self
        }
    }
}

/// How well the motion determines the estimates (see the module documentation, step 4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuInitConditioning {
    /// Condition number of the equilibrated constrained problem (∞ when singular).
    pub condition_number: f64,
    /// Condition number of the equilibrated 7-unknown linear problem (∞ when singular).
    pub linear_condition_number: f64,
    /// 1σ of the scale, metres per visual unit.
    pub scale_sigma: f64,
    /// 1σ of the gravity direction, larger of its two axes, rad.
    pub gravity_sigma_rad: f64,
    /// 1σ of the accelerometer bias, largest axis, m/s².
    pub accel_bias_sigma_m_s2: f64,
    /// 1σ of the gyroscope bias per axis, rad/s.
    pub gyro_bias_sigma_rad_s: f64,
}

/// The outcome of [`initialise`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuInitialisation {
    /// Metres per visual unit.
    pub scale: f64,
    /// Gravity direction in the spline's world.
    pub gravity: GravityDirection,
    /// Gyroscope and accelerometer biases (constant over the span).
    pub biases: ImuBiases,
    /// The linear stage's scale, before the |g| constraint.
    pub linear_scale: f64,
    /// The linear stage's gravity, m/s² (its norm is free).
    pub linear_gravity_m_s2: Vector3<f64>,
    /// Conditioning at the solution.
    pub conditioning: ImuInitConditioning,
    /// IMU samples used.
    pub samples_used: usize,
    /// Gauss–Newton iterations run.
    pub iterations: usize,
    /// RMS over samples of |ω_meas − R_ciᵀ·ω − b_g|, rad/s.
    pub gyro_rms_residual_rad_s: f64,
    /// RMS over samples of the accelerometer residual norm (over windows of their mean when
    /// windows are summed), m/s².
    pub accel_rms_residual_m_s2: f64,
    /// The share of the linear equations' variance the visual and IMU sides have in common
    /// (module documentation, step 8): 1 for exact data, ≤ 0 when they disagree in sign.
    pub agreement_r2: f64,
}

impl ImuInitialisation {
    /// The scale and gravity as the IMU residuals take them.
    pub fn state(&self) -> ImuState {
        ImuState { scale: self.scale, gravity: self.gravity }
    }

    /// The new world frame that makes the spline metric and gravity-aligned.
    pub fn world_alignment(&self) -> WorldAlignment {
        WorldAlignment::new(self.scale, &self.gravity)
    }
}

/// Why [`initialise`] gave no estimate.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ImuInitError {
    /// Fewer samples than [`ImuInitOptions::min_samples`].
    #[error("IMU initialisation needs at least {needed} samples, found {found}")]
    TooFewSamples {
        /// Samples given.
        found: usize,
        /// Samples needed.
        needed: usize,
    },
    /// A sample whose camera time the spline does not cover.
    #[error("IMU sample at {timestamp_ns} ns lies outside the spline: {source}")]
    SampleOutsideSpline {
        /// The sample's IMU stamp, ns.
        timestamp_ns: i64,
        /// The spline's error.
        source: TrajectoryError,
    },
    /// The motion does not determine scale, gravity or biases; wait for more excitation.
    #[error(
        "degenerate motion for IMU initialisation ({reason}): condition {:.3e}, σ scale {:.3e}, σ gravity {:.3e} rad, σ b_a {:.3e} m/s²",
        conditioning.condition_number, conditioning.scale_sigma, conditioning.gravity_sigma_rad, conditioning.accel_bias_sigma_m_s2
    )]
    DegenerateMotion {
        /// Which bound failed.
        reason: String,
        /// The figures (infinite where the equations are singular).
        conditioning: ImuInitConditioning,
    },
    /// Non-finite or invalid inputs (noise σ, extrinsics).
    #[error("IMU initialisation: {0}")]
    Invalid(String),
}

impl From<ImuInitError> for crate::error::SlamError {
    fn from(error: ImuInitError) -> Self {
        crate::error::SlamError::Invalid(error.to_string())
    }
}

/// The similarity w'_from_w = (scale·R_a, 0) of the module documentation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorldAlignment {
    /// R_a: takes the estimated gravity direction to (0, 0, −1).
    pub rotation: Rotation3<f64>,
    /// Metres per visual unit.
    pub scale: f64,
}

impl WorldAlignment {
    /// The alignment of a scale and a gravity direction (smallest rotation, yaw kept).
    pub fn new(scale: f64, gravity: &GravityDirection) -> Self {
        let down = Vector3::new(0.0, 0.0, -1.0);
        let rotation = Rotation3::rotation_between(&gravity.direction(), &down)
            .unwrap_or_else(|| Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI));
        Self { rotation, scale }
    }

    /// w'_from_camera of a w_from_camera pose: (R_a·R, s·R_a·p).
    pub fn apply_to_pose(&self, world_from_camera: &Pose) -> Pose {
        let rotation = UnitQuaternion::from_rotation_matrix(&self.rotation) * world_from_camera.rotation;
        Pose::from_parts(Translation3::from(self.rotation * world_from_camera.translation.vector * self.scale), rotation)
    }

    /// The spline with every control point mapped like [`Self::apply_to_pose`].
    pub fn apply_to_spline(&self, spline: &UniformPoseSpline) -> Result<UniformPoseSpline, TrajectoryError> {
        let points = spline
            .control_points()
            .iter()
            .map(|c| ControlPoint { rotation: self.rotation * c.rotation, position_m: self.rotation * c.position_m * self.scale })
            .collect();
        UniformPoseSpline::new(spline.start_ns(), spline.knot_interval_ns(), points)
    }
}

/// What one sample (or a window of summed samples) contributes, read once from the spline.
#[derive(Clone, Copy)]
struct SampleTerms {
    /// Σ of the samples' weights (1 for a sample; s² for a hat window, step 6).
    count: f64,
    /// Σ of the squared weights (the noise variance of the window over σ_a²).
    noise_weight_sq: f64,
    /// R_wi.
    world_from_imu: Matrix3<f64>,
    /// Spline acceleration a (world, visual units/s²).
    acceleration: Vector3<f64>,
    /// y = R_wi·a_meas − R_wc·l.
    rotated_specific_force_m_s2: Vector3<f64>,
    /// ω_meas − R_ciᵀ·ω.
    gyro_difference_rad_s: Vector3<f64>,
}

fn sample_terms(spline: &UniformPoseSpline, sample: &ImuSample, extrinsics: &ImuExtrinsics) -> Result<SampleTerms, ImuInitError> {
    let s = spline
        .sample_at(sample.timestamp_ns, -extrinsics.timeshift_cam_imu_s)
        .map_err(|source| ImuInitError::SampleOutsideSpline { timestamp_ns: sample.timestamp_ns, source })?;
    let r_ci = extrinsics.camera_from_imu.rotation.to_rotation_matrix().into_inner();
    let r_wc = s.world_from_camera.rotation.to_rotation_matrix().into_inner();
    let lever = extrinsics.camera_from_imu.translation.vector;
    let (omega, alpha) = (s.angular_velocity_in_camera_rad_s, s.angular_acceleration_in_camera_rad_s2);
    let lever_acceleration = alpha.cross(&lever) + omega.cross(&omega.cross(&lever));
    let world_from_imu = r_wc * r_ci;
    Ok(SampleTerms {
        count: 1.0,
        noise_weight_sq: 1.0,
        world_from_imu,
        acceleration: s.acceleration_in_world_m_s2,
        rotated_specific_force_m_s2: world_from_imu * sample.accel_m_s2 - r_wc * lever_acceleration,
        gyro_difference_rad_s: sample.gyro_rad_s - r_ci.transpose() * omega,
    })
}

/// The linear stage alone (module documentation, step 2) on `samples` against `spline`.
pub fn linear_solution(
    spline: &UniformPoseSpline,
    samples: &[ImuSample],
    extrinsics: &ImuExtrinsics,
) -> Result<LinearSolution, ImuInitError> {
    let terms = samples.iter().map(|s| sample_terms(spline, s, extrinsics)).collect::<Result<Vec<_>, _>>()?;
    solve_linear(&terms, 0.0)
}

/// Normal equations of the constrained refinement at a state: H = JᵀJ, g = Jᵀr, Σ|r|².
struct Normal {
    h: SMatrix<f64, REFINED_UNKNOWNS, REFINED_UNKNOWNS>,
    gradient: SVector<f64, REFINED_UNKNOWNS>,
    accel_sum_squares_m2_s4: f64,
}

fn refinement_normal(
    spline: &UniformPoseSpline,
    samples: &[ImuSample],
    biases: &ImuBiases,
    state: &ImuState,
    extrinsics: &ImuExtrinsics,
    noise: &ImuNoise,
) -> Result<Normal, ImuInitError> {
    let mut normal = Normal { h: SMatrix::zeros(), gradient: SVector::zeros(), accel_sum_squares_m2_s4: 0.0 };
    for sample in samples {
        let r = imu_residual(spline, sample, biases, state, extrinsics, noise)
            .map_err(|source| ImuInitError::SampleOutsideSpline { timestamp_ns: sample.timestamp_ns, source })?;
        let mut j = SMatrix::<f64, 3, REFINED_UNKNOWNS>::zeros();
        j.set_column(0, &r.accel_wrt_scale);
        j.fixed_view_mut::<3, 2>(0, 1).copy_from(&r.accel_wrt_gravity);
        j.fixed_view_mut::<3, 3>(0, 3).copy_from(&r.accel_wrt_accel_bias);
        normal.h += j.transpose() * j;
        normal.gradient += j.transpose() * r.accel;
        normal.accel_sum_squares_m2_s4 += (r.accel * noise.accel_sigma_m_s2).norm_squared();
    }
    Ok(normal)
}

/// Normal equations of the refinement on summed windows, in the world frame (step 5):
/// r_w = (Y_w − s·A_w + n_w·g − B_w·b_a)/(σ_a·√n_w); Σ|r|² reports the window means n_w⁻¹·r_w·σ.
fn window_normal(windows: &[SampleTerms], biases: &ImuBiases, state: &ImuState, noise: &ImuNoise) -> Normal {
    let mut normal = Normal { h: SMatrix::zeros(), gradient: SVector::zeros(), accel_sum_squares_m2_s4: 0.0 };
    let (g, g_jacobian) = (state.gravity.gravity_m_s2(), state.gravity.gravity_jacobian());
    for w in windows {
        let sigma = noise.accel_sigma_m_s2 * w.noise_weight_sq.sqrt();
        let r = (w.rotated_specific_force_m_s2 - w.acceleration * state.scale + g * w.count - w.world_from_imu * biases.accel_m_s2) / sigma;
        let mut j = SMatrix::<f64, 3, REFINED_UNKNOWNS>::zeros();
        j.set_column(0, &(-w.acceleration / sigma));
        j.fixed_view_mut::<3, 2>(0, 1).copy_from(&(g_jacobian * (w.count / sigma)));
        j.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-w.world_from_imu / sigma));
        normal.h += j.transpose() * j;
        normal.gradient += j.transpose() * r;
        normal.accel_sum_squares_m2_s4 += (r * sigma / w.count).norm_squared();
    }
    normal
}

fn check_inputs(samples: &[ImuSample], extrinsics: &ImuExtrinsics, noise: &ImuNoise, options: &ImuInitOptions) -> Result<(), ImuInitError> {
    if samples.len() < options.min_samples.max(REFINED_UNKNOWNS) {
        return Err(ImuInitError::TooFewSamples { found: samples.len(), needed: options.min_samples.max(REFINED_UNKNOWNS) });
    }
    let positive = |x: f64| x > 0.0 && x.is_finite();
    if !(positive(noise.accel_sigma_m_s2) && positive(noise.gyro_sigma_rad_s)) {
        return Err(ImuInitError::Invalid(format!(
            "noise σ must be positive and finite, found gyro {} rad/s, accel {} m/s²",
            noise.gyro_sigma_rad_s, noise.accel_sigma_m_s2
        )));
    }
    if !(extrinsics.timeshift_cam_imu_s.is_finite() && extrinsics.camera_from_imu.translation.vector.iter().all(|x| x.is_finite())) {
        return Err(ImuInitError::Invalid("the camera–IMU extrinsic and time shift must be finite".into()));
    }
    if let Some(bad) = samples.iter().find(|s| !(s.gyro_rad_s.iter().chain(s.accel_m_s2.iter()).all(|x| x.is_finite()))) {
        return Err(ImuInitError::Invalid(format!("non-finite IMU sample at {} ns", bad.timestamp_ns)));
    }
    Ok(())
}

/// The conditioning figures of a refinement normal matrix and the first failed bound, if any.
fn assess(
    normal: &Normal,
    scale: f64,
    linear_condition_number: f64,
    gyro_bias_sigma_rad_s: f64,
    options: &ImuInitOptions,
) -> (ImuInitConditioning, Option<String>) {
    let (equilibrated, d) = equilibrate(&normal.h);
    let condition_number = condition_number(&equilibrated, &d);
    let covariance = normal.h.try_inverse().filter(|c| c.iter().all(|x| x.is_finite()) && (0..REFINED_UNKNOWNS).all(|i| c[(i, i)] > 0.0));
    let sigma = |i: usize| covariance.as_ref().map_or(f64::INFINITY, |c| c[(i, i)].sqrt());
    let conditioning = ImuInitConditioning {
        condition_number,
        linear_condition_number,
        scale_sigma: sigma(0),
        gravity_sigma_rad: sigma(1).max(sigma(2)),
        accel_bias_sigma_m_s2: sigma(3).max(sigma(4)).max(sigma(5)),
        gyro_bias_sigma_rad_s,
    };
    let reason = if !(condition_number <= options.max_condition_number) {
        Some(format!("condition number above {:.1e}", options.max_condition_number))
    } else if !(scale > 0.0) {
        Some(format!("non-positive scale {scale:.3e}"))
    } else if !(conditioning.scale_sigma <= options.max_relative_scale_sigma * scale) {
        Some(format!("relative scale σ above {:.1e} at scale {scale:.4}", options.max_relative_scale_sigma))
    } else if !(conditioning.gravity_sigma_rad <= options.max_gravity_sigma_rad) {
        Some(format!("gravity σ above {:.1e} rad", options.max_gravity_sigma_rad))
    } else if !(conditioning.accel_bias_sigma_m_s2 <= options.max_accel_bias_sigma_m_s2) {
        Some(format!("accelerometer bias σ above {:.1e} m/s²", options.max_accel_bias_sigma_m_s2))
    } else {
        None
    };
    (conditioning, reason)
}

/// Estimates scale, gravity direction and both biases from a visual `spline` and the IMU
/// `samples` it covers (every sample must map into the spline's range); see the module
/// documentation for the method and the degeneracy test.
pub fn initialise(
    spline: &UniformPoseSpline,
    samples: &[ImuSample],
    extrinsics: &ImuExtrinsics,
    noise: &ImuNoise,
    options: &ImuInitOptions,
) -> Result<ImuInitialisation, ImuInitError> {
    check_inputs(samples, extrinsics, noise, options)?;
    let terms = samples.iter().map(|s| sample_terms(spline, s, extrinsics)).collect::<Result<Vec<_>, _>>()?;
    let n = terms.len() as f64;
    let priors =
        BiasPriors { accel_sigma_m_s2: options.accel_bias_prior_sigma_m_s2, gyro_sigma_rad_s: options.gyro_bias_prior_sigma_rad_s };
    let gyro_sum = terms.iter().map(|t| t.gyro_difference_rad_s).sum::<Vector3<f64>>();
    let gyro_bias_rad_s = priors.gyro_bias(&gyro_sum, n, noise.gyro_sigma_rad_s);
    let summed = match (options.window_samples > 1, options.position_windows) {
        (true, true) => {
            let shape =
                HatWindows { half: options.window_samples, box_half: options.box_half_samples, stride: options.window_stride_samples };
            hat_windows(spline, samples, &terms, &shape, extrinsics)?
        }
        (true, false) => windows(&terms, options.window_samples),
        (false, _) => terms.clone(),
    };
    if summed.len() < 3 {
        return Err(ImuInitError::TooFewSamples { found: samples.len(), needed: 6 * options.window_samples.max(1) });
    }
    let mean_noise_weight_sq = summed.iter().map(|t| t.noise_weight_sq).sum::<f64>() / summed.len() as f64;
    let linear_equations = linear_normal(&summed)?;
    let linear = solve_linear_normal(&linear_equations, priors.linear_ridge(noise.accel_sigma_m_s2, mean_noise_weight_sq))?;
    // The agreement is the data's (step 8): measured on the linear stage without the prior.
    let free_scale = if priors.accel_precision() > 0.0 { solve_linear_normal(&linear_equations, 0.0)?.scale } else { linear.scale };
    let start_direction =
        if linear.gravity_m_s2.norm() > 0.0 { linear.gravity_m_s2 } else { terms.iter().map(|t| -t.rotated_specific_force_m_s2).sum() };
    let gravity = GravityDirection::from_direction(&start_direction)
        .map_err(|e| ImuInitError::Invalid(format!("no gravity direction from the linear stage: {e}")))?;
    let mut state = ImuState { scale: linear.scale, gravity };
    let mut biases = ImuBiases { gyro_rad_s: gyro_bias_rad_s, accel_m_s2: linear.accel_bias_m_s2 };
    let normal_at = |biases: &ImuBiases, state: &ImuState| {
        let mut normal = if options.window_samples > 1 {
            window_normal(&summed, biases, state, noise)
        } else {
            refinement_normal(spline, samples, biases, state, extrinsics, noise)?
        };
        priors::add_refinement_prior(&mut normal.h, &mut normal.gradient, &biases.accel_m_s2, &priors);
        Ok(normal)
    };
    let mut normal = normal_at(&biases, &state)?;
    let mut iterations = 0;
    while iterations < options.max_iterations {
        let Some(step) = normal.h.cholesky().map(|c| -c.solve(&normal.gradient)) else { break };
        if !step.iter().all(|v| v.is_finite()) {
            break;
        }
        state.scale += step[0];
        state.gravity = state.gravity.perturbed(&[step[1], step[2]]);
        biases.accel_m_s2 += Vector3::new(step[3], step[4], step[5]);
        iterations += 1;
        normal = normal_at(&biases, &state)?;
        if step.amax() < options.step_tolerance {
            break;
        }
    }
    let gyro_bias_sigma_rad_s = priors.gyro_bias_sigma(n, noise.gyro_sigma_rad_s);
    let (conditioning, reason) = assess(&normal, state.scale, linear.condition_number, gyro_bias_sigma_rad_s, options);
    if let Some(reason) = reason {
        return Err(ImuInitError::DegenerateMotion { reason, conditioning });
    }
    let gyro_sum_squares: f64 = terms.iter().map(|t| (t.gyro_difference_rad_s - gyro_bias_rad_s).norm_squared()).sum();
    Ok(ImuInitialisation {
        scale: state.scale,
        gravity: state.gravity,
        biases,
        linear_scale: linear.scale,
        linear_gravity_m_s2: linear.gravity_m_s2,
        conditioning,
        samples_used: samples.len(),
        iterations,
        gyro_rms_residual_rad_s: (gyro_sum_squares / n).sqrt(),
        accel_rms_residual_m_s2: (normal.accel_sum_squares_m2_s4 / summed.len() as f64).sqrt(),
        agreement_r2: agreement_r2(&summed, free_scale),
    })
}

#[cfg(test)]
#[path = "imu_init_tests.rs"]
mod tests;
