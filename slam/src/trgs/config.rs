//! TRGS-SLAM's configuration (`isotherm slam --system trgs --config FILE`, `[slam] set = [...]`
//! in a scenario): one struct per stage with the official defaults (umautobots/trgs_slam), the
//! ablation switches of the paper, and range checks that name the key a bad value breaks.
//!
//! # Changes from the official defaults, and why
//! - `mapping.iterations_per_keyframe` renders **one** keyframe per iteration (the official
//!   code renders the whole window and the random past keyframes in every one of its 80
//!   iterations). On 2 CPU cores a 160×128 five-raster render with its backward pass takes
//!   ≈ 54 ms (`BENCHMARKS.md`), so the official schedule would cost ≈ 43 s per keyframe.
//!   With one keyframe per iteration, 200 iterations (not 80) were needed on the quickstart
//!   office orbit: at 80 tracking was lost after 25 frames, at 200 none of 90 frames was
//!   (Sim(3) ATE 3.6 cm over a 1.37 m path, 160×128).
//! - Tracking is Gauss–Newton on a rigid correction of the frame's control points (≤ 20
//!   iterations, same convergence thresholds) instead of ≤ 100 Adam steps on them; see
//!   [`super::tracking`].
//! - The spline is extended by placing each new control point at the prediction of its time
//!   instead of a least-squares fit of the new points (which diverged; see `extend`).
//! - Before IMU initialisation the rotation of the prediction integrates the gyroscope
//!   (rotation needs neither scale nor gravity); the official code predicts constant velocity
//!   and lets the gyroscope loss pull the rotation during tracking.
//! - The IMU initialisation's equations are hat windows of 2 s over the spline's positions,
//!   box-averaged over ± 0.5 s (`imu.window_samples`, `imu.box_samples`), instead of keyframe
//!   triplets: the same low-pass, longer, because the tracked positions jitter by 4–9 cm per
//!   frame on the walks (unit test: 4 cm of jitter, −0.3 % scale against −4.8 % for 0.75 s hats).
//!   As in the official code any plausible root is taken (`imu.acceptance`), but one whose
//!   tracked trajectory and accelerometer share less than half their variance is refused
//!   (`imu.min_agreement_r2`; the official code has no such test): on the 30 s indoor walk the
//!   update at 20 s had r² = 0.23 and its scale 0.49 halved the map.
//! - The IMU loss is the official `norm` form (`imu.loss`); the `squared` normalised form
//!   that this crate used first is 17× stronger at 1 m/s² of error and unbounded: on the 30 s
//!   indoor walk (320×256 → 160×128, sharp mode) an accepted initialisation made tracking follow
//!   the accelerometer (2 Gauss–Newton iterations a frame, 3–4× the true speed) and the
//!   trajectory left the map within 3 s, also at 1/20 of the weight; with the norm form the
//!   first 1.9 s after it were tracked at a Sim(3) ATE of 3.5 cm (BENCHMARKS.md, TRGS-SLAM, "the
//!   IMU initialisation accepted").

use super::view_diversity::ViewDiversityParams;
use crate::raster::Backend;
use crate::{Result, SlamError};
use serde::{Deserialize, Serialize};

/// The paper's ablation switches (all on = the full system).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Ablation {
    /// Gyroscope loss (and gyro-integrated prediction) before IMU initialisation.
    pub gyro_before_init: bool,
    /// Blur and rolling-shutter modelling (off: one sharp raster at mid-readout).
    pub motion_model: bool,
    /// The pixel-wise FPN spline (the scalar intensity spline stays).
    pub pixel_fpn: bool,
    /// The heavier weight of the random past keyframes in mapping.
    pub keyframe_weighting: bool,
    /// The view-diversity opacity reset.
    pub opacity_reset: bool,
    /// Drift correction (relocalisation after a failed mapping).
    pub drift_correction: bool,
}

impl Default for Ablation {
    fn default() -> Self {
        Self {
            gyro_before_init: true,
            motion_model: true,
            pixel_fpn: true,
            keyframe_weighting: true,
            opacity_reset: true,
            drift_correction: true,
        }
    }
}

pub use crate::pi_eat::AblationSwitch;

