//! Ground truth at any estimate timestamp — no timestamp association.
//!
//! An isotherm sequence stores the fully resolved scenario in its manifest, so the exact
//! continuous-time trajectory can be re-created and evaluated at each estimate timestamp
//! (camera clock `t_cam`; trajectory time `t = t_cam + timeshift`, the true shift of the data:
//! the manifest's, which includes an unmodelled offset the calibration does not report, else
//! the calibration's `timeshift_cam_imu`). The re-created
//! trajectory is checked against `groundtruth/cam0.tum` (to 1e-6 m / 1e-6 rad) before it is
//! trusted. Where it cannot be re-created (a TUM-driven trajectory, a recording from another
//! tool, a generator that changed), the pose is interpolated on SE(3) — linear in translation,
//! slerp in rotation — from the densest stored ground truth: the IMU-rate body states when
//! present, else the frame-rate `cam0.tum`. The interpolation error of a segment of length h
//! is at most h²/8·max‖p̈‖ (and likewise for rotation); we estimate it from second
//! differences of the samples, double it, and report it with every score.

use crate::error::{HarnessError, Result};
use isotherm_sequence::{Pose, Sequence, StampedPose};
use isotherm_sim::scenario::Scenario;
use isotherm_sim::trajectory::Trajectory;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// How the ground truth is evaluated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GroundTruthSource {
    /// The continuous trajectory re-created from the manifest (exact).
    Exact,
    /// SE(3) interpolation of the IMU-rate body states.
    InterpolatedBody,
    /// SE(3) interpolation of a TUM file (`groundtruth/cam0.tum` or a reference file).
    InterpolatedTum,
}

/// What a score says about its ground truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GroundTruthInfo {
    /// Where the poses come from.
    pub source: GroundTruthSource,
    /// Bound on the position error of the ground truth itself, m (0 when exact).
    pub error_bound_m: f64,
    /// Bound on its rotation error, degrees.
    pub error_bound_deg: f64,
    /// Why the exact trajectory was not used, when it was not.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
}

/// Ground truth that can be evaluated at any timestamp inside its domain.
pub struct GroundTruth {
    exact: Option<(Trajectory, f64)>,
    samples: Vec<StampedPose>,
    /// First and last valid timestamps, ns.
    pub domain_ns: [i64; 2],
    /// Frame timestamps of the sequence (for coverage), ns; empty for a bare reference file.
    pub frame_timestamps_ns: Vec<i64>,
    /// Whether each frame counts for coverage (frames frozen by a shutter correction do not).
    pub counted_frames: Vec<bool>,
    /// Description stored with every score.
    pub info: GroundTruthInfo,
}

const EXACT_CHECK_M: f64 = 1e-6;

impl GroundTruth {
    /// The ground truth of a sequence directory.
    pub fn from_sequence(sequence: &Sequence) -> Result<Self> {
        let frames: Vec<i64> = sequence.frames.iter().map(|f| f.timestamp_ns).collect();
        let counted: Vec<bool> = sequence.frames.iter().map(|f| !f.nuc).collect();
        let (Some(&first), Some(&last)) = (frames.first(), frames.last()) else {
            return Err(HarnessError::GroundTruth { dir: sequence.dir.clone(), message: "the sequence has no frames".into() });
        };
        let half_period_ns = if frames.len() > 1 { (last - first) / (2 * (frames.len() as i64 - 1)) } else { 0 };
        let domain_ns = [first - half_period_ns, last + half_period_ns];
        let cam_tum = &sequence.groundtruth_cam0;
        if cam_tum.len() < 2 {
            return Err(HarnessError::GroundTruth {
                dir: sequence.dir.clone(),
                message: "groundtruth/cam0.tum is missing or too short".into(),
            });
        }
        let note = match exact_trajectory(sequence) {
            Ok(exact) => {
                let info = GroundTruthInfo { source: GroundTruthSource::Exact, error_bound_m: 0.0, error_bound_deg: 0.0, note: None };
                return Ok(Self {
                    exact: Some(exact),
                    samples: Vec::new(),
                    domain_ns,
                    frame_timestamps_ns: frames,
                    counted_frames: counted,
                    info,
                });
            }
            Err(why) => why,
        };
        let timeshift_s = true_timeshift_s(sequence);
        let (samples, source) = if sequence.groundtruth_body.len() >= 2 {
            let body_from_camera = sequence.calibration.cam0.camera_from_imu().inverse();
            let shift_ns = isotherm_sequence::seconds_to_ns(timeshift_s);
            let samples = sequence
                .groundtruth_body
                .iter()
                .map(|b| StampedPose { timestamp_ns: b.timestamp_ns - shift_ns, pose: b.world_from_body * body_from_camera })
                .collect();
            (samples, GroundTruthSource::InterpolatedBody)
        } else {
            (cam_tum.clone(), GroundTruthSource::InterpolatedTum)
        };
        let mut gt = Self::interpolated(samples, source, Some(note))?;
        gt.domain_ns = [domain_ns[0].max(gt.domain_ns[0]), domain_ns[1].min(gt.domain_ns[1])];
        gt.frame_timestamps_ns = frames;
        gt.counted_frames = counted;
        Ok(gt)
    }

    /// Ground truth interpolated from a reference TUM file (no sequence).
    pub fn from_reference(poses: Vec<StampedPose>, path: &Path) -> Result<Self> {
        if poses.len() < 2 {
            return Err(HarnessError::estimate(path, None, "a reference needs at least 2 poses"));
        }
        Self::interpolated(poses, GroundTruthSource::InterpolatedTum, None)
    }

