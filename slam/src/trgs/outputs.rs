//! What a TRGS-SLAM run produces besides the common [`SlamOutput`]: the per-frame log
//! (`frames.csv`), the stage times (`timing.json`), the IMU estimates (`imu.json`: biases,
//! scale, gravity, every initialisation and update) and the final pixel-wise FPN.

use crate::frontend::imgproc::Image;
use crate::system::SlamOutput;
use serde::Serialize;

/// Per-frame record.
#[derive(Debug, Clone, Serialize, Default)]
pub struct TrgsFrameLog {
    /// Frame index.
    pub frame: usize,
    /// Mid-readout timestamp, ns.
    pub timestamp_ns: i64,
    /// Gauss–Newton steps.
    pub iterations: usize,
    /// Converged by the thresholds.
    pub converged: bool,
    /// Mean absolute photometric residual after tracking.
    pub residual: f64,
    /// Fraction of pixels the map covers.
    pub covered: f64,
    /// Residual above `tracking.lost_residual` (reported, not dropped).
    pub lost: bool,
    /// Became a keyframe.
    pub keyframe: bool,
    /// Its mapping was reverted by the drift correction.
    pub relocalised: bool,
    /// Blur and rolling shutter modelled.
    pub motion_model: bool,
    /// The IMU is initialised (metric scale).
    pub imu_initialised: bool,
    /// Gaussians in the map.
    pub gaussians: usize,
    /// Median rendered depth of the frame's sharp render (map units: metres after the IMU
    /// initialisation); the last positive one when this render covers nothing, 0 for a lost
    /// frame (not rendered for the keyframe rule).
    pub median_depth: f64,
    /// Tracking time, ms.
    pub tracking_ms: f64,
    /// Mapping time (0 unless a keyframe), ms.
    pub mapping_ms: f64,
}

/// One IMU initialisation or update.
#[derive(Debug, Clone, Serialize)]
pub struct ImuEstimate {
    /// When, ns.
    pub timestamp_ns: i64,
    /// Metres per map unit found (1 at an update of a metric map).
    pub scale: f64,
    /// Gravity direction in the map before the alignment (unit).
    pub gravity_direction: [f64; 3],
    /// Gyroscope bias, rad/s.
    pub gyro_bias_rad_s: [f64; 3],
    /// Accelerometer bias, m/s².
    pub accel_bias_m_s2: [f64; 3],
    /// IMU samples used.
    pub samples: usize,
    /// The share of variance the trajectory and the accelerometer have in common
    /// (`ImuInitialisation::agreement_r2`).
    pub agreement_r2: f64,
    /// Time of the estimate, ms.
    pub duration_ms: f64,
}

/// The IMU estimates of a run.
#[derive(Debug, Clone, Serialize, Default)]
pub struct ImuEstimates {
    /// The IMU was initialised.
    pub initialised: bool,
    /// Product of every estimate's scale: metres per unit of the initial map.
    pub total_scale: f64,
    /// Final biases: gyroscope, rad/s.
    pub gyro_bias_rad_s: [f64; 3],
    /// … accelerometer, m/s².
    pub accel_bias_m_s2: [f64; 3],
    /// Attempts refused as degenerate motion (reason each).
    pub refused: Vec<String>,
    /// Every initialisation and update.
    pub estimates: Vec<ImuEstimate>,
}

/// Stage times (medians over frames / keyframes), ms unless named otherwise.
#[derive(Debug, Clone, Serialize, Default)]
pub struct TrgsTiming {
    /// Frames observed.
    pub frames: usize,
    /// Keyframes.
    pub keyframes: usize,
    /// Map initialisation, ms.
    pub init_ms: f64,
    /// Median tracking per frame.
    pub tracking_ms: f64,
    /// Mean Gauss–Newton steps per frame.
    pub tracking_iterations: f64,
    /// Median of one microbolometer render (forward) in tracking.
    pub render_ms: f64,
    /// Median mapping per keyframe.
    pub mapping_ms_per_keyframe: f64,
    /// Total of the IMU initialisations and updates (with their second-stage mapping).
    pub imu_init_ms: f64,
    /// Whole run, s.
    pub total_s: f64,
    /// Frames per second over the whole run.
    pub fps: f64,
    /// Peak resident memory, MiB.
    pub peak_memory_mib: f64,
    /// Mapping steps whose loss or gradients were not finite, skipped (their trajectory part
    /// alone where only the control points' gradients were).
    pub nonfinite_mapping_steps: usize,
}

/// Everything a run returns.
#[derive(Debug, Clone)]
pub struct TrgsOutput {
    /// Trajectory, keyframes, map, restored renders.
    pub common: SlamOutput,
    /// Per-frame log.
    pub frames: Vec<TrgsFrameLog>,
    /// Every frame's pose as tracking left it (before later mapping moved the spline; in the
    /// final world frame): `trajectory` minus `tracked` is what mapping changed afterwards.
    pub tracked: Vec<isotherm_sequence::StampedPose>,
    /// Stage times.
    pub timing: TrgsTiming,
    /// IMU estimates.
    pub imu: ImuEstimates,
    /// The pixel-wise FPN at the last frame (working grid, scaled-count units).
    pub fpn: Image<f32>,
    /// With refinement: the restored images of the online map (before refinement).
    pub renders_online: Vec<crate::system::FrameRender>,
    /// With refinement: the online trajectory (before refinement).
    pub trajectory_online: Vec<isotherm_sequence::StampedPose>,
    /// With refinement: how it went.
    pub refinement: Option<RefinementReport>,
}

/// What the offline refinement did.
#[derive(Debug, Clone, Copy, Serialize, Default, PartialEq)]
pub struct RefinementReport {
    /// Frames optimised.
    pub frames: usize,
    /// Steps.
    pub iterations: usize,
    /// L1 loss of the last step.
    pub final_loss: f64,
    /// Wall time, s.
    pub duration_s: f64,
}

/// Median of a list (0 when empty).
pub fn median(values: &[f64]) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    let mut v = values.to_vec();
    v.sort_unstable_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}