/// The ablation switches of the paper (each turns one part off).
pub const ABLATION_SWITCHES: [AblationSwitch; 6] = [
    AblationSwitch { name: "no-gyro-before-init", label: "w/o gyroscope before IMU init", set: "ablation.gyro_before_init=false" },
    AblationSwitch { name: "no-motion-model", label: "w/o blur / rolling shutter", set: "ablation.motion_model=false" },
    AblationSwitch { name: "no-pixel-fpn", label: "w/o pixel-wise FPN", set: "ablation.pixel_fpn=false" },
    AblationSwitch { name: "no-keyframe-weighting", label: "w/o keyframe weighting", set: "ablation.keyframe_weighting=false" },
    AblationSwitch { name: "no-opacity-reset", label: "w/o opacity reset", set: "ablation.opacity_reset=false" },
    AblationSwitch { name: "no-drift-correction", label: "w/o drift correction", set: "ablation.drift_correction=false" },
];

/// Input conditioning (§5 of the paper, the official loader).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InputParams {
    /// Block-averaging factor (TRGS: 4 at 640×512); width and height must be divisible by it.
    pub downsample_factor: usize,
    /// Lower percentile of the counts mapped to 0 (from the first live frame).
    pub low_percentile: f64,
    /// Upper percentile mapped to 1.
    pub high_percentile: f64,
    /// Fixed lower threshold, counts (with `threshold_max_counts`, replaces the percentiles).
    pub threshold_min_counts: Option<f64>,
    /// Fixed upper threshold, counts.
    pub threshold_max_counts: Option<f64>,
    /// Widen the percentile range by this fraction on each side (scene temperatures drift).
    pub range_margin: f64,
}

impl Default for InputParams {
    fn default() -> Self {
        Self {
            downsample_factor: 4,
            low_percentile: 0.5,
            high_percentile: 99.5,
            threshold_min_counts: None,
            threshold_max_counts: None,
            range_margin: 0.1,
        }
    }
}

/// The renderer (§2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RendererParams {
    /// Rasters per frame once motion artefacts are modelled.
    pub num_rasters: usize,
    /// Integration interval, s.
    pub integration_window_s: f64,
    /// τ override, s (default: the calibration's).
    pub tau_s: Option<f64>,
    /// Pixel-wise FPN knot interval, s.
    pub fpn_knot_s: f64,
    /// Scalar intensity knot interval, s.
    pub intensity_knot_s: f64,
    /// Adam rate of the FPN control points.
    pub fpn_lr: f64,
    /// Adam rate of the intensity control points.
    pub intensity_lr: f64,
}

impl Default for RendererParams {
    fn default() -> Self {
        Self {
            num_rasters: 5,
            integration_window_s: 36e-3,
            tau_s: None,
            fpn_knot_s: 30.0,
            intensity_knot_s: 5.0,
            fpn_lr: 1e-4,
            intensity_lr: 1e-4,
        }
    }
}

/// Tracking (§3).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrackingParams {
    /// Most Gauss–Newton iterations.
    pub max_iterations: usize,
    /// Converged when the position moved less than this (map units).
    pub convergence_position: f64,
    /// … and the rotation less than this, rad.
    pub convergence_rotation_rad: f64,
    /// Huber threshold of the photometric residual (intensities in [0, 1]).
    pub huber: f64,
    /// Weight λ_g of the gyroscope term in tracking (its form: `imu.loss`).
    pub gyro_weight: f64,
    /// Lost when the mean absolute residual after tracking exceeds this.
    pub lost_residual: f64,
    /// Levenberg–Marquardt damping relative to the diagonal.
    pub damping: f64,
    /// Leave fixed the control points through which a correction would move the previous
    /// tracked frame's pose by more than this share of it (1: every point that shapes the new
    /// frame moves, as in the official code).
    pub previous_pose_leak: f64,
    /// Weight λ of the motion prior ([`super::motion_prior`]) in the units of the mean
    /// photometric cost (0: off, the official behaviour).
    pub prior_weight: f64,
    /// σ_R of the prior: rotation of the frame against the gyroscope-integrated prediction, rad.
    pub prior_rotation_rad: f64,
    /// σ_p of the prior: position against the prediction, as a share of the median depth.
    pub prior_position_depth: f64,
    /// A frame whose tracked position lies further than this × the median depth from the
    /// motion model's prediction is lost and keeps the prediction; with it on, constant
    /// velocity needs two tracked frames after a loss. 0: no gate (the official code has none).
    pub max_jump_depth: f64,
    /// After the IMU initialisation, the accelerometer prediction's start velocity from the
    /// tracked positions this far apart and the accelerometer between them, s (0: the spline's
    /// derivative at the last tracked frame; see `super::prediction`). Off: 0.2 s did not
    /// change the speed-up after the initialisation on the 30 s indoor walk, and though it
    /// removes the derivative's growth between mappings (16 % a frame), the 30 s walks still run
    /// away at their loop closure, one worse and one about the same (0–30 s 2.97 / 1.79 m
    /// against 1.50 / 1.90 m; BENCHMARKS.md, "the loss at 24–28 s").
    pub imu_velocity_baseline_s: f64,
}

