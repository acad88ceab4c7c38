//! Time gaps: frames frozen by a shutter correction (NUC) or dropped by the driver never reach
//! the tracker, so the next frame can be many frame periods after the last tracked one.
//!
//! - **Gap prediction.** The gap is `Δt / period`, period the median interval of the tracked
//!   frames so far (the nominal rate when there are too few). Across a gap (ratio above
//!   [`GAP_RATIO`]) the last tracked pose is moved at the constant body velocity of the newest
//!   tracked frames (averaged over up to [`VELOCITY_SPAN`] frames, so one under-corrected
//!   solve does not dominate it) for the whole gap: world_from_camera ← W_b·(Exp(ω·Δt), v·Δt)
//!   with (ω, v) = (Log(R_ab)/Δt_ab, t_ab/Δt_ab) of W_a⁻¹·W_b. Between consecutive frames the
//!   system keeps its own motion model (the previous pose by default).
//! - **Jump allowance.** A solve may move the pose further from its start across a gap: the
//!   allowance is scaled by the gap ratio (the prediction's error grows with the time
//!   extrapolated).
//! - **Search.** When the solve from the prediction is rejected, tracking restarts from
//!   [`hypotheses`] around the prediction, coarse to fine: ±r along each camera axis and ±r°
//!   about the two image axes, then the same at r/2 around the best so far (scored by the
//!   tracker's edge inliers, depth residuals breaking ties), before falling back to the
//!   previous pose and the newest keyframes (see `relocalisation.rs`).

use isotherm_sequence::{Pose, StampedPose};
use nalgebra::{Translation3, UnitQuaternion, Vector3};

/// Intervals above this many periods are gaps.
pub const GAP_RATIO: f64 = 1.5;
/// Frames the velocity before a gap is averaged over.
pub const VELOCITY_SPAN: usize = 5;
/// Tracked frames the period is the median interval of.
pub const HISTORY: usize = 32;
/// The search radius is this fraction of the motion predicted across the gap (at least the
/// jump allowance of one frame).
pub const SEARCH_FRACTION: f64 = 0.3;
/// The jump allowance grows with the gap up to this factor.
pub const MAX_JUMP_SCALE: f64 = 20.0;

/// A tracked frame the velocity may be taken from: its world_from_camera and whether it was
/// lost.
#[derive(Debug, Clone, Copy)]
pub struct TrackedFrame {
    /// Time and world_from_camera.
    pub pose: StampedPose,
    /// Tracking failed (the pose is a hold, not a measurement).
    pub lost: bool,
}

/// How far the next frame is from the last tracked one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gap {
    /// Interval, s.
    pub interval_s: f64,
    /// Interval in frame periods.
    pub ratio: f64,
}

impl Gap {
    /// The gap before a frame at `timestamp_ns` since the newest frame tracked (not lost): a
    /// run of lost frames is a gap too.
    pub fn before(history: &[TrackedFrame], timestamp_ns: i64, nominal_period_s: f64) -> Option<Self> {
        let last = history.iter().rev().find(|f| !f.lost)?;
        let interval_s = (timestamp_ns - last.pose.timestamp_ns) as f64 * 1e-9;
        let mut intervals: Vec<f64> = history.windows(2).map(|w| (w[1].pose.timestamp_ns - w[0].pose.timestamp_ns) as f64 * 1e-9).collect();
        intervals.sort_unstable_by(f64::total_cmp);
        let period_s = match intervals.len() {
            0..=2 => nominal_period_s,
            n => intervals[n / 2],
        };
        (period_s > 0.0 && interval_s > 0.0).then(|| Self { interval_s, ratio: interval_s / period_s })
    }

    /// Whether it is a gap (not the next frame).
    pub fn is_gap(&self) -> bool {
        self.ratio > GAP_RATIO
    }
}

/// camera_from_world at `timestamp_ns`: the newest tracked (not lost) pose moved at the recent
/// constant body velocity until then; None when fewer than two consecutive frames were tracked.
pub fn predict_across(history: &[TrackedFrame], timestamp_ns: i64) -> Option<Pose> {
    let newest = history.iter().rposition(|f| !f.lost)?;
    let b = history[newest];
    let span = history[..newest].iter().rev().take(VELOCITY_SPAN).take_while(|f| !f.lost).count();
    if span == 0 {
        return None;
    }
    let a = history[newest - span];
    let dt_s = (b.pose.timestamp_ns - a.pose.timestamp_ns) as f64 * 1e-9;
    if !(dt_s > 0.0) {
        return None;
    }
    let relative = a.pose.pose.inverse() * b.pose.pose;
    let omega = relative.rotation.scaled_axis() / dt_s;
    let velocity = relative.translation.vector / dt_s;
    let elapsed_s = (timestamp_ns - b.pose.timestamp_ns) as f64 * 1e-9;
    let step = Pose::from_parts(Translation3::from(velocity * elapsed_s), UnitQuaternion::from_scaled_axis(omega * elapsed_s));
    Some((b.pose.pose * step).inverse())
}