    fn interpolated(samples: Vec<StampedPose>, source: GroundTruthSource, note: Option<String>) -> Result<Self> {
        let (error_bound_m, error_bound_deg) = interpolation_bound(&samples);
        let domain_ns = [samples[0].timestamp_ns, samples[samples.len() - 1].timestamp_ns];
        let info = GroundTruthInfo { source, error_bound_m, error_bound_deg, note };
        Ok(Self { exact: None, samples, domain_ns, frame_timestamps_ns: Vec::new(), counted_frames: Vec::new(), info })
    }

    /// world_from_camera at a camera-clock timestamp, or `None` outside the domain.
    pub fn pose_at(&self, timestamp_ns: i64) -> Option<Pose> {
        if timestamp_ns < self.domain_ns[0] || timestamp_ns > self.domain_ns[1] {
            return None;
        }
        if let Some((trajectory, timeshift_s)) = &self.exact {
            return Some(trajectory.pose(timestamp_ns as f64 * 1e-9 + timeshift_s));
        }
        let s = &self.samples;
        let upper = s.partition_point(|p| p.timestamp_ns < timestamp_ns).min(s.len() - 1).max(1);
        let (a, b) = (&s[upper - 1], &s[upper]);
        let span = (b.timestamp_ns - a.timestamp_ns) as f64;
        let u = if span > 0.0 { (timestamp_ns - a.timestamp_ns) as f64 / span } else { 0.0 };
        let translation = a.pose.translation.vector.lerp(&b.pose.translation.vector, u);
        let rotation = a.pose.rotation.try_slerp(&b.pose.rotation, u, 1e-12).unwrap_or(a.pose.rotation);
        Some(Pose::from_parts(translation.into(), rotation))
    }
}

/// The scenario a sequence's manifest records, if it has one that parses.
fn manifest_scenario(sequence: &Sequence) -> std::result::Result<Scenario, String> {
    let manifest = sequence.manifest.as_ref().ok_or("no manifest.toml (not written by isotherm)")?;
    toml::Value::Table(manifest.scenario.clone()).try_into().map_err(|e| format!("manifest scenario does not parse: {e}"))
}

/// The camera–IMU shift of the data (t_imu = t_cam + shift): the simulated one where the
/// manifest says (it includes `imu.unmodelled_timeshift_s`), else the calibration's.
fn true_timeshift_s(sequence: &Sequence) -> f64 {
    manifest_scenario(sequence).map_or(sequence.calibration.cam0.timeshift_cam_imu, |s| s.true_timeshift_s())
}

/// Re-creates the continuous trajectory from the manifest and checks it against cam0.tum.
fn exact_trajectory(sequence: &Sequence) -> std::result::Result<(Trajectory, f64), String> {
    let scenario = manifest_scenario(sequence)?;
    if scenario.trajectory.tum.is_some() {
        return Err("the trajectory was driven by a TUM file, which the manifest does not embed".into());
    }
    let trajectory = Trajectory::new(&scenario.trajectory, scenario.seed, None).map_err(|e| e.to_string())?;
    let timeshift_s = scenario.true_timeshift_s();
    for stored in &sequence.groundtruth_cam0 {
        let pose = trajectory.pose(stored.timestamp_ns as f64 * 1e-9 + timeshift_s);
        let dp = (pose.translation.vector - stored.pose.translation.vector).norm();
        let dr = pose.rotation.angle_to(&stored.pose.rotation);
        if !(dp < EXACT_CHECK_M && dr < EXACT_CHECK_M) {
            return Err(format!(
                "the manifest's trajectory does not reproduce groundtruth/cam0.tum at t = {} s ({dp:.2e} m, {dr:.2e} rad): generator changed?",
                isotherm_sequence::records::format_seconds(stored.timestamp_ns)
            ));
        }
    }
    Ok((trajectory, timeshift_s))
}

/// Estimated worst-case error of linear/slerp interpolation: max second difference / 8, doubled.
fn interpolation_bound(samples: &[StampedPose]) -> (f64, f64) {
    let (mut worst_m, mut worst_rad) = (0.0_f64, 0.0_f64);
    for w in samples.windows(3) {
        let [a, b, c] = [&w[0], &w[1], &w[2]];
        let h1 = (b.timestamp_ns - a.timestamp_ns) as f64;
        let h2 = (c.timestamp_ns - b.timestamp_ns) as f64;
        if !(h1 > 0.0 && h2 > 0.0) {
            continue;
        }
        let h = h1.max(h2);
        let v1 = (b.pose.translation.vector - a.pose.translation.vector) / h1;
        let v2 = (c.pose.translation.vector - b.pose.translation.vector) / h2;
        let accel = (v2 - v1).norm() / (0.5 * (h1 + h2));
        worst_m = worst_m.max(accel * h * h / 8.0);
        let w1 = (a.pose.rotation.inverse() * b.pose.rotation).scaled_axis() / h1;
        let w2 = (b.pose.rotation.inverse() * c.pose.rotation).scaled_axis() / h2;
        let alpha = (w2 - w1).norm() / (0.5 * (h1 + h2));
        worst_rad = worst_rad.max(alpha * h * h / 8.0);
    }
    (2.0 * worst_m, 2.0 * worst_rad.to_degrees())
}