impl Default for TrackingParams {
    fn default() -> Self {
        Self {
            max_iterations: 20,
            convergence_position: 1e-4,
            convergence_rotation_rad: 1e-4,
            huber: 0.02,
            gyro_weight: 1e-2,
            lost_residual: 0.15,
            damping: 1e-3,
            previous_pose_leak: 1.0,
            prior_weight: 0.0,
            prior_rotation_rad: 1e-3,
            prior_position_depth: 2e-3,
            max_jump_depth: 0.0,
            imu_velocity_baseline_s: 0.0,
        }
    }
}

/// Keyframe selection (the official `KeyframeConfig`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct KeyframeParams {
    /// A keyframe when the translation since the last one exceeds this × median depth.
    pub translation_max: f64,
    /// Never a keyframe below this × median depth.
    pub translation_min: f64,
    /// Between the two: a keyframe when the IoU of the visible Gaussians drops below this.
    pub iou_threshold: f64,
    /// Keyframes in the mapping window.
    pub window: usize,
}

impl Default for KeyframeParams {
    fn default() -> Self {
        Self { translation_max: 0.07, translation_min: 0.02, iou_threshold: 0.90, window: 6 }
    }
}

/// Mapping (§3) and the Gaussians' learning rates (the official `GaussianConfig`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MappingParams {
    /// Gaussians of the initial plane.
    pub init_gaussians: usize,
    /// Iterations fitting the initial plane.
    pub init_iterations: usize,
    /// Iterations per new keyframe (one keyframe rendered per iteration).
    pub iterations_per_keyframe: usize,
    /// Random past keyframes joining the window.
    pub random_past: usize,
    /// Their loss weight relative to the window's (normalised to a mean of 1).
    pub past_weight: f64,
    /// Factor on the window's control-point step.
    pub window_gradient_factor: f64,
    /// Back-project where the rendered opacity is below this.
    pub back_project_alpha: f64,
    /// At most this many new Gaussians per keyframe (× the fraction of such pixels).
    pub max_new_gaussians: usize,
    /// No new Gaussians when fewer than this fraction of pixels need them.
    pub skip_new_fraction: f64,
    /// New Gaussians' depths are drawn log-uniformly over [m / s, m·s] around the keyframe's
    /// median rendered depth m (1: all at m, the official code). Default 3, a deviation:
    /// with every new Gaussian at m the map's depth of newly seen surfaces only follows the
    /// median of what is already mapped, and mapping cannot move a Gaussian whose parallax
    /// error exceeds its footprint, so the local scale drifts with the scene's depth (measured
    /// on the 320×256 indoor medium walk, sharp mode: the map's median depth fell ×0.6 while
    /// the true one rose ×1.8 through the turn at 7.5–9.5 s, and the estimate slowed to
    /// 0.3× the true speed). Hypotheses over a range let mapping keep those that agree
    /// across views: over the first 10 s of three walks the Sim(3) ATE fell from 19.9 / 16.5
    /// / 64.5 cm (indoor medium / slow / outdoor) to 10.2 / 12.3 / 45.0 cm at s = 3
    /// (BENCHMARKS.md, TRGS-SLAM, "new Gaussians over a range of depths").
    pub new_depth_spread: f64,
    /// Prune Gaussians below this opacity (at every refinement).
    pub prune_opacity: f64,
    /// Split Gaussians whose mean image-plane gradient exceeds this.
    pub grow_grad2d: f64,
    /// Mapping steps between refinements (prune, split, opacity reset).
    pub refine_every: usize,
    /// Adam rates: means, log-scales, rotations, opacity logits, intensities.
    pub means_lr: f64,
    /// See `means_lr`.
    pub scales_lr: f64,
    /// See `means_lr`.
    pub rotations_lr: f64,
    /// See `means_lr`.
    pub opacities_lr: f64,
    /// See `means_lr`.
    pub intensities_lr: f64,
    /// Control-point Adam rate of positions (map units).
    pub position_lr: f64,
    /// Control-point Adam rate of rotations, rad.
    pub rotation_lr: f64,
    /// IMU bias Adam rate.
    pub bias_lr: f64,
    /// Weight of the accelerometer bias loss w·|b_a| (the official `bias_accel_weight`: a pull
    /// towards zero of constant size, which outweighs the accelerometer loss's gradient on the
    /// bias by orders of magnitude, so the bias stays within a few Adam steps of zero).
    /// Measured without it (30 s indoor walk at 320×256, initialisation accepted at 10.1 s,
    /// `imu.loss = squared`): the accelerometer bias ran from 0.08 to 1.34 m/s² while the
    /// trajectory left the map; with it, or with the bias frozen, the trajectory left the map
    /// all the same (the loss form was the cause, see `ImuParams::loss`), the bias bounded.
    pub bias_accel_weight: f64,
    /// Weight of the gyroscope bias loss w·|b_g| (the official `bias_gyro_weight`). Both biases
    /// are held at zero until the IMU initialisation: the official code also steps b_g before it,
    /// but its pull (0.1) outweighs the gyroscope loss's gradient (≤ `gyro_weight`) tenfold, so
    /// b_g stays within Adam steps of zero there. Measured with b_g stepped before the
    /// initialisation and this weight at 1e-3 (medium indoor walk, BENCHMARKS.md, TRGS-SLAM,
    /// "the bias prior"): b_g ran to 0.76 rad/s, 61 of 450 frames lost, no initialisation.
    pub bias_gyro_weight: f64,
    /// Weight of the gyroscope loss in mapping.
    pub gyro_weight: f64,
    /// Weight of the accelerometer loss (after IMU initialisation).
    pub accel_weight: f64,
    /// Relocalisation when the SSIM of the new keyframe after mapping is below this.
    pub relocalisation_ssim: f64,
    /// IMU loss weights are multiplied by this while relocalising.
    pub relocalisation_imu_factor: f64,
}