/// Starts around `center` (camera_from_world): ±`radius_m` along each camera axis and
/// ±`radius_deg` about the camera's x and y axes (the image's vertical and horizontal).
pub fn hypotheses(center: &Pose, radius_m: f64, radius_deg: f64) -> Vec<Pose> {
    let mut out = Vec::with_capacity(10);
    for axis in [Vector3::x(), Vector3::y(), Vector3::z()] {
        for sign in [1.0, -1.0] {
            let shift = Pose::from_parts(Translation3::from(axis * (sign * radius_m)), UnitQuaternion::identity());
            out.push(shift * center);
        }
    }
    for axis in [Vector3::x(), Vector3::y()] {
        for sign in [1.0, -1.0] {
            let turn = UnitQuaternion::from_scaled_axis(axis * (sign * radius_deg.to_radians()));
            out.push(Pose::from_parts(Translation3::identity(), turn) * center);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(t_s: f64, x: f64, yaw: f64, lost: bool) -> TrackedFrame {
        let pose = Pose::from_parts(Translation3::new(x, 0.0, 0.0), UnitQuaternion::from_euler_angles(0.0, 0.0, yaw));
        TrackedFrame { pose: StampedPose { timestamp_ns: (t_s * 1e9).round() as i64, pose }, lost }
    }

    #[test]
    fn a_gap_is_measured_in_median_periods() {
        let history: Vec<TrackedFrame> = (0..6).map(|k| frame(k as f64 / 30.0, 0.0, 0.0, false)).collect();
        // 0.5 s after the last frame: 15 periods of 1/30 s (the nominal 0.1 s is not used).
        let gap = Gap::before(&history, ((5.0 / 30.0 + 0.5) * 1e9) as i64, 0.1).unwrap();
        assert!((gap.ratio - 15.0).abs() < 1e-6 && gap.is_gap(), "{gap:?}");
        // Lost frames do not end a gap.
        let mut lost = history.clone();
        lost.push(frame(6.0 / 30.0, 0.0, 0.0, true));
        let gap = Gap::before(&lost, (7.0 / 30.0 * 1e9) as i64, 0.1).unwrap();
        assert!((gap.ratio - 2.0).abs() < 1e-6 && gap.is_gap(), "{gap:?}");
        let next = Gap::before(&history, (6.0 / 30.0 * 1e9) as i64, 0.1).unwrap();
        assert!((next.ratio - 1.0).abs() < 1e-6 && !next.is_gap());
    }

    #[test]
    fn constant_body_velocity_is_extrapolated_over_the_whole_gap() {
        // 0.6 m/s along x and, separately, 0.3 rad/s of yaw; a 0.5 s gap after frame 5.
        let t_ns = ((5.0 / 30.0 + 0.5) * 1e9) as i64;
        let moving: Vec<TrackedFrame> = (0..6).map(|k| frame(k as f64 / 30.0, 0.6 * k as f64 / 30.0, 0.0, false)).collect();
        let predicted = predict_across(&moving, t_ns).unwrap().inverse();
        assert!((predicted.translation.vector - Vector3::new(0.6 * t_ns as f64 * 1e-9, 0.0, 0.0)).norm() < 1e-6);
        let turning: Vec<TrackedFrame> = (0..6).map(|k| frame(k as f64 / 30.0, 0.0, 0.3 * k as f64 / 30.0, false)).collect();
        let predicted = predict_across(&turning, t_ns).unwrap().inverse();
        assert!((predicted.rotation.euler_angles().2 - 0.3 * t_ns as f64 * 1e-9).abs() < 1e-6);
        // A lost newest frame is skipped (its held pose is no measurement) ...
        let mut with_lost = moving.clone();
        with_lost.push(frame(6.0 / 30.0, 9.0, 0.0, true));
        let predicted = predict_across(&with_lost, t_ns).unwrap().inverse();
        assert!((predicted.translation.x - 0.6 * t_ns as f64 * 1e-9).abs() < 1e-6);
        // ... and a lone tracked frame gives no velocity.
        assert!(predict_across(&moving[..1], t_ns).is_none());
    }

    #[test]
    fn hypotheses_surround_the_center_at_the_radius() {
        let center = Pose::from_parts(Translation3::new(0.1, 0.2, 0.3), UnitQuaternion::from_euler_angles(0.1, 0.0, 0.2));
        let h = hypotheses(&center, 0.1, 5.0);
        assert_eq!(h.len(), 10);
        for p in &h[..6] {
            assert!(((p.translation.vector - center.translation.vector).norm() - 0.1).abs() < 1e-12);
            assert!(p.rotation.angle_to(&center.rotation) < 1e-12);
        }
        for p in &h[6..] {
            assert!((p.rotation.angle_to(&center.rotation).to_degrees() - 5.0).abs() < 1e-9);
        }
    }
}
