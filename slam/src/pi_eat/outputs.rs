//! What a PI-EAT-SLAM run produces besides the common [`SlamOutput`]: the per-frame
//! tracking log (`frames.csv`), the component times of the paper's §V.E (`timing.json`) and
//! the learned values of the rendering modules.

use super::tracking::TrackTiming;
use crate::mapping::rendering_modules::RenderingModules;
use crate::system::SlamOutput;
use isotherm_sequence::FrameRecord;
use serde::Serialize;

/// Per-frame tracking record.
#[derive(Debug, Clone, Serialize)]
pub struct FrameLog {
    /// Frame index.
    pub frame: usize,
    /// Timestamp, ns.
    pub timestamp_ns: i64,
    /// GE-KLT inliers (or high-gradient pixels for photometric tracking).
    pub inliers: usize,
    /// Eq. 11 at the last round.
    pub ge_klt_loss: f64,
    /// Depth residuals in the last solve.
    pub depth_residuals: usize,
    /// Lost (after re-localisation).
    pub lost: bool,
    /// Re-localised from a keyframe.
    pub relocalised: bool,
    /// How far the first solve (from the prediction) moved the pose, m.
    pub first_jump_m: f64,
    /// … and rotated it, degrees.
    pub first_jump_deg: f64,
    /// GE-KLT inliers of the first solve.
    pub first_inliers: usize,
    /// The time since the last tracked frame in frame periods when it was a gap (NUC freeze,
    /// dropped or lost frames; `pi_eat::gaps`), else 0.
    pub gap_frames: f64,
    /// Canny edge pixels of the observed image.
    pub edges: usize,
    /// The median L1 Sobel magnitude of the observed image (`ge_klt`'s noise gauge).
    pub median_gradient: f64,
    /// Canny's high threshold on the observed image (raised above its noise where
    /// `ge_klt.noise_factor` > 0).
    pub canny_high: f64,
    /// λ_min / λ_max of the observed depth's mean n nᵀ (`observability::depth_conditioning`).
    pub depth_conditioning: f64,
    /// Share of the previous frame's edges found again under the estimated motion, within
    /// `evidence.repeat_tolerance_px` (1 px by default; `observability::repeats`; NaN on the
    /// first frame).
    pub edge_repeatability: f64,
    /// The tracked pose's largest position standard deviation, m
    /// ([`super::observability::pose_sigma`]; infinite when nothing was solved, NaN for the
    /// photometric tracking of the ablation).
    pub translation_sigma_m: f64,
    /// … and rotation standard deviation, degrees.
    pub rotation_sigma_deg: f64,
    /// Image motion of one σ along the weakest direction that the frame's evidence (depth,
    /// repeated edges away from the sensor's defects) determines, px ([`super::evidence`];
    /// NaN where not computed: the first frame, a lost one, the check off).
    pub evidence_sigma_px: f64,
    /// Edge residuals counted as evidence.
    pub evidence_edges: usize,
    /// Lost because the evidence leaves a direction free (`evidence.max_sigma_px`).
    pub unobservable: bool,
    /// Time of tracking's stages (every attempt).
    pub track_timing: TrackTiming,
    /// Became a keyframe.
    pub keyframe: bool,
    /// Gaussians in the map.
    pub gaussians: usize,
}

impl FrameLog {
    /// The log of a frame before it is tracked.
    pub fn new(record: &FrameRecord, gaussians: usize) -> Self {
        Self {
            frame: record.index,
            timestamp_ns: record.timestamp_ns,
            inliers: 0,
            ge_klt_loss: 0.0,
            depth_residuals: 0,
            lost: false,
            relocalised: false,
            first_jump_m: 0.0,
            first_jump_deg: 0.0,
            gap_frames: 0.0,
            edges: 0,
            median_gradient: 0.0,
            canny_high: 0.0,
            depth_conditioning: 0.0,
            edge_repeatability: f64::NAN,
            translation_sigma_m: f64::INFINITY,
            rotation_sigma_deg: f64::INFINITY,
            evidence_sigma_px: f64::NAN,
            evidence_edges: 0,
            unobservable: false,
            first_inliers: 0,
            track_timing: TrackTiming::default(),
            keyframe: false,
            gaussians,
        }
    }
}

/// Component times (ms per processed frame) as in the paper's §V.E.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Timing {
    /// Frames tracked.
    pub frames: usize,
    /// Wall time of the run, s.
    pub wall_s: f64,
    /// Frames per second (frames / wall time).
    pub fps: f64,
    /// Loading and undistortion, ms per frame.
    pub load_ms: f64,
    /// S-B rescaling + CLAHE + bilateral, ms per frame.
    pub preprocessing_ms: f64,
    /// Tracking (renders, GE-KLT, pose solve), ms per frame.
    pub tracking_ms: f64,
    /// Of tracking (GE-KLT; re-localisation included): rendering, ms per frame …
    pub tracking_render_ms: f64,
    /// … Canny, normals and pyramids of the renders …
    pub tracking_features_ms: f64,
    /// … KLT and Eqs. 6–9 …
    pub tracking_matching_ms: f64,
    /// … and the pose solve.
    pub tracking_solve_ms: f64,
    /// Keyframe decisions, densification, window, pruning, ms per frame.
    pub keyframing_ms: f64,
    /// Mapper thread busy time, ms per frame (runs alongside tracking).
    pub mapping_ms: f64,
    /// Of mapping, the edge-aware smoothness loss, ms per frame.
    pub smoothing_ms: f64,
    /// Waiting for the mapper at keyframes, ms per frame.
    pub mapping_wait_ms: f64,
    /// Peak resident memory, MiB (Linux VmHWM; 0 elsewhere).
    pub peak_memory_mib: f64,
}

/// Everything a run produces.
#[derive(Debug, Clone)]
pub struct PiEatOutput {
    /// Trajectory, keyframes, map, renders.
    pub common: SlamOutput,
    /// Per-frame log.
    pub frames: Vec<FrameLog>,
    /// Timing.
    pub timing: Timing,
    /// The learned values of the rendering modules (zero where a module is off).
    pub rendering_modules: RenderingModules,
}