impl Default for MappingParams {
    fn default() -> Self {
        Self {
            init_gaussians: 10_000,
            init_iterations: 1000,
            iterations_per_keyframe: 200,
            random_past: 4,
            past_weight: 6.0,
            window_gradient_factor: 10.0,
            back_project_alpha: 0.95,
            max_new_gaussians: 5000,
            skip_new_fraction: 0.02,
            new_depth_spread: 3.0,
            prune_opacity: 0.01,
            grow_grad2d: 4e-4,
            refine_every: 2000,
            means_lr: 1.6e-3,
            scales_lr: 5e-3,
            rotations_lr: 1e-3,
            opacities_lr: 5e-2,
            intensities_lr: 2.5e-3,
            position_lr: 1e-3,
            rotation_lr: 1e-4,
            bias_lr: 1e-3,
            bias_accel_weight: 0.1,
            bias_gyro_weight: 0.1,
            gyro_weight: 1e-2,
            accel_weight: 1e-4,
            relocalisation_ssim: 0.92,
            relocalisation_imu_factor: 0.1,
        }
    }
}

/// IMU initialisation (§4).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ImuParams {
    /// Initialise this long after the first frame, s.
    pub init_time_s: f64,
    /// Re-estimate every this many seconds afterwards.
    pub update_period_s: f64,
    /// Mapping iterations after the initialisation (second stage).
    pub second_stage_iterations: usize,
    /// The calibration's noise densities are multiplied by this in the loss.
    pub noise_factor: f64,
    /// IMU samples per equation of the initialisation (see `ImuInitOptions`): the box window's
    /// length, or with `position_windows` the hat window's half-width.
    pub window_samples: usize,
    /// Hat windows over the spline's positions instead of box windows over its accelerations
    /// (`ImuInitOptions::position_windows`). Measured on the medium indoor walk (sharp mode,
    /// 12 s): the tracked trajectory's acceleration error is 20× its signal over 0.1 s, and
    /// every box-window initialisation came out at a scale ≈ 0 and was refused; a unit test
    /// with 1 cm of control-point jitter gives −85 % (box, 0.1 s) against −2 % (hat, 0.75 s).
    pub position_windows: bool,
    /// With `position_windows`: average the hats centred within ± this many samples of each
    /// window's centre (`ImuInitOptions::box_half_samples`; 0: plain hats).
    pub box_samples: usize,
    /// With `position_windows`: samples between window centres (0: half the hat's width).
    pub window_stride_samples: usize,
    /// Which solutions are taken (see [`ImuAcceptance`]).
    pub acceptance: ImuAcceptance,
    /// The IMU loss's form in tracking and mapping (`super::imu_terms`): `squared` normalised
    /// residuals, or the official code's `norm` of the errors in m/s² and rad/s.
    pub loss: super::imu_terms::ImuLossForm,
    /// An initialisation or update is refused when the visual and IMU sides of its equations
    /// share less than this of their variance (`ImuInitialisation::agreement_r2`): noise in the
    /// tracked trajectory biases the scale low by that factor. Measured on the 30 s indoor
    /// walk (BENCHMARKS.md, TRGS-SLAM, "the initialisation's agreement"): 0.60 at the 10 s
    /// initialisation, 0.23 at the 20 s update, whose scale (× 0.49) halved the map.
    pub min_agreement_r2: f64,
    /// Divide the initialisation's scale by its `agreement_r2`: the regression of the IMU side on
    /// the tracked trajectory is attenuated by r² when the error is in the trajectory (the IMU's
    /// hat integrals are far more accurate), the reverse regression is not. On by default with
    /// the accelerometer bias prior (a departure from the official code; BENCHMARKS.md,
    /// TRGS-SLAM, "the bias prior"): the prior removes the bias's freedom to absorb the
    /// attenuation (medium indoor walk: scale 4.94 without the prior, 3.56 with it, 5.50 with it
    /// and this, ≈ 4.9 needed; SE(3) ATE over 15 s 49.0 / 86.7 / 34.0 cm). Without the prior
    /// (before the depth spread) it took the scale from 3.23 to 5.36 but tracking ran at 1.7–2.8×
    /// the true speed for 3 s ("the initialisation's agreement").
    pub debias_scale: bool,
    /// 1σ of the initialisation's zero-mean prior on each axis of the accelerometer bias, m/s²
    /// (`ImuInitOptions::accel_bias_prior_sigma_m_s2`; `inf`: none). As the official code's
    /// (a b_a prior of precision 1e5, σ ≈ 3 mm/s², in its initialisation); see `imu_priors.rs`
    /// and BENCHMARKS.md, TRGS-SLAM, "the bias prior". Measured with `debias_scale` (SE(3) over
    /// the 5 s after the initialisation): medium indoor walk 45.2 → 31.8 cm, gravity 3.46° →
    /// 2.26° off at 10 s (a held-out seed: 1.76° → 1.05°, but 48.5 → 52.6 cm); the outdoor walk
    /// initialises (at 11.7 s, scale 10.7 against a Sim(3) 9.7–11) where every try used to be
    /// refused; the slow walk is refused either way.
    /// Its price where the motion determines the bias (the quickstart orbit from exact poses,
    /// `tests/imu_initialisation.rs`): scale error +0.12 % instead of +0.06 %, gravity 0.03°
    /// instead of 0.003°, b_a 7 % smaller.
    pub accel_bias_prior_sigma_m_s2: f64,
    /// 1σ of the initialisation's zero-mean prior on each axis of the gyroscope bias, rad/s
    /// (`ImuInitOptions::gyro_bias_prior_sigma_rad_s`; `inf`: none, the official behaviour).
    pub gyro_bias_prior_sigma_rad_s: f64,
}

