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
//! - **Search.** When the solve from the prediction is rejected, tracking searches
//!   [`hypotheses`] around the prediction, coarse to fine: shifts of ±r along the camera axes
//!   combined with turns of ±r° about the two image axes, scored without solving by the
//!   residual of the map's render against the frame; the best few are solved; then the same
//!   at r/2 around the best solution. Solutions are ranked by the tracker's edge inliers
//!   (depth residuals break ties). Only then does it fall back to the previous pose and the
//!   newest keyframes (see `relocalisation.rs`).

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

/// Starts around `center` (camera_from_world), in the camera frame: every combination of a
/// shift of 0 or ±`radius_m` along one camera axis with a turn of 0 or ±`radius_deg` about the
/// camera's x or y axis (the image's vertical and horizontal), the center itself excluded:
/// 7 × 5 − 1 = 34 poses.
pub fn hypotheses(center: &Pose, radius_m: f64, radius_deg: f64) -> Vec<Pose> {
    let mut shifts = vec![Vector3::zeros()];
    let mut turns = vec![Vector3::zeros()];
    for axis in [Vector3::x(), Vector3::y(), Vector3::z()] {
        shifts.extend([axis * radius_m, -axis * radius_m]);
    }
    for axis in [Vector3::x(), Vector3::y()] {
        turns.extend([axis * radius_deg.to_radians(), -axis * radius_deg.to_radians()]);
    }
    let mut out = Vec::with_capacity(shifts.len() * turns.len());
    for shift in &shifts {
        for turn in &turns {
            if shift.norm() > 0.0 || turn.norm() > 0.0 {
                out.push(Pose::from_parts(Translation3::from(*shift), UnitQuaternion::from_scaled_axis(*turn)) * center);
            }
        }
    }
    out
}

/// Hypotheses solved per level: the best-scored ones.
pub const SOLVED_PER_LEVEL: usize = 3;

/// What the search needs from the tracker.
pub trait Searcher {
    /// An accepted solution.
    type Solution;
    /// The residual of the map against the frame at a start, without solving (lower is
    /// better; e.g. depth and intensity differences of the render there).
    fn residual(&self, camera_from_world: &Pose) -> f64;
    /// Tracks from a start; None when the solve is rejected.
    fn solve(&self, start: &Pose) -> Option<Self::Solution>;
    /// A solution's camera_from_world and its score (higher is better, compared
    /// lexicographically: edge inliers, then depth residuals).
    fn key(&self, solution: &Self::Solution) -> (Pose, [usize; 2]);
}

/// Coarse to fine around `prediction`: at radius r, then r/2 around the best solution (or the
/// prediction again when none was), the [`hypotheses`] are scored by their residual and the
/// [`SOLVED_PER_LEVEL`] best are solved; the best accepted solution is returned.
pub fn search<S: Searcher>(searcher: &S, prediction: &Pose, [radius_m, radius_deg]: [f64; 2]) -> Option<S::Solution> {
    let mut best: Option<S::Solution> = None;
    let mut center = *prediction;
    for level in 0..2 {
        let scale = 0.5f64.powi(level);
        let mut scored: Vec<(f64, Pose)> =
            hypotheses(&center, radius_m * scale, radius_deg * scale).into_iter().map(|h| (searcher.residual(&h), h)).collect();
        scored.sort_by(|a, b| a.0.total_cmp(&b.0));
        for (_, start) in scored.iter().take(SOLVED_PER_LEVEL) {
            if let Some(found) = searcher.solve(start) {
                if best.as_ref().is_none_or(|b| searcher.key(&found).1 > searcher.key(b).1) {
                    best = Some(found);
                }
            }
        }
        if let Some(b) = &best {
            center = searcher.key(b).0;
        }
    }
    best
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
    fn hypotheses_combine_shifts_and_turns_at_the_radius() {
        let center = Pose::from_parts(Translation3::new(0.1, 0.2, 0.3), UnitQuaternion::from_euler_angles(0.1, 0.0, 0.2));
        let h = hypotheses(&center, 0.1, 5.0);
        assert_eq!(h.len(), 34);
        for p in &h {
            let d = p * center.inverse();
            let (t, r) = (d.translation.vector.norm(), d.rotation.angle().to_degrees());
            assert!((t < 1e-12 || (t - 0.1).abs() < 1e-12) && (r < 1e-9 || (r - 5.0).abs() < 1e-9) && t + r > 0.0, "{t} {r}");
        }
        let moved = |p: &&Pose| {
            let d = *p * center.inverse();
            d.translation.vector.norm() > 1e-9 && d.rotation.angle() > 1e-9
        };
        let both = h.iter().filter(moved);
        assert_eq!(both.count(), 24);
    }
}
