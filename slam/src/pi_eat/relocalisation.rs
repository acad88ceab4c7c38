//! Tracking with rejection and re-localisation (how PI-EAT-SLAM recovers from a diverged
//! solve; not in the paper, which does not say).
//!
//! A frame is tracked from the prediction of `tracking.motion_model`. A result with too few
//! inliers, or one that jumps further from its starting point than `max_jump_m` /
//! `max_jump_deg` (a diverged solve; five times that when the prediction has no velocity: the
//! previous-pose model, the first frame, after a lost one), is rejected; re-localisation then
//! starts from the previous pose and from the newest keyframes, keeping the accepted result
//! with the most inliers. A frame nothing accepts is lost and keeps the previous pose.

use super::outputs::FrameLog;
use super::photometric::track_photometric;
use super::tracking::{track, TrackTiming};
use super::{Observation, PiEatConfig, Snapshot};
use crate::mapping::map_state::Keyframe;
use crate::raster::camera::View;
use isotherm_sequence::Pose;
use std::sync::Arc;

/// Where tracking starts and what it may fall back to.
pub(crate) struct Starts<'a> {
    /// The motion model's prediction.
    pub prediction: &'a Pose,
    /// The previous frame's pose.
    pub previous: &'a Pose,
    /// Whether the prediction carries a velocity (the tighter jump allowance applies).
    pub moving: bool,
    /// The covisibility window (its newest keyframes are re-localisation starts).
    pub window: &'a [Arc<Keyframe>],
}

/// Tracks one frame against `snapshot`, filling the tracking fields of `log`; returns its
/// camera_from_world.
pub(crate) fn track_frame(
    snapshot: &Snapshot,
    view: &View,
    obs: &Observation,
    starts: &Starts,
    config: &PiEatConfig,
    log: &mut FrameLog,
) -> Pose {
    let (map, renderer) = (snapshot.map.as_ref(), &snapshot.renderer);
    let Starts { prediction, previous, moving, window } = *starts;
    let spent = std::cell::Cell::new(TrackTiming::default());
    let attempt = |initial: &Pose| -> Attempt {
        let (pose, inliers, loss, lost, depth_residuals) = if config.ablation.ge_klt {
            let r = track(map, renderer, view, &obs.tracking, initial, &config.tracking, &config.ge_klt);
            let mut s = spent.get();
            s += r.timing;
            spent.set(s);
            (r.camera_from_world, r.inliers, r.ge_klt_loss, r.lost, r.depth_residuals)
        } else {
            let r = track_photometric(map, renderer, view, &obs.target, &obs.tracking.depth_m, initial, &config.photometric);
            (r.camera_from_world, r.pixels, 0.0, r.lost, 0)
        };
        let jump = pose * initial.inverse();
        let jump = [jump.translation.vector.norm(), jump.rotation.angle().to_degrees()];
        let allowance = if moving && initial == prediction { 1.0 } else { 5.0 };
        let diverged = !(jump[0] <= allowance * config.tracking.max_jump_m && jump[1] <= allowance * config.tracking.max_jump_deg);
        Attempt { pose, inliers, loss, depth_residuals, rejected: lost || diverged, jump }
    };
    let first = attempt(prediction);
    [log.first_jump_m, log.first_jump_deg] = first.jump;
    log.first_inliers = first.inliers;
    let mut result = first;
    if result.rejected {
        let starts = std::iter::once(*previous).chain(window.iter().rev().take(3).map(|k| k.camera_from_world));
        let best = starts.map(|start| attempt(&start)).filter(|a| !a.rejected).fold(None::<Attempt>, |best, a| match best {
            Some(b) if b.inliers >= a.inliers => Some(b),
            _ => Some(a),
        });
        match best {
            Some(b) => {
                result = b;
                log.relocalised = true;
            }
            None => result.pose = *previous,
        }
    }
    log.track_timing = spent.get();
    log.inliers = result.inliers;
    log.depth_residuals = result.depth_residuals;
    log.ge_klt_loss = result.loss;
    log.lost = result.rejected;
    result.pose
}

/// One tracking attempt from one start.
struct Attempt {
    pose: Pose,
    inliers: usize,
    loss: f64,
    depth_residuals: usize,
    /// Too few inliers, or a jump beyond the allowance.
    rejected: bool,
    /// Distance (m) and angle (degrees) from the start.
    jump: [f64; 2],
}