/// Which IMU initialisations the running system takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ImuAcceptance {
    /// Refused unless the white-noise σ of scale, gravity and bias and the condition number are
    /// within `ImuInitOptions`' bounds, and the solution is plausible (scale, bias magnitudes,
    /// gyroscope agreement). These σ, from the IMU noise alone, refused every try on every
    /// tracked walk measured.
    Conditioned,
    /// Only the plausibility test (the official code takes any real root).
    #[default]
    Plausible,
}

impl Default for ImuParams {
    fn default() -> Self {
        Self {
            init_time_s: 10.0,
            update_period_s: 10.0,
            second_stage_iterations: 400,
            noise_factor: 10.0,
            // Hats of 2 s at 400 Hz averaged over ± 0.5 s of centres, one every 0.1 s (see
            // `ImuInitOptions::box_half_samples`).
            window_samples: 800,
            position_windows: true,
            box_samples: 200,
            window_stride_samples: 40,
            acceptance: ImuAcceptance::Plausible,
            loss: super::imu_terms::ImuLossForm::Norm,
            min_agreement_r2: 0.5,
            debias_scale: true,
            accel_bias_prior_sigma_m_s2: 3e-3,
            gyro_bias_prior_sigma_rad_s: f64::INFINITY,
        }
    }
}

/// Warm-ups, in keyframes (the official `WarmupConfig`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WarmupParams {
    /// Before this, the spline is extended by duplicating its last control point.
    pub predict_poses: usize,
    /// Blur and rolling shutter modelled from this keyframe on.
    pub motion_model: usize,
    /// Opacity reset from this keyframe on.
    pub opacity_reset: usize,
    /// Relocalisation from this keyframe on.
    pub relocalisation: usize,
}

impl Default for WarmupParams {
    fn default() -> Self {
        Self { predict_poses: 2, motion_model: 20, opacity_reset: 40, relocalisation: 150 }
    }
}

/// Offline refinement (TRGS-SLAM §5, the official `refine.py` and `run_refine.sh`): after the
/// online run, every frame (not only keyframes) at full resolution, more rasters over a longer
/// integration window, the accelerometer weighted up, gravity learned, biases frozen (no bias
/// loss), and the global opacity reset of 3DGS every `opacity_reset_every` steps.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RefineParams {
    /// Run it (`isotherm slam --system trgs --refine`). Every frame's full-resolution image is
    /// kept in memory for it (4 bytes per pixel per frame).
    pub enabled: bool,
    /// Steps, one frame each (official: 15 000 steps of 10 frames, on a GPU).
    pub iterations: usize,
    /// Rasters per render (official: 15).
    pub num_rasters: usize,
    /// Integration window, s (official: 40 ms).
    pub integration_window_s: f64,
    /// Accelerometer weight (official: 1e-2).
    pub accel_weight: f64,
    /// Adam rate of the gravity direction, rad (official `gravity_dir_lr`).
    pub gravity_lr: f64,
    /// Opacities clamped to at most 0.01 every this many steps (3DGS: 3000).
    pub opacity_reset_every: usize,
    /// The Gaussians' and control points' Adam rates are multiplied by this (the official
    /// refinement decays the means' rate to 1e-3 of its start; its optimisers continue from the
    /// online run's state, whereas here they start afresh, whose first steps are full-size).
    pub lr_factor: f64,
}

impl Default for RefineParams {
    fn default() -> Self {
        Self {
            enabled: false,
            iterations: 1000,
            num_rasters: 15,
            integration_window_s: 40e-3,
            accel_weight: 1e-2,
            gravity_lr: 1e-4,
            opacity_reset_every: 3000,
            lr_factor: 0.1,
        }
    }
}

/// What is written besides the trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OutputParams {
    /// Render the restored (sharp, FPN-free) image at every n-th frame (0: none).
    pub render_every: usize,
}

impl Default for OutputParams {
    fn default() -> Self {
        Self { render_every: 15 }
    }
}

/// The whole configuration (every key optional).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct TrgsConfig {
    /// Seed of the random choices (initial pixels, past keyframes, new Gaussians).
    pub seed: u64,
    /// Process only the first n frames (0: all).
    pub max_frames: usize,
    /// The rasterizer backend.
    pub backend: Backend,
    /// Input conditioning.
    pub input: InputParams,
    /// Renderer.
    pub renderer: RendererParams,
    /// Tracking.
    pub tracking: TrackingParams,
    /// Keyframes.
    pub keyframes: KeyframeParams,
    /// Mapping.
    pub mapping: MappingParams,
    /// IMU.
    pub imu: ImuParams,
    /// Warm-ups.
    pub warmup: WarmupParams,
    /// The view-diversity opacity reset.
    pub view_diversity: ViewDiversityParams,
    /// Ablation switches.
    pub ablation: Ablation,
    /// Offline refinement.
    pub refine: RefineParams,
    /// Outputs.
    pub output: OutputParams,
}

fn check(ok: bool, key: &str, message: &str) -> std::result::Result<(), String> {
    if ok {
        Ok(())
    } else {
        Err(format!("{key}: {message}"))
    }
}

impl TrgsConfig {
    /// Parses and validates a TOML text (`path` names it in errors).
    pub fn from_toml(path: &std::path::Path, text: &str) -> Result<Self> {
        let config: Self = toml::from_str(text).map_err(|e| {
            let line = isotherm_sequence::toml_text::error_line(text, &e);
            SlamError::Format {
                path: path.to_path_buf(),
                message: format!("{}{}", line.map(|l| format!("line {l}: ")).unwrap_or_default(), e.message()),
            }
        })?;
        config.validate().map_err(|message| SlamError::Format { path: path.to_path_buf(), message })?;
        Ok(config)
    }

    /// Range checks.
    pub fn validate(&self) -> std::result::Result<(), String> {
        let (i, r, t, k, m, u) = (&self.input, &self.renderer, &self.tracking, &self.keyframes, &self.mapping, &self.imu);
        check(i.downsample_factor >= 1, "input.downsample_factor", "must be >= 1")?;
        check(
            0.0 <= i.low_percentile && i.low_percentile < i.high_percentile && i.high_percentile <= 100.0,
            "input.low_percentile",
            "need 0 <= low < high <= 100",
        )?;
        check(i.range_margin >= 0.0 && i.range_margin.is_finite(), "input.range_margin", "must be >= 0")?;
        match (i.threshold_min_counts, i.threshold_max_counts) {
            (Some(a), Some(b)) => {
                check(a < b && a.is_finite() && b.is_finite(), "input.threshold_min_counts", "must be below threshold_max_counts")?
            }
            (None, None) => {}
            _ => return Err("input.threshold_min_counts: give both thresholds or neither".into()),
        }
        check(r.num_rasters >= 1, "renderer.num_rasters", "must be >= 1")?;
        check(r.integration_window_s > 0.0 && r.integration_window_s.is_finite(), "renderer.integration_window_s", "must be > 0")?;
        check(r.tau_s.is_none_or(|v| v > 0.0 && v.is_finite()), "renderer.tau_s", "must be > 0")?;
        check(r.fpn_knot_s > 0.0 && r.intensity_knot_s > 0.0, "renderer.fpn_knot_s", "knot intervals must be > 0")?;
        check(t.max_iterations >= 1, "tracking.max_iterations", "must be >= 1")?;
        check(t.max_jump_depth >= 0.0 && t.max_jump_depth.is_finite(), "tracking.max_jump_depth", "must be >= 0")?;
        check(
            t.imu_velocity_baseline_s >= 0.0 && t.imu_velocity_baseline_s.is_finite(),
            "tracking.imu_velocity_baseline_s",
            "must be >= 0",
        )?;
        let v = &self.view_diversity;
        check(v.log_condition_threshold > 0.0, "view_diversity.log_condition_threshold", "must be > 0")?;
        check(v.reset_opacity > 0.0 && v.reset_opacity < 1.0, "view_diversity.reset_opacity", "must be in (0, 1)")?;
        check(t.prior_weight >= 0.0 && t.prior_weight.is_finite(), "tracking.prior_weight", "must be >= 0")?;
        check(t.prior_rotation_rad > 0.0 && t.prior_rotation_rad.is_finite(), "tracking.prior_rotation_rad", "must be > 0")?;
        check(t.prior_position_depth > 0.0 && t.prior_position_depth.is_finite(), "tracking.prior_position_depth", "must be > 0")?;
        check(t.huber > 0.0 && t.lost_residual > 0.0, "tracking.huber", "huber and lost_residual must be > 0")?;
        check(t.damping >= 0.0, "tracking.damping", "must be >= 0")?;
        check(0.0 <= k.translation_min && k.translation_min <= k.translation_max, "keyframes.translation_min", "need 0 <= min <= max")?;
        check((0.0..=1.0).contains(&k.iou_threshold), "keyframes.iou_threshold", "must be in [0, 1]")?;
        check(k.window >= 1, "keyframes.window", "must be >= 1")?;
        check(m.init_gaussians >= 1, "mapping.init_gaussians", "must be >= 1")?;
        check(m.past_weight > 0.0, "mapping.past_weight", "must be > 0")?;
        check((0.0..=1.0).contains(&m.back_project_alpha), "mapping.back_project_alpha", "must be in [0, 1]")?;
        check((1.0..=100.0).contains(&m.new_depth_spread), "mapping.new_depth_spread", "must be in [1, 100]")?;
        check((0.0..1.0).contains(&m.prune_opacity), "mapping.prune_opacity", "must be in [0, 1)")?;
        check(m.refine_every >= 1, "mapping.refine_every", "must be >= 1")?;
        check(m.bias_lr >= 0.0 && m.bias_lr.is_finite(), "mapping.bias_lr", "must be >= 0")?;
        check(m.bias_accel_weight >= 0.0 && m.bias_gyro_weight >= 0.0, "mapping.bias_accel_weight", "bias loss weights must be >= 0")?;
        check((0.0..=1.0).contains(&m.relocalisation_ssim), "mapping.relocalisation_ssim", "must be in [0, 1]")?;
        check(u.init_time_s > 0.0 && u.update_period_s > 0.0, "imu.init_time_s", "init_time_s and update_period_s must be > 0")?;
        check(u.noise_factor > 0.0, "imu.noise_factor", "must be > 0")?;
        check(u.window_samples >= 1, "imu.window_samples", "must be >= 1")?;
        check((0.0..=1.0).contains(&u.min_agreement_r2), "imu.min_agreement_r2", "must be in [0, 1]")?;
        check(!u.debias_scale || u.min_agreement_r2 > 0.0, "imu.debias_scale", "needs imu.min_agreement_r2 > 0 (it divides by r²)")?;
        check(u.accel_bias_prior_sigma_m_s2 > 0.0, "imu.accel_bias_prior_sigma_m_s2", "must be > 0 (inf: no prior)")?;
        check(u.gyro_bias_prior_sigma_rad_s > 0.0, "imu.gyro_bias_prior_sigma_rad_s", "must be > 0 (inf: no prior)")?;
        let f = &self.refine;
        check(f.num_rasters >= 1, "refine.num_rasters", "must be >= 1")?;
        check(f.integration_window_s > 0.0 && f.integration_window_s.is_finite(), "refine.integration_window_s", "must be > 0")?;
        check(f.opacity_reset_every >= 1, "refine.opacity_reset_every", "must be >= 1")?;
        check(f.lr_factor > 0.0 && f.lr_factor.is_finite(), "refine.lr_factor", "must be > 0")?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_ablation_switch_changes_exactly_one_flag() {
        let full = Ablation::default();
        for switch in ABLATION_SWITCHES {
            let (key, value) = switch.set.split_once('=').unwrap();
            let field = key.strip_prefix("ablation.").unwrap();
            let config = TrgsConfig::from_toml(std::path::Path::new("t.toml"), &format!("[ablation]\n{field} = {value}\n")).unwrap();
            let a = config.ablation;
            let changed = [
                a.gyro_before_init != full.gyro_before_init,
                a.motion_model != full.motion_model,
                a.pixel_fpn != full.pixel_fpn,
                a.keyframe_weighting != full.keyframe_weighting,
                a.opacity_reset != full.opacity_reset,
                a.drift_correction != full.drift_correction,
            ];
            assert_eq!(changed.iter().filter(|c| **c).count(), 1, "{}", switch.name);
        }
    }

    #[test]
    fn bad_values_name_their_key_and_unknown_keys_their_line() {
        let p = std::path::Path::new("c.toml");
        let e = TrgsConfig::from_toml(p, "[keyframes]\nwindow = 0\n").unwrap_err().to_string();
        assert!(e.contains("keyframes.window") && e.contains("c.toml"), "{e}");
        let e = TrgsConfig::from_toml(p, "seed = 1\n[mapping]\nbogus = 2\n").unwrap_err().to_string();
        assert!(e.contains("line 3") && e.contains("bogus"), "{e}");
        let e = TrgsConfig::from_toml(p, "[input]\nthreshold_min_counts = 5.0\n").unwrap_err().to_string();
        assert!(e.contains("both thresholds"), "{e}");
    }
}
